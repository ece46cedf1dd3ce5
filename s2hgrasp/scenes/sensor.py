"""Depth-sensor artifacts on a rendered depth image: flying pixels at depth edges.

The ray caster (``s2hgrasp.scenes.raycast``) returns one exact ray hit per pixel, plus optional
Gaussian depth noise. Real time-of-flight and stereo sensors also return **flying pixels**: a
pixel whose footprint straddles a depth edge (the rim of an object in front of the table
behind it) reports a depth between the two surfaces, so the back-projected cloud carries a
sparse "veil" of points hanging in the air along the camera rays behind the object's outline.
:func:`add_flying_pixels` adds them to a clean render so that the capture pipeline can be
measured, and tested, on what such a sensor delivers; ``s2hgrasp.capture.preprocess`` removes
them again (``PreprocessConfig.veil_angle_deg``).

The model: a pixel is on a depth edge when one of its four neighbours is farther or nearer by
more than ``min_jump``; with probability ``probability`` its depth becomes ``z + a (z_q - z)``,
``a`` uniform in (0, 1), toward the neighbour ``q`` of largest jump. Both sides of an edge
are affected (the object's rim and the table pixels next to it), one pixel wide. Pixels
without a return (``inf`` / NaN) are neither changed nor used as a partner.
"""

from __future__ import annotations

import numpy as np

__all__ = ["add_flying_pixels"]


def add_flying_pixels(
    depth: np.ndarray,
    *,
    probability: float,
    rng: np.random.Generator,
    min_jump: float = 0.02,
) -> np.ndarray:
    """A copy of ``depth`` (H, W) z-depth in metres with flying pixels at its depth edges.

    probability: chance that an edge pixel reports a mixed depth, in [0, 1].
    min_jump: the depth difference to a 4-neighbour that makes a pixel an edge pixel (metres).
    """
    depth = np.asarray(depth)
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got {depth.shape}")
    if not 0.0 <= probability <= 1.0:
        raise ValueError(f"probability must be in [0, 1], got {probability}")
    if not min_jump > 0.0:
        raise ValueError(f"min_jump must be > 0, got {min_jump}")
    out = depth.astype(np.float32, copy=True)
    if probability == 0.0:
        return out
    z = np.where(np.isfinite(depth), depth, np.nan).astype(np.float64)
    padded = np.pad(z, 1, constant_values=np.nan)
    h, w = z.shape
    # Jumps to the four neighbours (up, down, left, right): (4, H, W), NaN where either is missing.
    neighbours = np.stack(
        [
            padded[0:h, 1 : w + 1],
            padded[2 : h + 2, 1 : w + 1],
            padded[1 : h + 1, 0:w],
            padded[1 : h + 1, 2 : w + 2],
        ]
    )
    jump = neighbours - z[None]
    size = np.where(np.isfinite(jump), np.abs(jump), -1.0)
    best = np.argmax(size, axis=0)
    partner_jump = np.take_along_axis(jump, best[None], axis=0)[0]
    edge = np.take_along_axis(size, best[None], axis=0)[0] > min_jump
    hit = edge & (rng.random(z.shape) < probability)
    mix = rng.random(z.shape)
    out[hit] = (z + mix * partner_jump)[hit].astype(np.float32)
    return out
