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


def _about_z(deg: float) -> np.ndarray:
    return np.array([0.0, 0.0, np.deg2rad(deg)])


def test_cloud_diversity_of_one_grasp_repeated():
    from s2hgrasp.metrics import cloud_diversity

    K = 8
    d = cloud_diversity(
        wrist=np.tile([0.1, 0.0, 0.5], (K, 1)),
        global_orient=np.tile(_about_z(40.0), (K, 1)),
        hand_pose=np.zeros((K, 45)),
    )
    assert d.distinct == 1
    assert d.wrist_spread == pytest.approx(0.0, abs=1e-12)
    assert d.rotation_spread == pytest.approx(0.0, abs=1e-7)


def test_cloud_diversity_analytic_spreads_and_clusters():
    from s2hgrasp.metrics import cloud_diversity

    # Two wrists 10 cm apart (spread = 5 cm), orientations 0° and 90° about z.
    d = cloud_diversity(
        wrist=np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0]]),
        global_orient=np.stack([_about_z(0.0), _about_z(90.0)]),
        hand_pose=np.zeros((2, 45)),
    )
    assert d.wrist_spread == pytest.approx(0.05)
    assert d.rotation_spread == pytest.approx(np.pi / 2)
    assert d.distinct == 2
    # Three groups: near-copies within 1 cm / 10° merge, the groups are far apart.
    wrist = np.array([[0, 0, 0], [0.005, 0, 0], [0.2, 0, 0], [0.205, 0, 0], [0, 0.2, 0]])
    orient = np.stack([_about_z(a) for a in (0, 10, 0, 5, 0)])
    d = cloud_diversity(wrist=wrist, global_orient=orient, hand_pose=np.zeros((5, 45)))
    assert d.distinct == 3
    # Same wrist but orientations 60° apart: two grasps (the angle criterion alone splits).
    d = cloud_diversity(
        wrist=np.zeros((2, 3)),
        global_orient=np.stack([_about_z(0), _about_z(60)]),
        hand_pose=np.zeros((2, 45)),
    )
    assert d.distinct == 2


def test_cloud_diversity_pairwise_angle_matches_slow_reference():
    from scipy.spatial.transform import Rotation

    from s2hgrasp.metrics import cloud_diversity

    rng = np.random.default_rng(3)
    orient = Rotation.random(6, random_state=4).as_rotvec()
    ref = []
    for a in range(6):
        for b in range(a + 1, 6):
            Ra = Rotation.from_rotvec(orient[a]).as_matrix()
            Rb = Rotation.from_rotvec(orient[b]).as_matrix()
            cos = (np.trace(Ra.T @ Rb) - 1) / 2
            ref.append(np.arccos(np.clip(cos, -1, 1)))
    d = cloud_diversity(
        wrist=rng.normal(size=(6, 3)), global_orient=orient, hand_pose=np.zeros((6, 45))
    )
    assert d.rotation_spread == pytest.approx(np.mean(ref), rel=1e-9)


def test_cloud_diversity_bad_shapes():
    from s2hgrasp.metrics import cloud_diversity

    with pytest.raises(ValueError, match="wrist"):
        cloud_diversity(
            wrist=np.zeros((0, 3)), global_orient=np.zeros((0, 3)), hand_pose=np.zeros((0, 45))
        )
