"""DiffuGrasp's scene memory, projected once per scene, against ``nn.TransformerDecoder`` on the
memory repeated per grasp (the reference path): outputs, gradients, the shipped checkpoint."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest
import torch

from s2hgrasp.models.diffugrasp import SceneMemory
from s2hgrasp.models.s2hgrasp_net import build_model


@pytest.fixture()
def one_thread():
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


def _inputs(model, B, K, seed=0):
    g = torch.Generator().manual_seed(seed)
    points = torch.randn(B, 256, 3, generator=g) * 0.05
    x = torch.randn(B * K, 61, generator=g)
    t = torch.randint(0, 1000, (B * K,), generator=g)
    scene, _ = model.encode(points)
    return scene, x, t


@pytest.mark.parametrize("use_hand_encoder", [True, False])
def test_shared_memory_equals_repeated_memory(
    stand_in_hand, make_small_config, one_thread, use_hand_encoder
):
    model = build_model(
        make_small_config(use_hand_encoder=use_hand_encoder), hand=stand_in_hand
    ).eval()
    den = model.denoiser
    B, K = 3, 5
    with torch.no_grad():
        scene, x, t = _inputs(model, B, K)
        tokens = den.memory_tokens(scene)
        ref = den.forward_reference(x, t, tokens)
        mem = den.memory(scene)
        assert isinstance(mem, SceneMemory) and mem.num_scenes == B
        assert len(mem.keys) == den.cfg.layers
        assert mem.keys[0].shape == (B, den.cfg.heads, tokens.shape[1], den.cfg.dim // 4)
        out = den(x, t, memory=mem)  # K copies share one scene's keys and values
        torch.testing.assert_close(out, ref, rtol=1e-5, atol=1e-5)
        torch.testing.assert_close(den(x, t, memory=tokens), ref, rtol=1e-5, atol=1e-5)
        # the memory repeated per grasp, as callers built it before, gives the same
        repeated = den.memory(tokens.repeat_interleave(K, dim=0))
        torch.testing.assert_close(den(x, t, memory=repeated), ref, rtol=1e-5, atol=1e-5)
        # each grasp attends to its own scene: reversing the scenes moves scenes 0 and 2 and
        # leaves the middle one, so only the rows of grasps 0..K-1 (and 2K..3K-1) change
        other = den(x, t, memory=den.memory(tokens.flip(0)))
        assert not torch.allclose(other[:K], ref[:K], atol=1e-4)
        torch.testing.assert_close(other[K : 2 * K], ref[K : 2 * K], rtol=1e-5, atol=1e-5)


def test_training_gradients_match_reference(stand_in_hand, make_small_config, one_thread):
    """The training call (``scene=``) takes gradients through everything, the same as
    ``nn.TransformerDecoder`` does, parameters and scene features alike."""
    torch.manual_seed(0)  # the same weights whatever ran before
    model = build_model(make_small_config(), hand=stand_in_hand).train()
    den = model.denoiser
    with torch.no_grad():
        scene, x, t = _inputs(model, 4, 1, seed=1)
    target = torch.randn(4, 61, generator=torch.Generator().manual_seed(2))
    grads = []
    for run in ("ours", "reference"):
        den.zero_grad(set_to_none=True)
        tokens = scene.tokens.clone().requires_grad_(True)
        sc = dataclasses.replace(scene, tokens=tokens)
        if run == "ours":
            out = den(x, t, scene=sc)
        else:
            out = den.forward_reference(x, t, den.memory_tokens(sc))
        ((out - target) ** 2).sum().backward()
        grads.append(
            {n: p.grad.clone() for n, p in den.named_parameters() if p.grad is not None}
            | {"scene.tokens": tokens.grad.clone()}
        )
    ours, ref = grads
    trainable = {n for n, p in den.named_parameters() if p.requires_grad}
    assert set(ref) - {"scene.tokens"} == trainable  # the reference reaches every parameter
    assert set(ours) == set(ref)
    for name in ref:
        # float32 sums in a different order: an entry may differ by ~1e-6 of the largest one.
        scale = float(ref[name].abs().max())
        torch.testing.assert_close(ours[name], ref[name], rtol=1e-4, atol=1e-5 * scale + 1e-7,
                                   msg=name)  # fmt: skip


def test_batch_mismatch_is_an_error(stand_in_hand, make_small_config, one_thread):
    model = build_model(make_small_config(), hand=stand_in_hand).eval()
    scene, x, t = _inputs(model, 2, 2)
    with pytest.raises(ValueError, match="not a multiple"):
        model.denoiser(x[:3], t[:3], memory=model.denoiser.memory(scene))


def test_shipped_checkpoint_loads_and_agrees(one_thread):
    """The shipped model's state dict loads strictly (parameter names unchanged) and its
    denoiser gives the reference path's Ĥ_0 for 8 grasps of one scene."""
    from s2hgrasp.engine.checkpoint import load_checkpoint
    from s2hgrasp.pretrained import __file__ as pretrained_init

    path = Path(pretrained_init).parent / "s2hgrasp_small_view.pt"
    model = load_checkpoint(path).model
    den = model.denoiser
    with torch.no_grad():
        scene, x, t = _inputs(model, 1, 8, seed=3)
        ref = den.forward_reference(x, t, den.memory_tokens(scene))
        torch.testing.assert_close(den(x, t, memory=den.memory(scene)), ref, rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize("kind", ["ddim", "dpmsolver++"])
def test_sampling_trajectory_unchanged(stand_in_hand, make_small_config, one_thread, kind):
    """A whole sampling run (2 scenes × 4 grasps, 10 steps): the shared memory gives the
    trajectory of the repeated one."""
    from s2hgrasp.diffusion.solvers import make_sampler

    model = build_model(make_small_config(), hand=stand_in_hand).eval()
    den = model.denoiser
    with torch.no_grad():
        scene, x, _ = _inputs(model, 2, 4, seed=4)
        tokens, mem = den.memory_tokens(scene), den.memory(scene)
        runs = []
        for forward in (
            lambda h, t: den(h, t, memory=mem),
            lambda h, t: den.forward_reference(h, t, tokens),
        ):
            sampler = make_sampler(kind, model.schedule, clip_sample=1.5)
            h = x.clone()
            for step_t in sampler.set_timesteps(10).tolist():
                t = torch.full((len(h),), step_t, dtype=torch.long)
                h = sampler.step(forward(h, t), step_t, h).prev_sample
            runs.append(h)
    torch.testing.assert_close(runs[0], runs[1], rtol=1e-5, atol=1e-5)
    assert runs[0].std(0).mean() > 1e-3  # the grasps differ from one another
