"""Grasp diversity: variance of finger-joint rotation axes and angles, and per-cloud spread.

For the 15 finger joints of θ (wrist excluded) each joint's axis-angle vector θ_j is split
into its angle |θ_j| (radians) and unit axis θ_j/|θ_j|. The variance across all grasps
(population variance, numpy's default ddof=0) is averaged over the joints (and the three axis
components) to give σ²_axis and σ²_angle. Tables print them ×10⁻². A joint with zero
rotation has no axis; its axis is taken as the zero vector.

``cloud_diversity`` measures the K grasps sampled for ONE cloud (is the generator giving
different grasps of the same scene, or one grasp K times?): the wrist spread, the mean pairwise
angle between the hands' global orientations, σ²_axis / σ²_angle within the cloud, and the
number of distinct grasps — clusters under complete linkage where two grasps are "the same"
when their wrists are within ``same_wrist`` (2 cm, ``SAME_WRIST``) AND their orientations
within ``same_angle`` (30°, ``SAME_ANGLE``) of each other. Complete linkage means every two
members of one cluster satisfy both thresholds, so a chain of small steps never merges two
far-apart grasps. Evaluation and ``scripts/sample.py`` also report whether a cloud has at
least ``MIN_DISTINCT`` (3) distinct grasps.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import pdist
from scipy.spatial.transform import Rotation

NUM_FINGER_JOINTS = 15
SAME_WRIST = 0.02
"""metres: wrists closer than this (and orientations within ``SAME_ANGLE``) are one grasp."""
SAME_ANGLE = float(np.deg2rad(30.0))
"""radians: orientations closer than this (and wrists within ``SAME_WRIST``) are one grasp."""
MIN_DISTINCT = 3
"""A cloud "has diverse grasps" when at least this many of its K are distinct."""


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


@dataclasses.dataclass(frozen=True)
class CloudDiversity:
    """Spread of the K grasps of one cloud.

    wrist_spread: metres, sqrt of the summed per-axis variance of the wrist positions (the RMS
    distance of a wrist from their mean). rotation_spread: radians, the mean over pairs of the
    angle of R_i^T R_j. axis_var / angle_var: ``diversity`` of these K grasps. distinct: number
    of clusters (see the module docstring); 1 for K = 1.
    """

    wrist_spread: float
    rotation_spread: float
    axis_var: float
    angle_var: float
    distinct: int


def cloud_diversity(
    *,
    wrist: np.ndarray,
    global_orient: np.ndarray,
    hand_pose: np.ndarray,
    same_wrist: float = SAME_WRIST,
    same_angle: float = SAME_ANGLE,
) -> CloudDiversity:
    """Diversity of the K grasps of one cloud.

    wrist: (K, 3) float wrist-joint positions, metres (any common frame).
    global_orient: (K, 3) float axis-angle hand orientations in the same frame.
    hand_pose: (K, 45) float finger joints (MANO order). same_wrist (metres) / same_angle
    (radians): the thresholds under which two grasps count as one.
    """
    wrist = np.asarray(wrist, dtype=np.float64)
    orient = np.asarray(global_orient, dtype=np.float64)
    K = len(wrist)
    if K == 0 or wrist.shape != (K, 3) or orient.shape != (K, 3):
        raise ValueError(
            f"wrist and global_orient must be (K>0, 3), got {wrist.shape} and {orient.shape}"
        )
    if np.asarray(hand_pose).shape[0] != K:
        raise ValueError(f"hand_pose must have {K} rows, got {np.asarray(hand_pose).shape}")
    if not (same_wrist > 0 and same_angle > 0):
        raise ValueError("same_wrist and same_angle must be > 0")
    d = diversity(hand_pose=hand_pose)
    spread = float(np.sqrt(wrist.var(axis=0).sum()))
    if K == 1:
        return CloudDiversity(spread, 0.0, d.axis_var, d.angle_var, 1)
    rot = Rotation.from_rotvec(orient)
    i, j = np.triu_indices(K, k=1)
    angles = (rot[i].inv() * rot[j]).magnitude()  # (K(K-1)/2,) in the order of pdist
    dist = pdist(wrist)
    # Normalised so that "the same grasp" is distance <= 1 on both criteria at once.
    combined = np.maximum(dist / same_wrist, angles / same_angle)
    labels = fcluster(linkage(combined, method="complete"), t=1.0, criterion="distance")
    return CloudDiversity(
        wrist_spread=spread,
        rotation_spread=float(angles.mean()),
        axis_var=d.axis_var,
        angle_var=d.angle_var,
        distinct=int(labels.max()),
    )
