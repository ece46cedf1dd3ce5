"""Pure skinning and rotation functions for MANO-format hands (no asset loading here).

Linear blend skinning as in MANO (Romero et al., SIGGRAPH Asia 2017) and smplx's ``lbs``:
shape blend, joint regression, pose blend, forward kinematics, blend of joint transforms.
The math is the same as ``smplx.lbs.lbs``; this is our own path because it is several times
faster on CPU for what the hand layer needs (benchmark: ``scripts/bench_hand.py``):

- the rest joints are linear in β, so ``J(β) = J_template + J_shapedirs β`` is precomputed
  once (no (16, V) x (B, V, 3) regression per call);
- forward kinematics runs level by level over the kinematic tree (3 batched steps for MANO's
  depth-3 fingers instead of 15 sequential 4x4 products);
- hands are processed in cache-sized chunks; the joint transforms are blended as
  (b, 12, 16) x (16, V) products and applied with fused multiply-adds on contiguous, component-major
  (x, y, z rows of V) arrays, never materialising (B, V, 4, 4) homogeneous matrices; the
  translation is folded into the joint offsets;
- the pose blend (135 x 3V product, the largest op) is skipped when a model has no
  pose-corrective shapes (``posedirs`` all zero), which is exact.

Rotations: axis-angle vectors (radians, direction = axis, norm = angle) and 3x3 matrices
acting on column vectors. Conversions are robust at angle 0 (series expansions, finite
gradients) and near π (through quaternions with Shepperd's pivoting).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor

# Below this squared angle the Rodrigues coefficients use their Taylor series (error < 1e-16).
_SMALL_ANGLE_SQ = 1e-8


def axis_angle_to_matrix(rotvec: Tensor) -> Tensor:
    """Rodrigues' formula.

    rotvec: (..., 3) float, axis-angle in radians.
    Returns (..., 3, 3) rotation matrices; exact identity (and finite gradients) at 0.
    """
    if rotvec.shape[-1] != 3:
        raise ValueError(
            f"axis-angle must end in a dimension of 3, got shape {tuple(rotvec.shape)}"
        )
    x, y, z = rotvec.unbind(-1)
    theta_sq = x * x + y * y + z * z
    small = theta_sq < _SMALL_ANGLE_SQ
    safe_sq = torch.where(small, torch.ones_like(theta_sq), theta_sq)
    theta = safe_sq.sqrt()
    # a = sin θ / θ,  b = (1 - cos θ) / θ²
    a = torch.where(small, 1.0 - theta_sq / 6.0, theta.sin() / theta)
    b = torch.where(small, 0.5 - theta_sq / 24.0, (1.0 - theta.cos()) / safe_sq)
    # R = I + a K + b K²  with  K² = r rᵀ - θ² I
    c = 1.0 - b * theta_sq
    rows = (
        c + b * x * x,
        b * x * y - a * z,
        b * x * z + a * y,
        b * x * y + a * z,
        c + b * y * y,
        b * y * z - a * x,
        b * x * z - a * y,
        b * y * z + a * x,
        c + b * z * z,
    )
    return torch.stack(rows, dim=-1).reshape(*rotvec.shape[:-1], 3, 3)


def matrix_to_quaternion(matrix: Tensor) -> Tensor:
    """Rotation matrices to unit quaternions (w, x, y, z) with w >= 0.

    matrix: (..., 3, 3) float rotation matrices.
    Returns (..., 4). Shepperd's method: of the four algebraically equal formulas the one
    with the largest pivot is used, so no branch divides by a small number (robust near π).
    """
    if matrix.shape[-2:] != (3, 3):
        raise ValueError(f"rotation matrices must end in (3, 3), got shape {tuple(matrix.shape)}")
    m = matrix
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    # 4 q_i² for i = w, x, y, z
    pivots = torch.stack(
        (1.0 + trace, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22), dim=-1
    )
    d21 = m[..., 2, 1] - m[..., 1, 2]
    d02 = m[..., 0, 2] - m[..., 2, 0]
    d10 = m[..., 1, 0] - m[..., 0, 1]
    s01 = m[..., 0, 1] + m[..., 1, 0]
    s02 = m[..., 0, 2] + m[..., 2, 0]
    s12 = m[..., 1, 2] + m[..., 2, 1]
    # Candidate i has component i equal to 4 q_i² and the others 4 q_i q_k; divide by 4 q_i.
    candidates = torch.stack(
        (
            torch.stack((pivots[..., 0], d21, d02, d10), dim=-1),
            torch.stack((d21, pivots[..., 1], s01, s02), dim=-1),
            torch.stack((d02, s01, pivots[..., 2], s12), dim=-1),
            torch.stack((d10, s02, s12, pivots[..., 3]), dim=-1),
        ),
        dim=-2,
    )  # (..., 4 candidates, 4 components)
    best = pivots.argmax(dim=-1, keepdim=True)  # (..., 1)
    chosen = torch.gather(candidates, -2, best.unsqueeze(-1).expand(*best.shape, 4)).squeeze(-2)
    scale = torch.gather(pivots, -1, best).clamp_min(1e-12).sqrt() * 2.0
    quat = chosen / scale
    quat = quat / quat.norm(dim=-1, keepdim=True)
    return torch.where(quat[..., :1] < 0, -quat, quat)


def quaternion_to_axis_angle(quat: Tensor) -> Tensor:
    """Unit quaternions (w, x, y, z) to axis-angle with angle in [0, π].

    quat: (..., 4) float. Returns (..., 3).
    """
    quat = torch.where(quat[..., :1] < 0, -quat, quat)
    w = quat[..., 0]
    xyz = quat[..., 1:]
    sin_half = xyz.norm(dim=-1)
    angle = 2.0 * torch.atan2(sin_half, w)
    small = sin_half < 1e-6
    # angle / sin(angle / 2) -> 2 + angle² / 12 as angle -> 0 (w ≈ 1 there)
    safe_sin = torch.where(small, torch.ones_like(sin_half), sin_half)
    factor = torch.where(small, 2.0 + angle * angle / 12.0, angle / safe_sin)
    return xyz * factor.unsqueeze(-1)


def matrix_to_axis_angle(matrix: Tensor) -> Tensor:
    """Rotation matrices (..., 3, 3) to axis-angle (..., 3), angle in [0, π], robust near π."""
    return quaternion_to_axis_angle(matrix_to_quaternion(matrix))


def kinematic_levels(parents: list[int]) -> list[tuple[list[int], list[int]]]:
    """Group joints by depth in the tree, for level-by-level forward kinematics.

    parents: parent index of each joint, -1 for the root (joint 0), parents[j] < j.
    Returns one (children, their parents) pair of index lists per depth >= 1.
    """
    depth = [0] * len(parents)
    for j in range(1, len(parents)):
        depth[j] = depth[parents[j]] + 1
    levels = []
    for d in range(1, max(depth, default=0) + 1):
        children = [j for j in range(len(parents)) if depth[j] == d]
        levels.append((children, [parents[j] for j in children]))
    return levels


@dataclass
class SkinningResult:
    """Outputs of :func:`linear_blend_skinning`."""

    vertices: Tensor  # (B, V, 3) posed, translated vertices
    joints: Tensor  # (B, J, 3) posed, translated joint positions
    rest_joints: Tensor  # (B, J, 3) J(β) in the rest pose
    rotations: Tensor  # (B, J, 3, 3) world rotation of each joint's frame


def forward_kinematics(
    *, rotations: Tensor, rest_joints: Tensor, levels: list[tuple[Tensor, Tensor]]
) -> tuple[Tensor, Tensor]:
    """Chain local joint rotations along the tree.

    rotations: (B, J, 3, 3) local rotation of each joint (joint 0: the global orientation).
    rest_joints: (B, J, 3) joint positions in the rest pose.
    levels: from :func:`kinematic_levels`, as long index tensors on the device.
    Returns (world rotations (B, J, 3, 3), posed joint positions (B, J, 3)); the root stays at
    its rest position (rotation about the root joint).
    """
    posed = rest_joints.clone()
    world = rotations.clone()
    for children, parents in levels:
        parent_rot = world[:, parents]  # (B, k, 3, 3)
        bone = rest_joints[:, children] - rest_joints[:, parents]  # (B, k, 3)
        world[:, children] = parent_rot @ rotations[:, children]
        posed[:, children] = posed[:, parents] + (parent_rot @ bone.unsqueeze(-1)).squeeze(-1)
    return world, posed


# Hands per chunk: the shape blend, pose blend and skinning of a chunk run back to back on
# (chunk, 12, V) arrays that stay in cache; on CPU this is ~2x faster at B = 1024 than
# whole-batch passes, which are memory-bound.
CHUNK = 64


def blend_and_apply(*, transforms: Tensor, weights_t: Tensor, points_cm: Tensor) -> Tensor:
    """Blend per-joint rigid transforms with skinning weights and apply them to points.

    transforms: (B, 12, J) per-joint transforms, row 3k + c = entry c of column k of R_j
    (k < 3) or of the offset o_j (k = 3); weights_t: (J, V) skinning weights, transposed;
    points_cm: (B, 3, V) points, component-major (x, y, z rows).
    Returns (B, 3, V): Σ_j w_vj (R_j x_v + o_j), component-major, so that every elementwise
    op runs over contiguous vertex rows.
    """
    B, V = points_cm.shape[0], points_cm.shape[2]
    G = torch.matmul(transforms, weights_t).view(B, 4, 3, V)
    out = torch.addcmul(G[:, 3], points_cm[:, 0:1], G[:, 0])
    out.addcmul_(points_cm[:, 1:2], G[:, 1])
    out.addcmul_(points_cm[:, 2:3], G[:, 2])
    return out


def linear_blend_skinning(
    *,
    betas: Tensor,
    pose: Tensor,
    transl: Tensor,
    v_template_cm: Tensor,
    shapedirs_cm: Tensor,
    posedirs_cm: Tensor | None,
    joint_template: Tensor,
    joint_shapedirs: Tensor,
    weights_t: Tensor,
    levels: list[tuple[Tensor, Tensor]],
) -> SkinningResult:
    """MANO-format LBS, vertices = LBS(β, θ) + transl.

    betas: (B, S) shape coefficients.
    pose: (B, J, 3) axis-angle per joint, joint 0 = global orientation (radians).
    transl: (B, 3) added to every vertex and joint (metres).
    v_template_cm: (3, V) rest vertices, component-major; shapedirs_cm: (S, 3V) shape basis
    flattened component-major (index c V + v); posedirs_cm: (9 (J-1), 3V) likewise, or None
    when the model has no pose-corrective shapes.
    joint_template: (J, 3) = J_regressor v_template; joint_shapedirs: (S, 3J) = J_regressor
    applied to each shape direction (row-major (J, 3)).
    weights_t: (J, V) skinning weights (transposed), each vertex's weights summing to 1; the
    translation is folded into the joint offsets, exact for weights that sum to 1.
    levels: tree levels from :func:`kinematic_levels` as index tensors.
    """
    B, J = pose.shape[0], pose.shape[1]
    V = v_template_cm.shape[1]
    rest_joints = torch.addmm(joint_template.reshape(1, 3 * J), betas, joint_shapedirs)
    rest_joints = rest_joints.view(B, J, 3)
    rot = axis_angle_to_matrix(pose)  # (B, J, 3, 3)
    world_rot, posed_joints = forward_kinematics(
        rotations=rot, rest_joints=rest_joints, levels=levels
    )
    posed_joints = posed_joints + transl.unsqueeze(1)
    # Skinning transform of joint j: x -> R_j x + (p_j + T - R_j J_j)
    offset = posed_joints - (world_rot @ rest_joints.unsqueeze(-1)).squeeze(-1)  # (B, J, 3)
    transforms = torch.cat((world_rot.transpose(-1, -2).reshape(B, J, 9), offset), dim=-1)
    transforms = transforms.transpose(1, 2).contiguous()  # (B, 12, J)
    if posedirs_cm is not None:
        eye = torch.eye(3, dtype=rot.dtype, device=rot.device)
        pose_feature = (rot[:, 1:] - eye).reshape(B, -1)  # (B, 9 (J-1))
    template = v_template_cm.reshape(1, 3 * V)
    vertices = v_template_cm.new_empty(B, V, 3)
    for start in range(0, B, CHUNK):
        stop = min(start + CHUNK, B)
        v_posed = torch.addmm(template, betas[start:stop], shapedirs_cm)  # (b, 3V)
        if posedirs_cm is not None:
            v_posed = torch.addmm(v_posed, pose_feature[start:stop], posedirs_cm)
        skinned = blend_and_apply(
            transforms=transforms[start:stop],
            weights_t=weights_t,
            points_cm=v_posed.view(stop - start, 3, V),
        )
        vertices[start:stop] = skinned.transpose(1, 2)
    return SkinningResult(
        vertices=vertices, joints=posed_joints, rest_joints=rest_joints, rotations=world_rot
    )
