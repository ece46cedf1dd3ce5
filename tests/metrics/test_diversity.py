"""Diversity of finger-joint axes and angles."""

from __future__ import annotations

import numpy as np
import pytest

from s2hgrasp.metrics import diversity


def test_identical_grasps_have_zero_diversity():
    pose = np.random.default_rng(0).normal(size=45)
    d = diversity(hand_pose=np.tile(pose, (20, 1)))
    assert d.axis_var == pytest.approx(0.0, abs=1e-20)
    assert d.angle_var == pytest.approx(0.0, abs=1e-20)


def test_random_set_matches_a_per_joint_numpy_reference():
    pose = np.random.default_rng(1).normal(scale=0.5, size=(50, 45))
    axis_vars, angle_vars = [], []
    for j in range(15):
        joint = pose[:, 3 * j : 3 * j + 3]
        angle = np.sqrt((joint**2).sum(axis=1))
        axis_vars += [np.var(joint[:, k] / angle) for k in range(3)]
        angle_vars.append(np.var(angle))
    d = diversity(hand_pose=pose)
    assert d.axis_var == pytest.approx(np.mean(axis_vars), rel=1e-12)
    assert d.angle_var == pytest.approx(np.mean(angle_vars), rel=1e-12)


def test_two_grasps_about_one_axis():
    a, b = 0.2, 0.8  # every joint turns about +x by a or b radians
    pose = np.zeros((2, 15, 3))
    pose[0, :, 0], pose[1, :, 0] = a, b
    d = diversity(hand_pose=pose.reshape(2, 45))
    assert d.angle_var == pytest.approx((b - a) ** 2 / 4)
    assert d.axis_var == pytest.approx(0.0, abs=1e-20)


def test_bad_shape():
    with pytest.raises(ValueError, match="45"):
        diversity(hand_pose=np.zeros((3, 48)))
