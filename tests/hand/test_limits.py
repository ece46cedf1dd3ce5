"""Anatomical joint limits: frames, penalty, clamp, and the bend sign checked geometrically."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hand_fixtures import check_bend_geometry

from s2hgrasp.hand.limits import default_limits_deg, palm_normal
from s2hgrasp.hand.params import JOINT_NAMES


def test_frames_are_right_handed_orthonormal(synthetic_hand):
    F = synthetic_hand.joint_limits.frames
    eye = torch.eye(3, dtype=F.dtype).expand(15, 3, 3)
    torch.testing.assert_close(F.transpose(1, 2) @ F, eye, atol=1e-12, rtol=0)
    torch.testing.assert_close(torch.linalg.det(F), torch.ones(15, dtype=F.dtype))
    # Twist axes point from each joint toward its child.
    J = synthetic_hand.joint_template
    torch.testing.assert_close(F[0][:, 0], (J[2] - J[1]) / (J[2] - J[1]).norm())


def test_bend_curls_toward_the_palm(synthetic_hand):
    check_bend_geometry(synthetic_hand)


def test_inside_pose_has_zero_penalty_and_is_unchanged(synthetic_hand):
    limits = synthetic_hand.joint_limits
    g = torch.Generator().manual_seed(0)
    u = torch.rand(8, 15, 3, generator=g, dtype=torch.float64)
    comps = limits.lower + (0.05 + 0.9 * u) * (limits.upper - limits.lower)
    pose = limits.from_components(comps)
    torch.testing.assert_close(limits.components(pose), comps, atol=1e-12, rtol=0)
    assert torch.all(limits.penalty(pose) == 0)
    assert torch.all(limits.contains(pose))
    assert torch.equal(limits.clamp(pose), pose)
    assert torch.all(limits.penalty(torch.zeros(1, 45, dtype=torch.float64)) == 0)


def test_violating_pose_is_clamped_onto_the_boundary(synthetic_hand):
    limits = synthetic_hand.joint_limits
    comps = 0.5 * (limits.lower + limits.upper).expand(2, 15, 3).clone()
    comps[0, 0, 2] = limits.upper[0, 2] + 0.3  # index MCP bent too far
    comps[1, 12, 1] = limits.lower[12, 1] - 0.2  # thumb CMC spread too far
    comps[1, 5, 0] = limits.upper[5, 0] + 0.1  # middle DIP twisted
    pose = limits.from_components(comps).requires_grad_(True)
    penalty = limits.penalty(pose)
    torch.testing.assert_close(
        penalty.detach(), torch.tensor([0.09, 0.05], dtype=torch.float64), atol=1e-12, rtol=0
    )
    clamped = limits.clamp(pose.detach())
    c = limits.components(clamped)
    assert torch.all(limits.contains(clamped)) and torch.all(limits.penalty(clamped) < 1e-24)
    torch.testing.assert_close(c[0, 0, 2], limits.upper[0, 2])
    torch.testing.assert_close(c[1, 12, 1], limits.lower[12, 1])
    torch.testing.assert_close(c[1, 5, 0], limits.upper[5, 0])
    untouched = torch.ones(2, 15, 3, dtype=torch.bool)
    untouched[0, 0, 2] = untouched[1, 12, 1] = untouched[1, 5, 0] = False
    torch.testing.assert_close(c[untouched], comps[untouched], atol=1e-12, rtol=0)
    # The gradient points out of the box: a descent step moves the pose back inside.
    penalty.sum().backward()
    grad = pose.grad
    inward = clamped - pose.detach()
    assert torch.all((-grad * inward).sum(dim=1) > 0)
    stepped = pose.detach() - 0.25 * grad
    assert torch.all(limits.penalty(stepped) < penalty.detach())


def test_default_table_matches_the_documented_ranges():
    table = default_limits_deg()
    assert set(table) == set(JOINT_NAMES[1:])
    assert table["index_1"][2] == (-10.0, 90.0) and table["index_2"][2] == (0.0, 100.0)
    assert table["middle_3"][2] == (0.0, 80.0) and table["thumb_1"] == (
        (-40.0, 40.0),
        (-40.0, 40.0),
        (-20.0, 60.0),
    )
    assert table["index_1"][1][1] > table["middle_1"][1][1] < table["pinky_1"][1][1]


def test_limits_validate_input(synthetic_hand):
    with pytest.raises(ValueError, match=r"\(B, 45\)"):
        synthetic_hand.joint_limits.penalty(torch.zeros(2, 44, dtype=torch.float64))


def test_palm_normal_of_the_rest_frame():
    joints = np.zeros((16, 3))
    joints[1] = [0.09, 0.0, -0.02]  # index MCP toward the thumb side (-z)
    joints[7] = [0.08, 0.0, 0.03]  # pinky MCP
    np.testing.assert_allclose(palm_normal(joints), [0.0, -1.0, 0.0], atol=1e-12)
    assert math.isclose(np.linalg.norm(palm_normal(joints)), 1.0)
