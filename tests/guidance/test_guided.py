"""Guided sampling and test-time refinement (``s2hgrasp.guidance.guided`` through
``s2hgrasp.sampling.sample_grasps``) on a tiny untrained network and synthetic clouds."""

from __future__ import annotations

import dataclasses

import torch

from s2hgrasp.guidance import guided
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.guidance.energy import EnergyWeights
from s2hgrasp.sampling import SamplingConfig, sample_grasps

K = 6


def _sample(net, batch, mode, *, b=slice(0, 1), seed=0, **changes):
    g = dataclasses.replace(GuidanceConfig(mode=mode), **changes)
    return sample_grasps(
        net,
        batch["points"][b],
        num_grasps=K,
        config=SamplingConfig(steps=6, guidance=g),
        generator=torch.Generator().manual_seed(seed),
        point_labels=batch["point_labels"][b],
        table_plane=batch["table_plane"][b],
    )


def _problem(net, batch, b=slice(0, 1), config=None):
    config = GuidanceConfig() if config is None else config
    return guided.guidance_problem(
        points=batch["points"][b],
        point_labels=batch["point_labels"][b],
        completion=None,
        table_plane=batch["table_plane"][b],
        model_plane=None,
        hand=net.hand,
        config=config,
        generator=torch.Generator().manual_seed(0),
    )


def test_guided_sampling_lowers_the_energy_of_the_same_draws(net, batch):
    none = _sample(net, batch, "none")
    guide = _sample(net, batch, "guided", last_steps=None, scale=0.03, clip=0.03)
    problem = _problem(net, batch)
    e_none = guided.problem_energy(none.hand, problem=problem)
    e_guided = guided.problem_energy(guide.hand, problem=problem)
    assert float(e_none.mean()) > 0
    assert float(e_guided.mean()) < 0.9 * float(e_none.mean())
    assert float((e_guided < e_none).float().mean()) >= 0.8
    assert guide.guidance.mode == "guided" and guide.guidance.refine_steps == 0


def test_refinement_lowers_the_energy_and_keeps_every_grasp_finite(net, batch):
    H = _sample(net, batch, "none").hand
    problem = _problem(net, batch)
    res = guided.refine(H, problem=problem, config=GuidanceConfig(), normalizer=net.normalizer)
    before, after = res.energy_before, res.energy_after
    assert torch.allclose(before, guided.problem_energy(H, problem=problem))
    assert torch.allclose(after, guided.problem_energy(res.hand, problem=problem))
    assert (after <= before + 1e-6).all() and float(after.mean()) < 0.7 * float(before.mean())
    assert torch.isfinite(res.hand).all() and not res.nonfinite.any()
    # Refinement moves the grasp, not its shape: β stays as drawn.
    assert torch.equal(res.hand[..., :10], H[..., :10])


def test_zero_energy_weights_leave_the_hands_bit_for_bit(net, batch):
    H = _sample(net, batch, "none").hand
    zero = EnergyWeights(
        penetration=0.0, surface_pull=0.0, table=0.0, joint_limits=0.0, self_penetration=0.0
    )
    config = GuidanceConfig(weights=zero, clamp_joint_limits=False)
    res = guided.refine(H, problem=_problem(net, batch, config=config), config=config)
    assert torch.equal(res.hand, H)
    assert (res.energy_after == 0).all()


def test_nonfinite_energy_keeps_the_last_finite_sample_and_flags_it(net, batch, monkeypatch):
    H = _sample(net, batch, "none").hand
    problem = _problem(net, batch)
    real = guided.grasp_energy
    calls = []

    def poisoned(*args, **kwargs):
        terms = real(*args, **kwargs)
        calls.append(1)
        if len(calls) <= 3:
            return terms
        total = terms.total.clone()
        total[:, 0] = float("nan")  # grasp 0 of every scene breaks from the 4th step on
        return dataclasses.replace(terms, total=total)

    monkeypatch.setattr(guided, "grasp_energy", poisoned)
    res = guided.refine(H, problem=problem, config=GuidanceConfig(refine_steps=8))
    assert res.nonfinite[:, 0].all() and not res.nonfinite[:, 1:].any()
    assert torch.isfinite(res.hand).all()
    assert not torch.equal(res.hand[:, 0], H[:, 0])  # it had moved before the energy broke
    monkeypatch.setattr(guided, "grasp_energy", real)
    # The kept grasp is one of the finite iterates: its energy is finite.
    assert torch.isfinite(guided.problem_energy(res.hand, problem=problem)).all()


