"""Contact: a hand vertex inside the object or within 5 mm of its surface (metric 4).

The contact ratio of a method is the share of its grasps with contact. ``fingers_in_contact``
counts the five fingers (labels 0..4 per vertex, −1 for palm and the rest) that have at least
one vertex in contact; the grasp synthesizer uses it.
"""

from __future__ import annotations

import numpy as np

CONTACT_THRESHOLD_M = 0.005


def in_contact(*, signed_distance: np.ndarray, threshold: float = CONTACT_THRESHOLD_M) -> bool:
    """signed_distance: (V,) float, metres (negative inside) -> any vertex within threshold."""
    return bool(np.any(np.asarray(signed_distance) < threshold))


def fingers_in_contact(
    *,
    signed_distance: np.ndarray,
    vertex_finger: np.ndarray,
    threshold: float = CONTACT_THRESHOLD_M,
) -> int:
    """Number of fingers (0..5) with a vertex inside or within ``threshold`` of the object.

    signed_distance: (V,) float, metres; vertex_finger: (V,) int, finger 0..4 or −1.
    """
    sd = np.asarray(signed_distance)
    labels = np.asarray(vertex_finger)
    if labels.shape != sd.shape:
        raise ValueError(f"vertex_finger must have shape {sd.shape}, got {labels.shape}")
    touching = labels[(sd < threshold) & (labels >= 0)]
    if touching.size and touching.max() > 4:
        raise ValueError("vertex_finger labels must be 0..4 for fingers or -1")
    return int(np.unique(touching).size)
