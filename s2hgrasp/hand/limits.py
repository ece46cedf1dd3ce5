"""Anatomical joint limits for MANO-format right hands: twist / spread / bend boxes per joint.

For each of the 15 finger joints an anatomical frame is derived from the model's REST joints
(β = 0, θ = 0):

- twist axis t: the bone direction, from the joint toward its child joint (the fingertip
  vertex for the last joint of a finger);
- bend axis b = normalize(t x n⊥), n⊥ the palm normal made perpendicular to t. With this
  sign a positive bend moves the child toward n, i.e. curls the finger toward the palm;
- spread axis s = b x t (= n⊥): abduction / adduction about the palm normal.

Palm normal of a right hand (pointing out of the palm): n = normalize(cross(index_mcp -
wrist, pinky_mcp - wrist)). The limits are a box on the joint's axis-angle expressed in that
frame, c = [t s b]ᵀ θ_j (radians), a first-order reading of the joint's rotation that is
accurate for the moderate angles of grasps.

Ranges (degrees; chosen from hand anatomy texts as loose bounds that keep the hand plausible,
not a measured fit):

============  ===========  =====================  =============
joint         twist        spread                 bend
============  ===========  =====================  =============
finger MCP    ±10          index ±18, middle ±12,  -10 … 90 (10° of
                           ring ±15, pinky ±20    hyperextension)
finger PIP    ±5           ±5                     0 … 100
finger DIP    ±5           ±5                     0 … 80
thumb CMC     ±40          ±40                    -20 … 60
thumb MCP     ±15          ±15                    0 … 60
thumb IP      ±5           ±5                     -10 … 90
============  ===========  =====================  =============

``penalty`` (squared violation, differentiable) and ``clamp`` (projection onto the box in
frame coordinates, identity for poses inside) act on (B, 45) hand poses. The frames assume a
right hand; for a left hand the palm normal formula would point out of the back of the hand.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor, nn

from s2hgrasp.hand.params import INDEX_MCP, JOINT_NAMES, PINKY_MCP, TIP_NAMES, WRIST

# (twist, spread, bend) ranges in degrees, per joint name (see module docstring).
_MCP_SPREAD_DEG = {"index": 18.0, "middle": 12.0, "ring": 15.0, "pinky": 20.0}
_THUMB_DEG = {
    "thumb_1": ((-40.0, 40.0), (-40.0, 40.0), (-20.0, 60.0)),
    "thumb_2": ((-15.0, 15.0), (-15.0, 15.0), (0.0, 60.0)),
    "thumb_3": ((-5.0, 5.0), (-5.0, 5.0), (-10.0, 90.0)),
}


def default_limits_deg() -> dict[str, tuple[tuple[float, float], ...]]:
    """The default (twist, spread, bend) (lower, upper) ranges in degrees per joint name."""
    table: dict[str, tuple[tuple[float, float], ...]] = {}
    for finger, spread in _MCP_SPREAD_DEG.items():
        table[f"{finger}_1"] = ((-10.0, 10.0), (-spread, spread), (-10.0, 90.0))
        table[f"{finger}_2"] = ((-5.0, 5.0), (-5.0, 5.0), (0.0, 100.0))
        table[f"{finger}_3"] = ((-5.0, 5.0), (-5.0, 5.0), (0.0, 80.0))
    table.update(_THUMB_DEG)
    return table


def palm_normal(joints: np.ndarray) -> np.ndarray:
    """Unit normal out of the palm of a right hand. joints: (16, 3) in MANO order."""
    n = np.cross(joints[INDEX_MCP] - joints[WRIST], joints[PINKY_MCP] - joints[WRIST])
    norm = np.linalg.norm(n)
    if norm < 1e-12:
        raise ValueError("wrist, index MCP and pinky MCP are collinear; no palm normal")
    return n / norm


def anatomical_frames(
    *, rest_joints: np.ndarray, parents: np.ndarray, tip_positions: np.ndarray
) -> np.ndarray:
    """(twist, spread, bend) axes of each finger joint.

    rest_joints: (16, 3) rest joint positions, MANO order. parents: (16,) with -1 at the root.
    tip_positions: (5, 3) rest fingertip positions, order thumb, index, middle, ring, pinky.
    Returns (15, 3, 3) float64; frames[j - 1][:, k] is axis k (twist, spread, bend) of joint j.
    """
    n = palm_normal(rest_joints)
    frames = np.zeros((15, 3, 3))
    for j in range(1, 16):
        children = np.flatnonzero(parents == j)
        if len(children) > 1:
            raise ValueError(f"joint {JOINT_NAMES[j]} has {len(children)} children")
        if len(children) == 1:
            child = rest_joints[children[0]]
        else:
            finger = JOINT_NAMES[j].split("_")[0]
            child = tip_positions[TIP_NAMES.index(finger)]
        t = child - rest_joints[j]
        if np.linalg.norm(t) < 1e-9:
            raise ValueError(f"joint {JOINT_NAMES[j]} has a zero-length bone")
        t = t / np.linalg.norm(t)
        n_perp = n - np.dot(n, t) * t
        if np.linalg.norm(n_perp) < 1e-6:
            raise ValueError(f"bone of {JOINT_NAMES[j]} is parallel to the palm normal")
        n_perp /= np.linalg.norm(n_perp)
        b = np.cross(t, n_perp)
        s = np.cross(b, t)
        frames[j - 1] = np.stack([t, s, b], axis=1)
    return frames


class JointLimits(nn.Module):
    """Box limits on (twist, spread, bend) of the 15 finger joints; moves with ``.to()``.

    frames: (15, 3, 3) axes (columns twist, spread, bend) per joint, orthonormal.
    lower, upper: (15, 3) radians.
    """

    def __init__(self, *, frames: Tensor, lower: Tensor, upper: Tensor) -> None:
        super().__init__()
        if frames.shape != (15, 3, 3) or lower.shape != (15, 3) or upper.shape != (15, 3):
            raise ValueError(
                "JointLimits needs frames (15, 3, 3), lower (15, 3), upper (15, 3); got "
                f"{tuple(frames.shape)}, {tuple(lower.shape)}, {tuple(upper.shape)}"
            )
        if torch.any(lower > upper):
            raise ValueError("JointLimits: a lower limit is above its upper limit")
        self.register_buffer("frames", frames, persistent=False)
        self.register_buffer("lower", lower, persistent=False)
        self.register_buffer("upper", upper, persistent=False)

    @classmethod
    def from_rest(
        cls,
        *,
        rest_joints: np.ndarray,
        parents: np.ndarray,
        tip_positions: np.ndarray,
        limits_deg: dict[str, tuple[tuple[float, float], ...]] | None = None,
        dtype: torch.dtype = torch.float32,
    ) -> JointLimits:
        """Limits for a model from its rest joints (see :func:`anatomical_frames`).

        limits_deg: joint name -> ((twist lo, hi), (spread lo, hi), (bend lo, hi)) in degrees;
        default :func:`default_limits_deg`.
        """
        table = default_limits_deg() if limits_deg is None else limits_deg
        missing = [name for name in JOINT_NAMES[1:] if name not in table]
        if missing:
            raise ValueError(f"joint limits missing for {missing}")
        frames = anatomical_frames(
            rest_joints=rest_joints, parents=parents, tip_positions=tip_positions
        )
        deg = np.array([table[name] for name in JOINT_NAMES[1:]], dtype=np.float64)  # (15, 3, 2)
        rad = deg * (math.pi / 180.0)
        return cls(
            frames=torch.as_tensor(frames, dtype=dtype),
            lower=torch.as_tensor(rad[:, :, 0], dtype=dtype),
            upper=torch.as_tensor(rad[:, :, 1], dtype=dtype),
        )

    def _check(self, hand_pose: Tensor) -> None:
        if not isinstance(hand_pose, Tensor) or hand_pose.ndim != 2 or hand_pose.shape[1] != 45:
            shape = tuple(hand_pose.shape) if isinstance(hand_pose, Tensor) else type(hand_pose)
            raise ValueError(f"hand_pose must have shape (B, 45), got {shape}")

    def components(self, hand_pose: Tensor) -> Tensor:
        """hand_pose: (B, 45) axis-angle. Returns (B, 15, 3) (twist, spread, bend), radians."""
        self._check(hand_pose)
        theta = hand_pose.reshape(-1, 15, 3)
        return torch.einsum("bjk,jkc->bjc", theta, self.frames.to(hand_pose.dtype))

    def from_components(self, components: Tensor) -> Tensor:
        """Inverse of :meth:`components`: (B, 15, 3) -> (B, 45)."""
        theta = torch.einsum("bjc,jkc->bjk", components, self.frames.to(components.dtype))
        return theta.reshape(-1, 45)

    def violation(self, hand_pose: Tensor) -> Tensor:
        """(B, 15, 3) amount (radians, >= 0) by which each component leaves its range."""
        c = self.components(hand_pose)
        lo, hi = self.lower.to(c.dtype), self.upper.to(c.dtype)
        return torch.relu(lo - c) + torch.relu(c - hi)

    def penalty(self, hand_pose: Tensor) -> Tensor:
        """(B,) sum of squared violations (rad²); 0 inside the limits, differentiable."""
        return self.violation(hand_pose).square().sum(dim=(1, 2))

    def clamp(self, hand_pose: Tensor) -> Tensor:
        """(B, 45) the pose with each component clamped to its range (exactly unchanged inside)."""
        c = self.components(hand_pose)
        lo, hi = self.lower.to(c.dtype), self.upper.to(c.dtype)
        delta = torch.minimum(torch.maximum(c, lo), hi) - c
        return hand_pose + self.from_components(delta)

    def contains(self, hand_pose: Tensor, *, tolerance: float = 1e-6) -> Tensor:
        """(B,) bool: every component within its range (up to ``tolerance`` radians)."""
        return (self.violation(hand_pose) <= tolerance).all(dim=2).all(dim=1)
