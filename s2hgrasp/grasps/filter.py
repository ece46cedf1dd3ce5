"""Metric-based filter for grasp candidates.

Every candidate — synthesized or imported — is scored with the evaluation protocol of
``s2hgrasp.metrics`` (docs/design.md, metric protocol) and kept only if it is in contact,
its simulation displacement is below ``max_displacement_cm`` (3 cm), its GraspTTA penetration
volume is below ``max_penetration_volume_cm3`` (4 cm³) and, when a table is given, no hand
vertex lies below it. The thresholds live in :class:`FilterConfig` so a YAML file or an
override can change them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch


@dataclass
class FilterConfig:
    """Thresholds a grasp must meet to be kept (the issue's defaults)."""

    require_contact: bool = True
    max_displacement_cm: float = 3.0
    max_penetration_volume_cm3: float = 4.0
    # Optional extra bounds, off by default (None): the issue does not ask for them.
    max_penetration_depth_cm: float | None = None
    min_fingers_in_contact: int = 0
    # With a table: hand vertices may not go below it by more than this.
    max_table_penetration_cm: float = 0.0
    # Gravity in the object frame for the simulation (m/s²); with a table, −9.8 × its normal.
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.8)


class MetricsLike(Protocol):
    penetration_depth_cm: float
    penetration_volume_cm3: float
    displacement_cm: float
    contact: bool
    table_penetration_cm: float
    fingers_in_contact: int


def rejection_reason(*, metrics: MetricsLike, cfg: FilterConfig, has_table: bool) -> str | None:
    """Why a scored grasp fails the filter (the first failed test), or None if it passes."""
    if cfg.require_contact and not metrics.contact:
        return "no contact"
    if not metrics.displacement_cm < cfg.max_displacement_cm:
        return "displacement"
    if not metrics.penetration_volume_cm3 < cfg.max_penetration_volume_cm3:
        return "penetration volume"
    if cfg.max_penetration_depth_cm is not None and not (
        metrics.penetration_depth_cm < cfg.max_penetration_depth_cm
    ):
        return "penetration depth"
    if metrics.fingers_in_contact < cfg.min_fingers_in_contact:
        return "fingers in contact"
    if has_table and metrics.table_penetration_cm > cfg.max_table_penetration_cm:
        return "below table"
    return None


def passes_filter(*, metrics: MetricsLike, cfg: FilterConfig, has_table: bool) -> bool:
    """True when ``metrics`` meet every threshold of ``cfg``."""
    return rejection_reason(metrics=metrics, cfg=cfg, has_table=has_table) is None


# MANO joint order of the 16 skinning joints: 0 wrist, 1–3 index, 4–6 middle, 7–9 pinky,
# 10–12 ring, 13–15 thumb. Finger labels of fingers_in_contact: 0 thumb, 1 index, 2 middle,
# 3 ring, 4 pinky, −1 palm / other.
JOINT_FINGER = np.array([-1, 1, 1, 1, 2, 2, 2, 4, 4, 4, 3, 3, 3, 0, 0, 0], dtype=np.int8)


def vertex_finger_labels(*, skinning_weights: np.ndarray | torch.Tensor) -> np.ndarray:
    """Which finger each hand vertex belongs to, from its dominant skinning joint.

    skinning_weights: (V, 16) LBS weights in MANO joint order -> (V,) int8 in −1..4
    The proximal phalanx follows the MCP joint (joints 1, 4, 7, 10, 13), so a vertex counts
    for a finger from the knuckle outward; the palm and the wrist are −1.
    """
    w = np.asarray(torch.as_tensor(skinning_weights).detach().cpu().numpy())
    if w.ndim != 2 or w.shape[1] != 16:
        raise ValueError(f"skinning weights must have shape (V, 16), got {w.shape}")
    return JOINT_FINGER[w.argmax(axis=1)]
