"""Penetration depth into the object and into the table plane (metrics 1 and 6).

- Penetration depth (cm): the largest distance to the object surface over the hand vertices
  that lie inside the object; 0 when none is inside. Computed from signed distances
  (``s2hgrasp.geometry.MeshQuery``, negative inside).
- Table penetration (cm): for a plane n·x + d = 0 with n pointing up (away from the table),
  the largest depth −(n·x + d)/|n| over hand vertices below it; 0 when none is below.
"""

from __future__ import annotations

import numpy as np

M_TO_CM = 100.0


def penetration_depth_cm(*, signed_distance: np.ndarray) -> float:
    """signed_distance: (V,) float, metres, of the hand vertices to the object (negative
    inside) -> depth of the deepest inside vertex, cm (0 if none inside)."""
    sd = np.asarray(signed_distance, dtype=np.float64)
    inside = sd < 0
    return float(-sd[inside].min() * M_TO_CM) if inside.any() else 0.0


def table_penetration_cm(*, points: np.ndarray, plane: np.ndarray) -> float:
    """points: (V, 3) float, metres; plane: (4,) [a, b, c, d] with a·x + b·y + c·z + d = 0
    and (a, b, c) pointing up -> depth of the lowest point below the plane, cm (0 if none)."""
    plane = np.asarray(plane, dtype=np.float64).reshape(-1)
    if plane.shape != (4,) or not np.all(np.isfinite(plane)):
        raise ValueError(f"plane must be 4 finite numbers [a, b, c, d], got {plane.tolist()}")
    norm = np.linalg.norm(plane[:3])
    if norm < 1e-12:
        raise ValueError("plane normal (a, b, c) must be non-zero")
    height = (np.asarray(points, dtype=np.float64) @ plane[:3] + plane[3]) / norm
    return float(max(0.0, -height.min()) * M_TO_CM) if len(height) else 0.0
