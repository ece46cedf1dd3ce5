"""Selection among candidates (``GuidanceConfig.best_of``, ``s2hgrasp.sampling.keep_best``):
the returned grasps are the least-energy ones of the very draws a larger request returns."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from s2hgrasp.guidance import guided
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.sampling import (
    GraspSamples,
    GuidanceReport,
    SamplingConfig,
    keep_best,
    sample_grasps,
)

K = 4


def _draw(net, batch, *, num, mode="refined", seed=0, **changes):
    g = dataclasses.replace(GuidanceConfig(mode=mode, refine_steps=4), **changes)
    return sample_grasps(
        net,
        batch["points"],
        num_grasps=num,
        config=SamplingConfig(steps=5, guidance=g),
        generator=torch.Generator().manual_seed(seed),
        point_labels=batch["point_labels"],
        table_plane=batch["table_plane"],
    )


@pytest.mark.parametrize("mode", ["guided", "refined"])
def test_best_of_returns_the_least_energy_grasps_of_the_same_candidates(net, batch, mode):
    every = _draw(net, batch, num=3 * K, mode=mode)
    best = _draw(net, batch, num=K, mode=mode, best_of=3)
    assert best.hand.shape == (2, K, 61)
    e, dist = every.guidance.energy_after, every.guidance.distance
    touch = GuidanceConfig().touch_distance
    for b in range(2):
        # The reference: rank the 3K by hand (a Python sort: touching first, then energy),
        # keep K, drawn order.
        ranked = sorted(range(3 * K), key=lambda i: (float(dist[b, i]) > touch, float(e[b, i]), i))
        keep = sorted(ranked[:K])
        assert torch.equal(best.hand[b], every.hand[b, keep])
        assert torch.equal(best.guidance.energy_after[b], e[b, keep])
        assert torch.equal(best.guidance.energy_before[b], every.guidance.energy_before[b, keep])
        assert torch.equal(best.guidance.distance[b], dist[b, keep])
    # the selection is not the first K: the test would pass for a no-op otherwise
    assert not torch.equal(best.hand, every.hand[:, :K])


def test_problem_distance_matches_a_brute_force_reference(net, batch, make_problem):
    from s2hgrasp.guidance import guided

    out = _draw(net, batch, num=K)
    problem = make_problem(GuidanceConfig(vertex_samples=0))
    got = guided.problem_distance(out.hand, problem=problem)
    verts = net.hand.forward_vector(out.hand.reshape(-1, 61)).vertices.view(2, K, -1, 3)
    # The distance is to the observed points only, never to the mirrored back.
    assert not bool(problem.observed.all()) and bool(problem.observed.any(dim=1).all())
    for b in range(2):
        pts = problem.surface.points[b][problem.observed[b]]
        ref = torch.cdist(verts[b].reshape(-1, 3).double(), pts.double()).view(K, -1, len(pts))
        torch.testing.assert_close(got[b].double(), ref.amin(-1).amin(-1), atol=1e-6, rtol=0)


def test_a_grasp_away_from_the_object_ranks_after_every_touching_one():
    hand = torch.arange(4, dtype=torch.float32)[None, :, None].expand(1, 4, 61).clone()
    report = dataclasses.replace(
        _report([0.0, 5.0, 1.0, 2.0]), distance=torch.tensor([[0.2, 0.001, 0.0, 0.004]])
    )
    out = keep_best(GraspSamples(hand=hand, guidance=report), num_grasps=2, touch_distance=0.005)
    assert out.hand[0, :, 0].tolist() == [
        2.0,
        3.0,
    ]  # grasp 0 has the least energy but is 20 cm away
    plain = keep_best(GraspSamples(hand=hand, guidance=report), num_grasps=2)
    assert plain.hand[0, :, 0].tolist() == [0.0, 2.0]


def test_best_of_changes_nothing_without_guidance(net, batch):
    plain = _draw(net, batch, num=K, mode="none")
    best = _draw(net, batch, num=K, mode="none", best_of=3)
    assert torch.equal(plain.hand, best.hand) and best.guidance is None


def test_best_of_is_deterministic_for_a_seed(net, batch):
    a = _draw(net, batch, num=K, best_of=2)
    b = _draw(net, batch, num=K, best_of=2)
    c = _draw(net, batch, num=K, best_of=2, seed=1)
    assert torch.equal(a.hand, b.hand) and not torch.equal(a.hand, c.hand)


def _report(energy):
    e = torch.tensor([energy], dtype=torch.float32)
    return GuidanceReport(
        mode="refined",
        guided=torch.ones(1, dtype=torch.bool),
        refine_steps=1,
        nonfinite=~torch.isfinite(e),
        energy_before=e + 1,
        energy_after=e,
    )


def test_keep_best_ranks_nonfinite_last_and_keeps_drawn_order():
    hand = torch.arange(5, dtype=torch.float32)[None, :, None].expand(1, 5, 61).clone()
    out = keep_best(
        GraspSamples(hand=hand, guidance=_report([float("nan"), 3.0, 1.0, float("inf"), 2.0])),
        num_grasps=3,
    )
    assert out.hand[0, :, 0].tolist() == [1.0, 2.0, 4.0]  # energies 3, 1, 2, in drawn order
    assert out.guidance.energy_after[0].tolist() == [3.0, 1.0, 2.0]
    # ties (a scene guidance did not see: energy 0 throughout) keep the first grasps
    tied = keep_best(GraspSamples(hand=hand, guidance=_report([0.0] * 5)), num_grasps=2)
    assert tied.hand[0, :, 0].tolist() == [0.0, 1.0]
    # the nonfinite flags travel with their grasps
    worst = keep_best(GraspSamples(hand=hand, guidance=_report([float("nan")] * 5)), num_grasps=2)
    assert worst.guidance.nonfinite.tolist() == [[True, True]]
    with pytest.raises(ValueError, match="num_grasps"):
        keep_best(GraspSamples(hand=hand), num_grasps=6)
    assert torch.equal(keep_best(GraspSamples(hand=hand), num_grasps=2).hand, hand[:, :2])


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_best_of_must_be_a_positive_integer(bad):
    with pytest.raises(ValueError, match="best_of"):
        GuidanceConfig(best_of=bad).validate()


@pytest.fixture(scope="module")
def critic_file(tmp_path_factory, net):
    from s2hgrasp.guidance.critic import HoldingCritic, critic_hand_ids, save_critic

    torch.manual_seed(5)
    critic = HoldingCritic(critic_hand_ids(net.hand, 64), hidden=16, embed=4)
    return save_critic(critic, tmp_path_factory.mktemp("critic") / "c.pt", info={})


def test_select_critic_returns_the_likeliest_to_hold_of_the_same_candidates(
    net, batch, critic_file
):
    every = _draw(net, batch, num=3 * K, select="critic", critic=str(critic_file))
    best = _draw(net, batch, num=K, best_of=3, select="critic", critic=str(critic_file))
    p, dist = every.guidance.holding, every.guidance.distance
    assert p.shape == (2, 3 * K) and bool(((p >= 0) & (p <= 1)).all())
    touch = GuidanceConfig().touch_distance
    for b in range(2):
        ranked = sorted(range(3 * K), key=lambda i: (float(dist[b, i]) > touch, -float(p[b, i]), i))
        keep = sorted(ranked[:K])
        assert torch.equal(best.hand[b], every.hand[b, keep])
        # a hand's probability depends on that hand and the cloud, not on the other candidates
        torch.testing.assert_close(best.guidance.holding[b], p[b, keep])
    energy_pick = _draw(net, batch, num=K, best_of=3)
    assert not torch.equal(best.hand, every.hand[:, :K])
    assert not torch.equal(best.hand, energy_pick.hand)  # not the energy's choice either


def test_keep_best_by_critic_and_without_scores():
    hand = torch.arange(4, dtype=torch.float32)[None, :, None].expand(1, 4, 61).clone()
    report = dataclasses.replace(
        _report([0.0, 5.0, 1.0, 2.0]), holding=torch.tensor([[0.1, 0.9, float("nan"), 0.5]])
    )
    out = keep_best(GraspSamples(hand=hand, guidance=report), num_grasps=2, by="critic")
    assert out.hand[0, :, 0].tolist() == [1.0, 3.0]  # the two likeliest, NaN last
    assert out.guidance.holding[0].tolist() == pytest.approx([0.9, 0.5])
    unscored = keep_best(
        GraspSamples(hand=hand, guidance=_report([0.0] * 4)), num_grasps=2, by="critic"
    )
    assert unscored.hand[0, :, 0].tolist() == [0.0, 1.0]  # no scores: the first drawn
    with pytest.raises(ValueError, match="selection must be one of"):
        keep_best(GraspSamples(hand=hand, guidance=report), num_grasps=2, by="luck")


# ---------------------------------------------------------------------------------------------
# Distinct grasps first (GuidanceConfig.distinct): greedy non-maximum suppression
# ---------------------------------------------------------------------------------------------


def _hands(wrists, angles_deg, hand):
    """(1, M, 61) hands of mean shape, no finger pose, wrists (M, 3) m, rotations about z."""
    from s2hgrasp.hand.params import GLOBAL_ORIENT, TRANSL

    M = len(wrists)
    H = torch.zeros(1, M, 61)
    j0 = hand.rest_joints(torch.zeros(1, 10))[0, 0]
    H[0, :, TRANSL] = torch.tensor(wrists, dtype=torch.float32) - j0
    H[0, :, GLOBAL_ORIENT] = torch.tensor(
        [[0.0, 0.0, math.radians(a)] for a in angles_deg], dtype=torch.float32
    )
    return H


def test_same_grasp_matches_the_distinct_count_rule(hand):
    """Against the metric's own definition: scipy rotations and numpy distances of the wrists
    the hand layer puts at J0(β) + T, on random hands (and with shapes, so β matters)."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    from s2hgrasp.hand.params import BETAS, GLOBAL_ORIENT, TRANSL
    from s2hgrasp.metrics.diversity import SAME_ANGLE, SAME_WRIST
    from s2hgrasp.sampling import same_grasp

    g = torch.Generator().manual_seed(3)
    M = 24
    H = torch.zeros(2, M, 61)
    H[..., TRANSL] = 0.01 * torch.randn(2, M, 3, generator=g)
    H[..., GLOBAL_ORIENT] = 0.2 * torch.randn(2, M, 3, generator=g)
    H[..., BETAS] = torch.randn(2, M, 10, generator=g)
    got = same_grasp(H, hand)
    assert got.shape == (2, M, M) and bool(got.diagonal(dim1=1, dim2=2).all())
    wrist = hand.forward_vector(H.reshape(-1, 61)).joints[:, 0].reshape(2, M, 3).double().numpy()
    for b in range(2):
        rot = Rotation.from_rotvec(H[b, :, GLOBAL_ORIENT].double().numpy())
        angle = np.array(
            [[(rot[i].inv() * rot[j]).magnitude() for j in range(M)] for i in range(M)]
        )
        dist = np.linalg.norm(wrist[b][:, None] - wrist[b][None], axis=-1)
        ref = (dist <= SAME_WRIST) & (angle <= SAME_ANGLE)
        # pairs within 1e-5 of a threshold may fall either way in float32
        clear = (np.abs(dist - SAME_WRIST) > 1e-5) & (np.abs(angle - SAME_ANGLE) > 1e-5)
        assert np.array_equal(got[b].numpy()[clear], ref[clear])
        assert 0 < ref.sum() - M < M * (M - 1)  # both kinds of pairs occur


