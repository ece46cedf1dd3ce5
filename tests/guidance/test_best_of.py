"""Selection among candidates (``GuidanceConfig.best_of``, ``s2hgrasp.sampling.keep_best``):
the returned grasps are the least-energy ones of the very draws a larger request returns."""

from __future__ import annotations

import dataclasses

import pytest
import torch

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
