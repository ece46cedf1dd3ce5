"""The table as a hard constraint after guidance: hands lifted rigidly along the table normal
until every vertex clears the plane, checked against the skinned vertices."""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.guidance import EnergyWeights, ObjectSurface
from s2hgrasp.guidance.guided import GuidanceProblem, lift_above_table
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.params import HAND_DIM, TRANSL


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


def _problem(hand, plane: torch.Tensor, active: torch.Tensor) -> GuidanceProblem:
    B = plane.shape[0]
    pts = torch.randn(B, 8, 3)
    surface = ObjectSurface(points=pts, normals=torch.nn.functional.normalize(pts, dim=-1))
    return GuidanceProblem(
        surface=surface,
        plane=plane,
        active=active,
        hand=hand,
        weights=EnergyWeights(),
        vertex_ids=None,
    )


def _heights(hand, H: torch.Tensor, plane: torch.Tensor) -> torch.Tensor:
    B, K, _ = H.shape
    v = hand.forward_vector(H.reshape(B * K, HAND_DIM)).vertices.view(B, K, -1, 3)
    return (v * plane[:, None, None, :3]).sum(-1) + plane[:, None, None, 3]


def test_lift_clears_the_table_exactly_and_moves_only_along_the_normal(hand):
    n = torch.nn.functional.normalize(torch.tensor([0.2, -1.0, 0.3]), dim=0)
    plane = torch.cat([n, torch.tensor([0.1])])[None].repeat(2, 1)  # scene 1 inactive
    torch.manual_seed(0)
    H = torch.zeros(2, 3, HAND_DIM)
    H[..., TRANSL] = torch.randn(2, 3, 3) * 0.05
    before = _heights(hand, H, plane).min(-1).values
    # Put hand 0 of each scene 2 cm into the table and hand 2 well above it.
    H[:, 0, TRANSL] -= (before[:, 0, None] + 0.02) * n
    H[:, 2, TRANSL] += (0.05 - before[:, 2, None]) * n
    problem = _problem(hand, plane, active=torch.tensor([True, False]))
    out = lift_above_table(H, problem=problem, clearance=0.001)
    low = _heights(hand, out, plane).min(-1).values
    assert torch.allclose(
        low[0], torch.clamp(_heights(hand, H, plane).min(-1).values[0], min=0.001), atol=1e-5
    )
    assert float(low[0, 0]) == pytest.approx(0.001, abs=1e-5)
    shift = out[0, 0, TRANSL] - H[0, 0, TRANSL]
    assert torch.allclose(shift / shift.norm(), n, atol=1e-5)
    assert torch.equal(out[0, 2], H[0, 2])  # already clear: bit for bit
    assert torch.equal(out[1], H[1])  # inactive scene: untouched
    assert torch.equal(out[0, 0, :58], H[0, 0, :58])  # shape, pose and orientation kept