def test_distinct_selection_suppresses_copies_of_a_chosen_grasp(hand):
    from s2hgrasp.sampling import same_grasp

    # energies rank 0 < 1 < 2 < 3 < 4; grasps 1 and 2 are copies of 0 (1 cm / 10° away), 3 is
    # 5 cm away, 4 turned 90°
    H = _hands(
        [[0, 0, 0], [0.01, 0, 0], [0, 0.01, 0], [0.05, 0, 0], [0, 0, 0]], [0, 10, 0, 0, 90], hand
    )
    report = _report([0.0, 1.0, 2.0, 3.0, 4.0])
    plain = keep_best(GraspSamples(hand=H, guidance=report), num_grasps=3)
    assert torch.equal(plain.hand, H[:, [0, 1, 2]])
    same = same_grasp(H, hand)
    out = keep_best(GraspSamples(hand=H, guidance=report), num_grasps=3, same=same)
    assert torch.equal(out.hand, H[:, [0, 3, 4]])  # drawn order; 1 and 2 suppressed
    assert out.guidance.energy_after[0].tolist() == [0.0, 3.0, 4.0]
    # more grasps asked than there are distinct ones: the rest by rank
    four = keep_best(GraspSamples(hand=H, guidance=report), num_grasps=4, same=same)
    assert torch.equal(four.hand, H[:, [0, 1, 3, 4]])
    # all one grasp: exactly the plain choice
    one = torch.ones(1, 5, 5, dtype=torch.bool)
    assert torch.equal(
        keep_best(GraspSamples(hand=H, guidance=report), num_grasps=3, same=one).hand, plain.hand
    )


