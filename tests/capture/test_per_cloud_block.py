"""grasps.json's per_cloud_diversity block (``s2hgrasp.capture.pipeline.per_cloud_block``) on
hand-made grasps with known spreads."""

from __future__ import annotations

import numpy as np
import pytest

from s2hgrasp.capture.pipeline import per_cloud_block
from s2hgrasp.inference import GraspResult
from s2hgrasp.sampling import SamplingConfig


def _result(wrists: np.ndarray, angles_deg: list[float]) -> GraspResult:
    K = len(wrists)
    hand = np.zeros((K, 61), dtype=np.float32)
    hand[:, 57] = np.radians(angles_deg)  # global orientation about z
    joints = np.zeros((K, 21, 3), dtype=np.float32)
    joints[:, 0] = wrists
    return GraspResult(
        hand=hand,
        vertices=np.zeros((K, 4, 3), dtype=np.float32),
        faces=np.zeros((1, 3), dtype=np.int64),
        joints=joints,
        table_plane=None,
        seed=0,
        steps=None,
        eta=None,
        sampling=SamplingConfig(),
    )


def test_three_far_apart_grasps_and_one_grasp():
    wrists = np.array([[0.0, 0.0, 0.5], [0.1, 0.0, 0.5], [0.0, 0.1, 0.5]])
    block = per_cloud_block(_result(wrists, [0.0, 0.0, 90.0]))
    assert block["grasps"] == 3 and block["distinct"] == 3 and block["at_least_3_distinct"]
    # RMS distance from the mean wrist: sqrt(var_x + var_y) = sqrt(2 · (2/9) · 0.01).
    assert block["wrist_spread"] == pytest.approx(np.sqrt(2 * 2 / 9 * 0.01), rel=1e-6)
    # Pairwise angles 0°, 90°, 90°: mean 60°.
    assert block["mean_pairwise_rotation"] == pytest.approx(np.radians(60.0), rel=1e-6)
    assert block["same_wrist"] == 0.02 and block["same_angle"] == pytest.approx(np.radians(30))
    # Near-copies: one distinct grasp.
    near = per_cloud_block(_result(wrists * 0.01 + [0, 0, 0.5], [0.0, 5.0, 10.0]))
    assert near["distinct"] == 1 and not near["at_least_3_distinct"]
    assert per_cloud_block(_result(wrists[:1], [0.0])) is None
