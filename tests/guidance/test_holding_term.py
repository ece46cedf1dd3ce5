"""The holding critic as a refinement term (``GuidanceConfig.holding_weight``,
``s2hgrasp.guidance.critic.holding_objective``): it is −log of the probability the critic
reports, its gradient reaches the 61-vector, inactive scenes get none of it, and refinement
with it raises the critic's probability of the same draws."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from s2hgrasp.guidance import guided
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.guidance.critic import holding_objective, holding_probability
from s2hgrasp.sampling import SamplingConfig, sample_grasps

K = 4


def _drawn(net, batch):
    return sample_grasps(
        net,
        batch["points"],
        num_grasps=K,
        config=SamplingConfig(steps=4, guidance=GuidanceConfig(mode="none")),
        generator=torch.Generator().manual_seed(1),
        point_labels=batch["point_labels"],
        table_plane=batch["table_plane"],
    ).hand


def test_the_term_is_minus_log_the_reported_probability(net, batch, make_problem):
    H = _drawn(net, batch)
    problem = make_problem(GuidanceConfig())
    term = holding_objective(problem=problem, critic=None)(H)
    p = holding_probability(H, problem=problem, critic=None)
    assert term.shape == (2, K)
    torch.testing.assert_close(term, -torch.log(p), atol=1e-4, rtol=1e-4)


def test_the_gradient_reaches_the_hand_and_skips_inactive_scenes(net, batch, make_problem):
    H = _drawn(net, batch)
    problem = make_problem(GuidanceConfig())
    problem.active = torch.tensor([True, False])
    objective = holding_objective(problem=problem, critic=None)
    u = H.clone().requires_grad_(True)
    value = objective(u)
    (g,) = torch.autograd.grad(value.sum(), u)
    assert torch.all(value[1] == 0) and torch.all(value[0] > 0)
    assert torch.isfinite(g).all()
    assert torch.all(g[1] == 0)
    assert torch.all(g[0].abs().sum(-1) > 0)  # every grasp of the active scene is pushed


def test_refinement_with_the_term_raises_the_critics_probability(net, batch, make_problem):
    H = _drawn(net, batch)
    plain = GuidanceConfig(close_press=None)
    held = dataclasses.replace(plain, holding_weight=1.0)
    problem = make_problem(plain)
    p = {}
    for name, config in (("plain", plain), ("held", held)):
        out = guided.refine(H, problem=problem, config=config, normalizer=net.normalizer).hand
        assert torch.isfinite(out).all()
        p[name] = holding_probability(out, problem=problem, critic=None)
    assert float(p["held"].mean()) > float(p["plain"].mean()) + 0.02
    assert float((p["held"] > p["plain"]).float().mean()) >= 0.75


def test_weight_zero_is_the_plain_refinement_bit_for_bit(net, batch, make_problem):
    H = _drawn(net, batch)
    config = GuidanceConfig()
    problem = make_problem(config)
    a = guided.refine(H, problem=problem, config=config, normalizer=net.normalizer).hand
    b = guided.refine(
        H,
        problem=problem,
        config=dataclasses.replace(config, holding_weight=0.0, critic="/no/such/critic.pt"),
        normalizer=net.normalizer,
    ).hand
    assert torch.equal(a, b)  # the critic is not even loaded


def test_config_checks_the_weight_and_the_critic_file(tmp_path):
    GuidanceConfig(holding_weight=0.5).validate()  # the shipped critic
    with pytest.raises(ValueError, match="holding_weight must be >= 0"):
        GuidanceConfig(holding_weight=-1.0).validate()
    with pytest.raises(ValueError, match="no such file"):
        GuidanceConfig(holding_weight=0.5, critic=str(tmp_path / "none.pt")).validate()