def test_distinct_selection_never_prefers_a_grasp_that_does_not_touch(hand):
    from s2hgrasp.sampling import same_grasp

    H = _hands([[0, 0, 0], [0.01, 0, 0], [0.2, 0, 0]], [0, 0, 0], hand)
    report = dataclasses.replace(
        _report([0.0, 1.0, -1.0]), distance=torch.tensor([[0.0, 0.001, 0.3]])
    )
    out = keep_best(
        GraspSamples(hand=H, guidance=report),
        num_grasps=2,
        touch_distance=0.005,
        same=same_grasp(H, hand),
    )
    # grasp 2 is different and of least energy but 30 cm away: the touching copy comes first
    assert torch.equal(out.hand, H[:, [0, 1]])


def test_distinct_sampling_chooses_among_the_same_candidates(net, batch):
    from s2hgrasp.metrics.diversity import SAME_ANGLE, SAME_WRIST
    from s2hgrasp.sampling import same_grasp

    rep = dataclasses.replace(GuidanceConfig().weights, repulsion=1.0)
    every = _draw(net, batch, num=3 * K, weights=rep)
    plain = _draw(net, batch, num=K, best_of=3, weights=rep)
    spread = _draw(net, batch, num=K, best_of=3, weights=rep, distinct=True)
    same = same_grasp(every.hand, net.hand)
    n_distinct = []
    for b in range(2):
        rows = [int(torch.nonzero((every.hand[b] == h).all(-1))[0]) for h in spread.hand[b]]
        assert rows == sorted(rows) and len(set(rows)) == K  # drawn order, no repeats
        sub = same[b][rows][:, rows]
        n_distinct.append(int((~sub).sum()))
        plain_rows = [int(torch.nonzero((every.hand[b] == h).all(-1))[0]) for h in plain.hand[b]]
        assert int((~same[b][rows][:, rows]).sum()) >= int(
            (~same[b][plain_rows][:, plain_rows]).sum()
        )
    assert SAME_WRIST > 0 and SAME_ANGLE > 0
    assert sum(n_distinct) > 0  # some chosen pairs differ: the check above can bite


