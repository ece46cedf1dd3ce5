"""The full S2HGrasp network: loss dataclass, ablations, frames of sample(), overfitting."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from s2hgrasp.config import load_config
from s2hgrasp.hand.params import TRANSL
from s2hgrasp.models.losses import S2HGraspLosses
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig, build_model
from s2hgrasp.models.synthetic import make_synthetic_batch


@pytest.fixture()
def one_thread():
    """Tiny tensors: threads only add contention on a loaded 2-core machine."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)


@pytest.mark.parametrize(
    "changes",
    [{}, {"use_hand_encoder": False}, {"use_global_perception": False}],
    ids=["full", "no_hand_encoder", "no_global_perception"],
)
def test_forward_returns_all_terms(
    stand_in_hand, small_batch, changes, one_thread, make_small_config
):
    torch.manual_seed(0)
    model = build_model(make_small_config(**changes), hand=stand_in_hand)
    losses = model(small_batch)
    assert isinstance(losses, S2HGraspLosses)
    values = losses.as_floats()
    assert all(torch.isfinite(torch.tensor(v)) for v in values.values())
    if changes.get("use_global_perception") is False:
        assert values["gsp"] == 0.0 and values["gcp"] == 0.0
        assert not hasattr(model, "gsp")
    else:
        assert values["gsp"] > 0 and values["gcp"] > 0
    losses.total.backward()
    grads = [p.grad for p in model.denoiser.parameters() if p.grad is not None]
    assert grads and all(torch.isfinite(g).all() for g in grads)
    pre = model.gsp_pretrain_losses(small_batch) if hasattr(model, "gsp") else None
    if pre is not None:
        assert isinstance(pre, S2HGraspLosses) and float(pre.param) == 0.0


def test_sample_shapes_and_camera_frame(stand_in_hand, small_batch, one_thread, make_small_config):
    """Re-centring makes the model translation-equivariant: shifting the cloud by Δ shifts the
    sampled translation by Δ and the plane offset by −n·Δ, and leaves β, θ, R unchanged."""
    torch.manual_seed(0)
    model = build_model(make_small_config(), hand=stand_in_hand)
    model.train()
    pts = small_batch["points"][:2]
    out = model.sample(pts, num_grasps=3, steps=5, generator=torch.Generator().manual_seed(5))
    assert model.training  # restored
    assert out.hand.shape == (2, 3, 61)
    assert out.completion.shape == (2, 64 * 4, 3)
    assert out.category_logits.shape == (2, 5)
    delta = torch.tensor([0.3, -0.2, 0.5])
    shifted = model.sample(
        pts + delta, num_grasps=3, steps=5, generator=torch.Generator().manual_seed(5)
    )
    torch.testing.assert_close(shifted.hand[..., :58], out.hand[..., :58], atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(
        shifted.hand[..., TRANSL], out.hand[..., TRANSL] + delta, atol=1e-4, rtol=1e-4
    )
    torch.testing.assert_close(shifted.completion, out.completion + delta, atol=1e-4, rtol=1e-4)
    n = out.table_plane[:, :3]
    torch.testing.assert_close(
        shifted.table_plane[:, 3], out.table_plane[:, 3] - n @ delta, atol=1e-4, rtol=1e-4
    )
    # K grasps of one scene differ (different start noise) but share the scene.
    assert (out.hand[0, 0] - out.hand[0, 1]).abs().max() > 1e-3


def test_config_loads_strictly_and_round_trips(tmp_path):
    cfg = load_config(S2HGraspConfig, None, ["denoiser.layers=2", "use_hand_encoder=false"])
    assert cfg.denoiser.layers == 2 and cfg.use_hand_encoder is False
    assert cfg.loss.param == 300.0 and cfg.loss.cmap == 300.0 and cfg.loss.penetration == 15.0
    with pytest.raises(ValueError, match="unknown config key"):
        load_config(S2HGraspConfig, None, ["denoiser.layer=2"])


def _expected_losses(model, batch, draws: int = 32) -> dict[str, float]:
    """The losses averaged over a fixed set of noise draws (t and ε), without a gradient: the
    same draws before and after training, so the comparison does not hang on a lucky t."""
    total: dict[str, float] = {}
    with torch.random.fork_rng(devices=[]), torch.no_grad():
        torch.manual_seed(1234)
        for _ in range(draws):
            for name, value in model(batch).as_floats().items():
                total[name] = total.get(name, 0.0) + value / draws
    return total


def test_overfit_one_batch(stand_in_hand, one_thread, make_small_config):
    """The network can fit one batch: measured on the same 32 noise draws before and after 300
    Adam steps (lr 2e-3, cosine to 0), the total loss falls at least 10x and every term at least
    5x (or ends below 1e-5 when it starts there). The cosine matters: at a constant lr the late
    steps are chaotic enough that a term's final value depends on the CPU's last bits (seen on
    two CPUs of one family). With 200 steps the vertex term fell only 4.9x on an AMD EPYC
    (7x at worst over five seeds elsewhere); with 300 every term fell at least 45x there."""
    torch.manual_seed(0)
    batch = make_synthetic_batch(
        batch_size=2,
        num_points=256,
        num_full=256,
        num_categories=5,
        generator=torch.Generator().manual_seed(2),
        hand=stand_in_hand,
        clearance=0.008,
    )
    cfg = make_small_config()
    cfg = dataclasses.replace(
        cfg, diffusion=dataclasses.replace(cfg.diffusion, num_train_timesteps=100)
    )
    model = build_model(cfg, hand=stand_in_hand)
    before = _expected_losses(model, batch)
    steps = 300
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    for _ in range(steps):
        losses = model(batch)
        opt.zero_grad()
        losses.total.backward()
        opt.step()
        sched.step()
    after = _expected_losses(model, batch)
    assert after["total"] <= 0.1 * before["total"], (before["total"], after["total"])
    for name in before:
        if before[name] > 1e-6:
            assert after[name] <= 0.2 * before[name], (name, before[name], after[name])
        else:
            assert after[name] < 1e-5, (name, before[name], after[name])


def test_real_open_hand_forward_and_sample(one_thread, make_small_config):
    from s2hgrasp.hand import load_hand, open_hand_path

    if not open_hand_path().is_file():
        pytest.skip("open hand asset not built")
    hand = load_hand("open")
    torch.manual_seed(0)
    batch = make_synthetic_batch(
        batch_size=2, num_points=256, num_full=128, num_categories=5, hand=hand
    )
    model = build_model(make_small_config(), hand=hand)
    losses = model(batch)
    losses.total.backward()
    assert all(torch.isfinite(torch.tensor(v)) for v in losses.as_floats().values())
    out = model.sample(batch["points"], num_grasps=2, steps=3)
    assert out.hand.shape == (2, 2, 61)
    assert "hand." not in " ".join(model.state_dict())  # hand buffers are not checkpointed
