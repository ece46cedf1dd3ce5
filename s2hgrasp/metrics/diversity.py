"""Grasp diversity: variance of finger-joint rotation axes and angles (DESIGN.md 5).

For the 15 finger joints of θ (wrist excluded) each joint's axis-angle vector θ_j is split
into its angle |θ_j| (radians) and unit axis θ_j/|θ_j|. The variance across all grasps
(population variance, numpy's default ddof=0) is averaged over the joints (and the three axis
components) to give σ²_axis and σ²_angle. Tables print them ×10⁻². A joint with zero
rotation has no axis; its axis is taken as the zero vector.
"""

from __future__ import annotations

import dataclasses

import numpy as np

NUM_FINGER_JOINTS = 15


@dataclasses.dataclass(frozen=True)
class Diversity:
    axis_var: float
    angle_var: float


def diversity(*, hand_pose: np.ndarray) -> Diversity:
    """hand_pose: (N, 45) float, radians, 15 finger joints × axis-angle (MANO order)."""
    pose = np.asarray(hand_pose, dtype=np.float64)
    if pose.ndim != 2 or pose.shape[1] != 3 * NUM_FINGER_JOINTS or len(pose) == 0:
        raise ValueError(f"hand_pose must have shape (N>0, 45), got {pose.shape}")
    joints = pose.reshape(len(pose), NUM_FINGER_JOINTS, 3)  # (N, 15, 3)
    angle = np.linalg.norm(joints, axis=-1)  # (N, 15)
    axis = np.divide(
        joints, angle[..., None], out=np.zeros_like(joints), where=angle[..., None] > 1e-12
    )
    return Diversity(
        axis_var=float(axis.var(axis=0).mean()),
        angle_var=float(angle.var(axis=0).mean()),
    )