@pytest.mark.parametrize("bad", [1, "yes", None])
def test_distinct_must_be_a_boolean(bad):
    with pytest.raises(ValueError, match="distinct"):
        GuidanceConfig(distinct=bad).validate()


# ---------------------------------------------------------------------------------------------
# Spread, then settle (GuidanceConfig.settle_steps)
# ---------------------------------------------------------------------------------------------


def test_settling_lowers_the_energy_without_repulsion_and_is_off_by_default(
    net, batch, make_problem
):
    """After refinement with repulsion, settle_steps more Adam steps without it, anchored at
    the spread hands: no grasp ends with more energy (repulsion left out) than it had spread,
    some end with less; settle_steps 0, or no repulsion, change nothing bit for bit."""
    rep = dataclasses.replace(GuidanceConfig().weights, repulsion=1.0)
    plain = dict(weights=rep, close_press=None, table_clearance=None)
    spread = _draw(net, batch, num=K, **plain)
    settled = _draw(net, batch, num=K, settle_steps=6, **plain)
    assert settled.guidance.refine_steps == spread.guidance.refine_steps + 6
    alone = make_problem(dataclasses.replace(GuidanceConfig(), weights=rep))
    alone = dataclasses.replace(alone, weights=dataclasses.replace(rep, repulsion=0.0))
    e_spread = guided.problem_energy(spread.hand, problem=alone)
    e_settled = guided.problem_energy(settled.hand, problem=alone)
    assert bool((e_settled <= e_spread + 1e-6).all())
    assert bool((e_settled < e_spread - 1e-6).any())
    assert torch.equal(settled.guidance.energy_after, e_settled)  # reported without repulsion
    # off: 0 steps, or no repulsion to settle from
    again = _draw(net, batch, num=K, settle_steps=0, **plain)
    assert torch.equal(again.hand, spread.hand)
    no_rep = dict(close_press=None, table_clearance=None)
    assert torch.equal(
        _draw(net, batch, num=K, settle_steps=6, **no_rep).hand,
        _draw(net, batch, num=K, **no_rep).hand,
    )


@pytest.mark.parametrize("bad", [-1, 1.5, True])
def test_settle_steps_must_be_a_nonnegative_integer(bad):
    with pytest.raises(ValueError, match="settle_steps"):
        GuidanceConfig(settle_steps=bad).validate()
