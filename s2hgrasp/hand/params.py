"""The 61-vector of hand parameters and the one rigid transform of it.

S2HGrasp (Wang et al., CVPR 2024, Sec. 3) writes a grasp as ``H = [β (10) | θ (45) | R (3) |
T (3)]``: MANO shape, 15 finger joints x axis-angle in MANO joint order, the global
orientation (axis-angle about the wrist joint) and the translation, with smplx's meaning
``vertices = LBS(β, θ, R) + T``. θ = 0 is the flat hand (flat_hand_mean).

Because R acts about the wrist joint J0(β), a rigid motion (Rc, tc) of a posed hand maps
``R' = Rc R`` and ``T' = Rc (J0 + T) + tc - J0`` (not ``Rc T + tc``):
:func:`transform_hand_params` is the one place that does this.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import torch
from torch import Tensor

from s2hgrasp.hand.lbs import axis_angle_to_matrix, matrix_to_axis_angle

if TYPE_CHECKING:
    from s2hgrasp.hand.layer import HandLayer

HAND_DIM = 61
NUM_BETAS = 10
NUM_HAND_JOINTS = 15
BETAS = slice(0, 10)
HAND_POSE = slice(10, 55)
GLOBAL_ORIENT = slice(55, 58)
TRANSL = slice(58, 61)

# MANO joint order (16 joints): wrist, then index, middle, pinky, ring, thumb, 3 joints each
# from the palm outwards. "<finger>_k" is the joint at the base of phalanx k (and names the
# bone it drives: the phalanx itself).
JOINT_NAMES: tuple[str, ...] = (
    "wrist",
    "index_1",
    "index_2",
    "index_3",
    "middle_1",
    "middle_2",
    "middle_3",
    "pinky_1",
    "pinky_2",
    "pinky_3",
    "ring_1",
    "ring_2",
    "ring_3",
    "thumb_1",
    "thumb_2",
    "thumb_3",
)
# Fingertip order of the 5 extra keypoints (joints 16..20 of HandOutput.joints).
TIP_NAMES: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")
KEYPOINT_NAMES: tuple[str, ...] = JOINT_NAMES + tuple(f"{f}_tip" for f in TIP_NAMES)
# Joint indices of the named landmarks used for the palm frame.
WRIST, INDEX_MCP, MIDDLE_MCP, PINKY_MCP, RING_MCP, THUMB_CMC = 0, 1, 4, 7, 10, 13

_KEYS = ("betas", "hand_pose", "global_orient", "transl")
_SLICES = (BETAS, HAND_POSE, GLOBAL_ORIENT, TRANSL)


def _check_vector(H: Tensor) -> None:
    if not isinstance(H, Tensor):
        raise TypeError(f"hand parameters must be a torch.Tensor, got {type(H).__name__}")
    if H.ndim != 2 or H.shape[1] != HAND_DIM:
        raise ValueError(f"hand parameters must have shape (B, {HAND_DIM}), got {tuple(H.shape)}")


def split_hand_params(H: Tensor) -> dict[str, Tensor]:
    """Split (B, 61) into the hand layer's keyword inputs.

    Returns {"betas": (B, 10), "hand_pose": (B, 45), "global_orient": (B, 3),
    "transl": (B, 3)} (views of H), so that ``hand(**split_hand_params(H))`` works.
    """
    _check_vector(H)
    return {key: H[:, sl] for key, sl in zip(_KEYS, _SLICES, strict=True)}


def join_hand_params(
    *, betas: Tensor, hand_pose: Tensor, global_orient: Tensor, transl: Tensor
) -> Tensor:
    """Concatenate (B, 10), (B, 45), (B, 3), (B, 3) into the (B, 61) vector."""
    parts = (betas, hand_pose, global_orient, transl)
    for key, part, sl in zip(_KEYS, parts, _SLICES, strict=True):
        width = sl.stop - sl.start
        if not isinstance(part, Tensor) or part.ndim != 2 or part.shape[1] != width:
            shape = tuple(part.shape) if isinstance(part, Tensor) else type(part).__name__
            raise ValueError(f"{key} must be a tensor of shape (B, {width}), got {shape}")
    if len({p.shape[0] for p in parts}) != 1:
        raise ValueError(f"batch sizes differ: {[p.shape[0] for p in parts]}")
    return torch.cat(parts, dim=1)


def transform_hand_params(
    H: Tensor, *, rotation: Tensor, translation: Tensor, hand: HandLayer
) -> Tensor:
    """Apply the rigid motion x -> Rc x + tc to posed hands, in parameter space.

    H: (B, 61) hand parameters in the source frame.
    rotation: (B, 3, 3) or (1, 3, 3) rotation matrix Rc.
    translation: (B, 3) or (1, 3) translation tc, metres.
    hand: the hand layer, for the wrist joint J0(β) about which R acts.
    Returns (B, 61) with β and θ unchanged, R' = Rc R (axis-angle, angle in [0, π]) and
    T' = Rc (J0 + T) + tc - J0, so that hand(H') vertices = Rc hand(H) vertices + tc.
    Differentiable in all inputs.
    """
    _check_vector(H)
    B = H.shape[0]
    if rotation.ndim != 3 or rotation.shape[1:] != (3, 3) or rotation.shape[0] not in (1, B):
        raise ValueError(f"rotation must have shape ({B}|1, 3, 3), got {tuple(rotation.shape)}")
    if translation.ndim != 2 or translation.shape[1] != 3 or translation.shape[0] not in (1, B):
        raise ValueError(f"translation must have shape ({B}|1, 3), got {tuple(translation.shape)}")
    rotation = rotation.to(H.dtype).expand(B, 3, 3)
    translation = translation.to(H.dtype).expand(B, 3)
    p = split_hand_params(H)
    wrist = hand.rest_joints(p["betas"])[:, 0]  # (B, 3) J0(β)
    new_rot = rotation @ axis_angle_to_matrix(p["global_orient"])
    new_orient = matrix_to_axis_angle(new_rot)
    new_transl = (rotation @ (wrist + p["transl"]).unsqueeze(-1)).squeeze(-1) + translation - wrist
    return join_hand_params(
        betas=p["betas"], hand_pose=p["hand_pose"], global_orient=new_orient, transl=new_transl
    )
