"""The repulsion between the K grasps of one scene (``EnergyWeights.repulsion``): analytic
gradients, no coupling across scenes, guided steps and refinement that push near-copies
apart, and nothing computed (bit-for-bit the old energy) at weight 0."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from s2hgrasp.guidance import energy, guided
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.guidance.energy import EnergyWeights, repulsion_energy
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.params import GLOBAL_ORIENT, TRANSL

S_W, S_A = 0.03, math.radians(30.0)


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


def test_wrist_gradient_is_the_analytic_kernel_gradient():
    wrist = torch.tensor([[[0.0, 0.0, 0.5], [0.005, 0.002, 0.5], [0.02, -0.01, 0.49]]])
    wrist.requires_grad_(True)
    orient = torch.zeros(1, 3, 3)
    e = repulsion_energy(wrist, orient, wrist_scale=S_W, angle_scale=S_A)
    (g,) = torch.autograd.grad(e.sum(), wrist)
    w = wrist.detach()[0]
    for i in range(3):
        expect = torch.zeros(3)
        for j in range(3):
            if j != i:
                d = w[i] - w[j]
                k = torch.exp(-0.5 * d.square().sum() / S_W**2)
                expect -= k * d / S_W**2
        assert torch.allclose(g[0, i], expect, atol=1e-5, rtol=1e-5)
    # Gradient descent moves grasp 0 away from its nearest neighbour (grasp 1).
    assert float(-g[0, 0] @ (w[0] - w[1])) > 0
    # The sum over grasps is Σ_{i<j} k_ij.
    k01 = math.exp(-0.5 * float((w[0] - w[1]).square().sum()) / S_W**2)
    k02 = math.exp(-0.5 * float((w[0] - w[2]).square().sum()) / S_W**2)
    k12 = math.exp(-0.5 * float((w[1] - w[2]).square().sum()) / S_W**2)
    assert float(e.detach().sum()) == pytest.approx(k01 + k02 + k12, rel=1e-6)


def test_rotation_kernel_is_the_chordal_angle():
    # Rotations a, b about z: δ² = 4 sin²((a − b) / 2), E = exp(−½ δ² / s²), s = 2 sin(15°).
    a, b = 0.3, 0.1
    orient = torch.tensor([[[0.0, 0.0, a], [0.0, 0.0, b]]], dtype=torch.float64)
    orient.requires_grad_(True)
    e = repulsion_energy(
        torch.zeros(1, 2, 3, dtype=torch.float64), orient, wrist_scale=S_W, angle_scale=S_A
    )
    s = 2 * math.sin(S_A / 2)
    expect = math.exp(-0.5 * 4 * math.sin((a - b) / 2) ** 2 / s**2)
    assert float(e.detach().sum()) == pytest.approx(expect, rel=1e-12)
    (g,) = torch.autograd.grad(e.sum(), orient)
    dE_da = expect * -math.sin(a - b) / s**2  # d/da of exp(−(1 − cos(a − b)) / s²)
    assert float(g[0, 0, 2]) == pytest.approx(dE_da, rel=1e-9)
    assert float(g[0, 1, 2]) == pytest.approx(-dE_da, rel=1e-9)
    assert float(g[0, 0, 2]) < 0  # descent increases a: the rotations move apart


def test_scenes_do_not_interact_and_one_grasp_has_no_repulsion():
    gen = torch.Generator().manual_seed(0)
    wrist = 0.02 * torch.randn(3, 4, 3, generator=gen)
    orient = 0.3 * torch.randn(3, 4, 3, generator=gen)
    both = repulsion_energy(wrist, orient, wrist_scale=S_W, angle_scale=S_A)
    for b in range(3):
        alone = repulsion_energy(wrist[b : b + 1], orient[b : b + 1], wrist_scale=S_W,
                                 angle_scale=S_A)  # fmt: skip
        assert torch.allclose(both[b], alone[0], atol=1e-7)
    # Scene 1 is scene 0 moved 5 mm: were scenes coupled, these would differ.
    wrist2 = torch.stack([wrist[0], wrist[0] + 0.005])
    two = repulsion_energy(wrist2, orient[:1].expand(2, 4, 3), wrist_scale=S_W, angle_scale=S_A)
    assert torch.allclose(two[0], two[1], atol=1e-6)
    one = repulsion_energy(wrist[:, :1], orient[:, :1], wrist_scale=S_W, angle_scale=S_A)
    assert torch.equal(one, torch.zeros(3, 1))


def _problem(hand, *, B: int, repulsion: float, vertex_ids=None) -> guided.GuidanceProblem:
    """Only the repulsion: an object far from the hands, every other weight 0."""
    weights = EnergyWeights(penetration=0.0, surface_pull=0.0, table=0.0, joint_limits=0.0,
                            self_penetration=0.0, repulsion=repulsion)  # fmt: skip
    pts = torch.randn(B, 64, 3, generator=torch.Generator().manual_seed(1)) * 0.01
    pts[..., 2] += 5.0
    surface = energy.object_surface(pts, max_points=None, grid_padding=None)
    plane = torch.tensor([[0.0, -1.0, 0.0, 10.0]]).expand(B, 4).contiguous()
    return guided.GuidanceProblem(
        surface=surface,
        plane=plane,
        active=torch.ones(B, dtype=torch.bool),
        hand=hand,
        weights=weights,
        vertex_ids=vertex_ids,
    )


def _hands(B: int, K: int, offsets: torch.Tensor) -> torch.Tensor:
    H = torch.zeros(B, K, 61)
    H[..., TRANSL] = torch.tensor([0.0, 0.0, 0.5]) + offsets
    return H


def test_guided_step_pushes_near_copies_apart_within_a_scene_only(hand):
    # Scene 0: two hands 4 mm apart along x. Scene 1: two hands 1 m apart (no interaction),
    # one of them 3 mm from scene 0's first hand.
    off = torch.tensor([[[0.0, 0.0, 0.0], [0.004, 0.0, 0.0]], [[0.0, 0.003, 0.0], [1.0, 0.0, 0.0]]])
    H = _hands(2, 2, off)
    cfg = GuidanceConfig(mode="guided", scale=0.01, clip=0.01)
    out = guided.guided_x0(
        H.reshape(4, 61),
        to_camera=lambda u: u.view(2, 2, 61),
        problem=_problem(hand, B=2, repulsion=1.0),
        config=cfg,
    ).view(2, 2, 61)
    step = out - H
    # Only T and R of scene 0 move; the gradient there is along ±x (the analytic direction).
    assert torch.equal(step[1], torch.zeros(2, 61))
    assert torch.equal(step[0, :, :58], torch.zeros(2, 58))
    assert float(step[0, 0, TRANSL][0]) == pytest.approx(-0.01, abs=1e-7)
    assert float(step[0, 1, TRANSL][0]) == pytest.approx(0.01, abs=1e-7)
    assert torch.allclose(step[0, :, TRANSL][:, 1:], torch.zeros(2, 2), atol=1e-9)


def test_refinement_spreads_near_copies_and_weight_zero_leaves_them(hand):
    off = torch.tensor([[[0.0, 0.0, 0.0], [0.003, 0.0, 0.0], [0.0, 0.003, 0.0]]])
    H = _hands(1, 3, off)
    H[..., GLOBAL_ORIENT] = torch.tensor([0.1, 0.0, 0.0])
    cfg = GuidanceConfig(mode="refined", refine_steps=10, refine_lr=0.04, prior_weight=0.0,
                         clamp_joint_limits=False)  # fmt: skip
    ids = torch.arange(0, 1500, 100)  # the other terms are weighted 0: few vertices suffice
    before = torch.cdist(H[0, :, TRANSL], H[0, :, TRANSL])
    problem = _problem(hand, B=1, repulsion=1.0, vertex_ids=ids)
    pushed = guided.refine(H, problem=problem, config=cfg).hand
    after = torch.cdist(pushed[0, :, TRANSL], pushed[0, :, TRANSL])
    i, j = torch.triu_indices(3, 3, 1)
    assert bool((after[i, j] > before[i, j] + 0.01).all())  # every pair ends > 1 cm farther
    still = guided.refine(H, problem=_problem(hand, B=1, repulsion=0.0, vertex_ids=ids),
                          config=cfg).hand  # fmt: skip
    assert torch.equal(still, H)


def test_weight_zero_computes_no_repulsion(hand, monkeypatch):
    H = _hands(1, 2, torch.tensor([[[0.0, 0.0, 0.0], [0.004, 0.0, 0.0]]]))
    problem = _problem(hand, B=1, repulsion=0.0)
    problem.weights.penetration = 1.0
    problem.weights.joint_limits = 1.0
    reference = guided.problem_energy(H, problem=problem)

    def boom(*args, **kwargs):
        raise AssertionError("repulsion computed at weight 0")

    monkeypatch.setattr(energy, "hand_repulsion", boom)
    assert torch.equal(guided.problem_energy(H, problem=problem), reference)
    terms = energy.grasp_energy(H, hand=hand, surface=problem.surface, plane=problem.plane,
                                weights=problem.weights)  # fmt: skip
    assert torch.equal(terms.repulsion, torch.zeros(1, 2))
    w = problem.weights
    total = (w.penetration * terms.penetration + w.surface_pull * terms.surface_pull
             + w.table * terms.table + w.joint_limits * terms.joint_limits
             + w.self_penetration * terms.self_penetration)  # fmt: skip
    assert torch.equal(terms.total, total)
    monkeypatch.undo()
    on = dataclasses.replace(problem, weights=dataclasses.replace(w, repulsion=2.0))
    terms = energy.grasp_energy(H, hand=hand, surface=on.surface, plane=on.plane,
                                weights=on.weights)  # fmt: skip
    assert torch.allclose(terms.total, total + 2.0 * terms.repulsion)
    assert float(terms.repulsion[0, 0]) == pytest.approx(0.5 * math.exp(-0.5 * (0.004 / S_W) ** 2))


def test_bad_repulsion_settings_are_refused():
    bad = GuidanceConfig(weights=EnergyWeights(repulsion=-1.0))
    with pytest.raises(ValueError, match="repulsion"):
        bad.validate()
    with pytest.raises(ValueError, match="scales"):
        repulsion_energy(torch.zeros(1, 2, 3), torch.zeros(1, 2, 3), wrist_scale=0.0,
                         angle_scale=S_A)  # fmt: skip
