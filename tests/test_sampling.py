"""The one sampling path (``s2hgrasp.sampling``): the generator protocol, the unguided loop
against the DDIM loop it replaced, and sample.py on every kind of checkpoint."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from s2hgrasp.engine.checkpoint import TrainState, save_checkpoint
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.params import HAND_DIM, TRANSL
from s2hgrasp.models.baselines import (
    PCN,
    BaselineConfig,
    GraspCVAE,
    GraspCVAEConfig,
    PCNConfig,
    TwoStageNet,
    build_from_config,
)
from s2hgrasp.models.s2hgrasp_net import S2HGraspNet
from s2hgrasp.models.synthetic import make_synthetic_batch, tiny_model_config
from s2hgrasp.sampling import (
    GraspSamples,
    SamplingConfig,
    generator_refusal,
    is_grasp_generator,
    sample_grasps,
)

REPO = Path(__file__).parents[1]
EXAMPLE = REPO / "data" / "examples" / "duck_on_table.ply"
NONE = GuidanceConfig(mode="none")


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


@pytest.fixture(scope="module")
def net(hand):
    torch.manual_seed(0)
    return S2HGraspNet(tiny_model_config(denoiser_layers=1), hand).eval()


@pytest.fixture(scope="module")
def batch(hand):
    return make_synthetic_batch(batch_size=2, num_points=256, hand=hand)


@torch.no_grad()
def reference_ddim(
    model: S2HGraspNet, points: torch.Tensor, *, K: int, steps: int, eta: float, seed: int
) -> torch.Tensor:
    """The DDIM loop that ``S2HGraspNet.sample`` held before ``sample_grasps`` (and the
    parameter-free DDIM step it called), kept here as the reference. The denoiser call is the
    current one (its equivalence to the earlier decoder is tested in tests/models)."""
    gen = torch.Generator().manual_seed(seed)
    B = points.shape[0]
    scene, c = model.encode(points)
    memory = model.denoiser.memory(scene)
    T = model.schedule.num_train_timesteps
    ts = (torch.round(torch.arange(T, 0, -T / steps, dtype=torch.float64)).long() - 1).tolist()

    def alpha_bar(t: int) -> float:
        return 1.0 if t < 0 else float(model.schedule.alphas_cumprod[t])

    clip = model.cfg.diffusion.clip_x0
    x = torch.randn(B * K, HAND_DIM, generator=gen)
    for i, t in enumerate(ts):
        x0 = model.denoiser(x, torch.full((B * K,), t, dtype=torch.long), memory=memory)
        x0 = x0.clamp(-clip, clip)
        a_t, a_prev = alpha_bar(t), alpha_bar(ts[i + 1] if i + 1 < len(ts) else -1)
        eps = (x - a_t**0.5 * x0) / (1 - a_t) ** 0.5
        sigma = eta * max((1 - a_prev) / (1 - a_t) * (1 - a_t / a_prev), 0.0) ** 0.5
        x = a_prev**0.5 * x0 + max(1 - a_prev - sigma**2, 0.0) ** 0.5 * eps
        if eta > 0:
            x = x + sigma * torch.randn(x.shape, generator=gen, dtype=x.dtype)
    H = model.normalizer.denormalize(x)
    H[:, TRANSL] = H[:, TRANSL] + c.repeat_interleave(K, dim=0)
    return H.view(B, K, HAND_DIM)


@pytest.mark.parametrize("eta", [0.0, 0.5])
def test_unguided_sampling_equals_the_old_ddim_loop_exactly(net, batch, eta):
    pts = batch["points"]
    want = reference_ddim(net, pts, K=2, steps=4, eta=eta, seed=11)
    config = SamplingConfig(steps=4, eta=eta, guidance=NONE)
    got = sample_grasps(
        net, pts, num_grasps=2, config=config, generator=torch.Generator().manual_seed(11)
    )
    assert torch.equal(got.hand, want)
    assert got.guidance is None
    # The model's own ``sample`` is the same call.
    thin = net.sample(
        pts, num_grasps=2, steps=4, eta=eta, generator=torch.Generator().manual_seed(11)
    )
    assert torch.equal(thin.hand, want)
    assert got.table_plane.shape == (2, 4) and got.completion.shape[0] == 2


def test_dpmsolver_is_selectable_and_differs_from_ddim(net, batch):
    pts = batch["points"]
    out = {}
    for kind in ("ddim", "dpmsolver++"):
        config = SamplingConfig(sampler=kind, steps=5, guidance=NONE)
        gen = torch.Generator().manual_seed(0)
        out[kind] = sample_grasps(net, pts, num_grasps=2, config=config, generator=gen).hand
    assert torch.isfinite(out["dpmsolver++"]).all()
    assert not torch.equal(out["ddim"], out["dpmsolver++"])


def test_every_generator_implements_the_protocol_and_pcn_does_not(hand):
    gc = GraspCVAE(GraspCVAEConfig(object_mlp=(16, 32), hand_mlp=(16, 32), hand_vertices=32), hand)
    pcn = PCN(PCNConfig())
    two = TwoStageNet(pcn=pcn, generator=gc)
    net = S2HGraspNet(tiny_model_config(denoiser_layers=1), hand)
    assert [is_grasp_generator(m) for m in (net, gc, two, pcn)] == [True, True, True, False]
    assert not two.input_contract.needs_point_labels
    assert generator_refusal(net) is None
    assert "point-cloud completion network" in generator_refusal(pcn)
    pre = TrainConfig(stage="gsp_pretrain")
    assert "GSP pre-training" in generator_refusal(net, pre)


def test_one_pass_and_two_stage_generators_return_grasp_samples(hand, batch):
    torch.manual_seed(0)
    gc = GraspCVAE(GraspCVAEConfig(object_mlp=(16, 32), hand_mlp=(16, 32), hand_vertices=32), hand)
    two = TwoStageNet(pcn=PCN(PCNConfig()), generator=gc).eval()
    pts = batch["points"]
    out = sample_grasps(
        two, pts, num_grasps=2, config=SamplingConfig(guidance=NONE),
        generator=torch.Generator().manual_seed(3),
    )  # fmt: skip
    assert isinstance(out, GraspSamples) and out.hand.shape == (2, 2, HAND_DIM)
    assert out.table_plane is None and out.completion.shape[0] == 2
    cloud, _, _ = two.completed_cloud(pts, None)
    direct = gc.sample(cloud, num_grasps=2, generator=torch.Generator().manual_seed(3))
    assert torch.equal(out.hand, direct.hand)


# ---------------------------------------------------------------------------- sample.py


def _save(tmp: Path, name: str, **cfg_fields) -> Path:
    torch.manual_seed(0)
    cfg = TrainConfig(
        model=tiny_model_config(denoiser_layers=1),
        baseline=BaselineConfig(
            graspcvae=GraspCVAEConfig(object_mlp=(16, 32), hand_mlp=(16, 32), hand_vertices=32)
        ),
        **cfg_fields,
    )
    path = tmp / f"{name}.pt"
    save_checkpoint(path, config=cfg, model=build_from_config(cfg), state=TrainState())
    return path


def _sample_py(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "scripts/sample.py", "--input", str(EXAMPLE), *args],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip


@pytest.mark.slow
def test_sample_py_runs_a_graspcvae_checkpoint_with_refinement(tmp_path):
    import json

    ckpt = _save(tmp_path, "gc", arch="graspcvae")
    out = tmp_path / "gc_out"
    r = _sample_py("--checkpoint", str(ckpt), "--out", str(out), "--num", "2",
                   "--guidance", "refined", "render_png=false")  # fmt: skip
    assert r.returncode == 0, r.stderr
    record = json.loads((out / "grasps.json").read_text())
    assert len(record["grasps"]) == 2 and record["table_plane_predicted"] is None
    assert record["sampling"]["guidance"]["mode"] == "refined"
    for g in record["grasps"]:
        ref = g["refinement"]
        assert ref["steps"] == record["sampling"]["guidance"]["refine_steps"]
        assert ref["nonfinite"] is False and ref["energy_after"] <= ref["energy_before"] + 1e-6
        assert all(abs(x) < 1e3 for x in g["hand"])


@pytest.mark.parametrize(
    ("fields", "phrase"),
    [
        ({"arch": "pcn"}, "a point-cloud completion network (pcn); it does not generate grasps"),
        ({"stage": "gsp_pretrain"}, "GSP pre-training run"),
    ],
)
def test_sampling_loader_refuses_checkpoints_that_do_not_generate_grasps(tmp_path, fields, phrase):
    from s2hgrasp.capture.errors import InputError
    from s2hgrasp.capture.pipeline import load_sampling_model

    with pytest.raises(InputError, match=phrase.replace("(", r"\(").replace(")", r"\)")):
        load_sampling_model(_save(tmp_path, "x", **fields), device="cpu")


@pytest.mark.slow
@pytest.mark.parametrize(
    ("fields", "phrase"),
    [
        ({"arch": "pcn"}, "a point-cloud completion network (pcn); it does not generate grasps"),
        ({"stage": "gsp_pretrain"}, "GSP pre-training run"),
    ],
)
def test_sample_py_refuses_checkpoints_that_do_not_generate_grasps(tmp_path, fields, phrase):
    ckpt = _save(tmp_path, "x", **fields)
    out = tmp_path / "out"
    r = _sample_py("--checkpoint", str(ckpt), "--out", str(out), "--num", "1")
    assert r.returncode == 2
    assert r.stderr.count("\n") == 1 and phrase in r.stderr, r.stderr
    assert not out.exists()


def test_sampling_config_rejects_bad_values():
    for bad in (
        SamplingConfig(sampler="euler"),  # type: ignore[arg-type]
        SamplingConfig(steps=0),
        SamplingConfig(guidance=dataclasses.replace(GuidanceConfig(), mode="strong")),  # type: ignore[arg-type]
    ):
        with pytest.raises(ValueError):
            bad.validate()