def test_refined_sampling_is_deterministic_for_a_seed(net, batch):
    a = _sample(net, batch, "refined", refine_steps=5)
    b = _sample(net, batch, "refined", refine_steps=5)
    c = _sample(net, batch, "refined", refine_steps=5, seed=1)
    assert torch.equal(a.hand, b.hand)
    assert not torch.equal(a.hand, c.hand)
    assert a.guidance.mode == "refined" and a.guidance.refine_steps == 5


def test_batched_refinement_equals_refinement_per_scene(net, batch):
    H = _sample(net, batch, "none", b=slice(0, 2)).hand  # (2, K, 61)
    problem = _problem(net, batch, b=slice(0, 2))
    config = GuidanceConfig(refine_steps=6)
    both = guided.refine(H, problem=problem, config=config)
    for b in range(2):
        # Each scene alone: the same object points (all of them: fewer than surface_points),
        # so the same surface up to the order of its points.
        one = _problem(net, batch, b=slice(b, b + 1), config=config)
        alone = guided.refine(H[b : b + 1], problem=one, config=config)
        # Adam divides by the gradient's running RMS, so a component whose gradient is ~0 can
        # step by a sizeable part of the learning rate on float-rounding differences between
        # the batched and the single-scene sums: allow a tenth of one step's size.
        tol = 0.1 * config.refine_lr
        torch.testing.assert_close(both.hand[b : b + 1], alone.hand, atol=tol, rtol=0)
        torch.testing.assert_close(
            both.energy_after[b : b + 1], alone.energy_after, atol=1e-4, rtol=1e-3
        )


def test_a_scene_with_too_few_object_points_is_sampled_without_guidance(net, batch, capsys):
    few = dict(batch)
    labels = batch["point_labels"].clone()
    obj = torch.nonzero(labels[0] == 1)[:, 0]
    labels[0, obj[10:]] = 0  # 10 object points left
    few["point_labels"] = labels
    none = _sample(net, few, "none")
    refined = _sample(net, few, "refined")
    assert torch.equal(refined.hand, none.hand)
    assert not refined.guidance.guided.any() and refined.guidance.mode == "none"
    assert "10 object points" in capsys.readouterr().err


def test_guidance_reaches_the_two_stage_and_cvae_paths(hand, batch):
    from s2hgrasp.models.baselines import PCN, GraspCVAE, GraspCVAEConfig, PCNConfig, TwoStageNet

    torch.manual_seed(0)
    gc = GraspCVAE(GraspCVAEConfig(object_mlp=(16, 32), hand_mlp=(16, 32), hand_vertices=32), hand)
    for model in (gc, TwoStageNet(pcn=PCN(PCNConfig()), generator=gc)):
        model.eval()
        none = _sample(model, batch, "none")
        guided_ = _sample(model, batch, "guided")  # one pass: no steps to guide
        assert torch.equal(none.hand, guided_.hand)
        refined = _sample(model, batch, "refined", refine_steps=4)
        g = refined.guidance
        assert g.mode == "refined" and (g.energy_after <= g.energy_before + 1e-6).all()


def test_closing_runs_after_refinement_and_moves_only_the_fingers(net, batch):
    kept = _sample(net, batch, "refined", close_press=None)
    closed = _sample(net, batch, "refined", close_press=0.0015, close_max_bend=1.0)
    a, b = kept.hand, closed.hand
    assert torch.isfinite(b).all()
    assert torch.equal(a[..., :10], b[..., :10])  # shape
    assert torch.equal(a[..., 55:58], b[..., 55:58])  # wrist orientation
    assert not torch.equal(a[..., 10:55], b[..., 10:55])  # some finger closed
    # The report scores the hands that are returned.
    problem = _problem(net, batch)
    assert torch.allclose(
        closed.guidance.energy_after, guided.problem_energy(b, problem=problem), atol=1e-5
    )
    # "guided" has no refinement and no closing: bit for bit the same either way.
    g0 = _sample(net, batch, "guided", close_press=None).hand
    g1 = _sample(net, batch, "guided", close_press=0.0015).hand
    assert torch.equal(g0, g1)
