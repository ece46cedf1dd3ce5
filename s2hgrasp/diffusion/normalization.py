"""Per-parameter normalization of the 61-vector to about [−1, 1] (S2HGrasp, sec. 3.3).

The paper normalizes each group of hand parameters "based on its meaning and range" before
adding noise. Here every dimension gets an affine map ``x_n = (x − centre) / half_range`` from
a documented box ``[low, high]``, so the inverse is exact:

- β (10): the MANO shape prior is N(0, I); ±3 (three standard deviations) maps to ±1.
- θ (45): 15 joints × axis-angle (x, y, z) in MANO joint order. Per joint a box per component,
  wide enough for grasping poses of both the open hand and MANO (their joint axes need not
  agree in sign, so the boxes are symmetric): the bend component covers ±2.0 rad (a fully curled
  finger bends about 1.6 rad per joint), twist and spread ±0.6 rad at the knuckles (MCP) and
  ±0.4 rad at the distal joints; the thumb's three joints, whose axes are oblique to the palm,
  get ±1.6 rad on every component. Bend is taken to be the z component for the index…ring
  fingers (the open hand's rest frame: fingers along +x, palm normal −y, so curling is about z).
- R (3): axis-angle components lie in [−π, π]; divided by π.
- T (3): translation in the model's re-centred frame (cloud centroid at the origin); a wrist
  placed to grasp an object in a tabletop view lies within ±0.25 m of the centroid.

Values outside the boxes are allowed (they map beyond ±1); nothing is clipped here.
"""

from __future__ import annotations

import math

import torch

from s2hgrasp.hand.params import BETAS, GLOBAL_ORIENT, HAND_DIM, HAND_POSE, TRANSL

__all__ = ["HandNormalizer", "default_bounds"]

BETA_BOUND = 3.0
ROT_BOUND = math.pi
TRANSL_BOUND_M = 0.25
# Per-joint symmetric bounds (x, y, z) in radians, MANO joint order without the wrist:
# index 1-3, middle 1-3, pinky 1-3, ring 1-3, thumb 1-3.
_FINGER_BOUNDS = ((0.6, 0.6, 2.0), (0.4, 0.4, 2.0), (0.4, 0.4, 2.0))
_THUMB_BOUNDS = ((1.6, 1.6, 1.6),) * 3
THETA_BOUNDS: tuple[tuple[float, float, float], ...] = _FINGER_BOUNDS * 4 + _THUMB_BOUNDS


def default_bounds(
    transl_bound: float = TRANSL_BOUND_M,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The documented box: (low (61,), high (61,)) float64, in the 61-vector order.

    transl_bound: half-width in metres of the translation box (re-centred frame).
    """
    high = torch.empty(HAND_DIM, dtype=torch.float64)
    high[BETAS] = BETA_BOUND
    high[HAND_POSE] = torch.tensor(THETA_BOUNDS, dtype=torch.float64).reshape(-1)
    high[GLOBAL_ORIENT] = ROT_BOUND
    high[TRANSL] = transl_bound
    return -high, high


class HandNormalizer:
    """Affine per-dimension map of H (…, 61) to about [−1, 1] and back.

    low, high: (61,) box per dimension (``high > low``); None uses ``default_bounds``.
    Not an nn.Module: it has no learned state. ``to(device)`` is not needed: the buffers follow
    the input's device and dtype on each call.
    """

    def __init__(self, low: torch.Tensor | None = None, high: torch.Tensor | None = None) -> None:
        if (low is None) != (high is None):
            raise ValueError("give both low and high, or neither")
        if low is None:
            low, high = default_bounds()
        low = torch.as_tensor(low, dtype=torch.float64)
        high = torch.as_tensor(high, dtype=torch.float64)
        if low.shape != (HAND_DIM,) or high.shape != (HAND_DIM,):
            raise ValueError(f"low and high must be ({HAND_DIM},)")
        if not bool((high > low).all()):
            raise ValueError("every dimension needs high > low")
        self.low = low
        self.high = high
        self.centre = (high + low) / 2
        self.half_range = (high - low) / 2

    def _buffers(self, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if like.shape[-1] != HAND_DIM:
            raise ValueError(f"hand parameters must end in {HAND_DIM}, got {tuple(like.shape)}")
        return (
            self.centre.to(device=like.device, dtype=like.dtype),
            self.half_range.to(device=like.device, dtype=like.dtype),
        )

    def normalize(self, H: torch.Tensor) -> torch.Tensor:
        """H: (…, 61) physical parameters (re-centred frame) -> (…, 61) normalized."""
        centre, half = self._buffers(H)
        return (H - centre) / half

    def denormalize(self, H_n: torch.Tensor) -> torch.Tensor:
        """H_n: (…, 61) normalized -> (…, 61) physical parameters. Exact inverse of normalize."""
        centre, half = self._buffers(H_n)
        return H_n * half + centre
