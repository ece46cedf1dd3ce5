"""Energy terms for grasp synthesis by optimization (DexGraspNet-style, adapted to a human hand).

DexGraspNet (Wang et al., ICRA 2023) synthesizes grasps by minimising a sum of a contact
distance, a force-closure residual, hand-object and self penetration and joint limits. The
human-hand version here keeps that structure and adds the GraspTTA (Jiang et al., ICCV 2021)
"object points inside the hand" test, a pose prior toward natural power / precision poses and
an optional table plane. All terms are pure functions of tensors so they can be tested on
analytic shapes (sphere and box signed distances) without a hand model.

The object is seen through an :class:`ObjectField`: a signed-distance grid over its padded
bounding box, sampled trilinearly (differentiable in the query points),
plus a dense surface sample with outward normals. Signed distance is negative inside.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields

import numpy as np
import torch
import torch.nn.functional as F

SdfFn = Callable[[np.ndarray], np.ndarray]


@dataclass
class ObjectField:
    """Differentiable view of one object for the optimizer (object frame, metres).

    sdf_grid: (1, 1, D, D, D) float, signed distance at grid nodes, indexed [z, y, x]
    normal_grid: (1, 3, D, D, D) float, unit SDF gradient (outward normal) at the nodes
    lo, hi: (3,) float, the grid's corners
    surface_points: (P, 3) float, points on the object surface
    surface_normals: (P, 3) float, their outward unit normals
    """

    sdf_grid: torch.Tensor
    normal_grid: torch.Tensor
    lo: torch.Tensor
    hi: torch.Tensor
    surface_points: torch.Tensor
    surface_normals: torch.Tensor

    def to(self, device: torch.device | str) -> ObjectField:
        return ObjectField(**{f.name: getattr(self, f.name).to(device) for f in fields(self)})

    def _sample(self, grid: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
        """grid: (1, C, D, D, D); points: (B, N, 3) inside the box -> (B, N, C), trilinear.

        Written with gathers instead of ``grid_sample``: the same interpolation, but its
        backward is a few elementwise products (no 3D sampler backward), several times faster
        on CPU for the (B·V) queries of the optimizer.
        """
        B, N, _ = points.shape
        C, D = grid.shape[1], grid.shape[-1]
        u = (points - self.lo) / (self.hi - self.lo) * (D - 1)  # (B, N, 3) voxel units, x y z
        i0 = u.detach().floor().clamp(0, D - 2)
        f = u - i0  # fractional part, carries the gradient
        i0 = i0.long()
        flat = grid.reshape(C, -1)  # index = (z * D + y) * D + x
        x0, y0, z0 = i0.unbind(-1)
        fx, fy, fz = f.unbind(-1)
        out = 0.0
        for dz in (0, 1):
            wz = fz if dz else 1 - fz
            for dy in (0, 1):
                wy = fy if dy else 1 - fy
                for dx in (0, 1):
                    wx = fx if dx else 1 - fx
                    idx = ((z0 + dz) * D + (y0 + dy)) * D + (x0 + dx)  # (B, N)
                    out = out + flat[:, idx.reshape(-1)].reshape(C, B, N) * (wx * wy * wz)
        return out.permute(1, 2, 0)

    def sdf(self, points: torch.Tensor) -> torch.Tensor:
        """points: (B, N, 3) -> (B, N) signed distance, negative inside.

        Outside the grid the value is extended by the distance to the grid box, which keeps
        the gradient pointing back toward the object for far-away hand vertices.
        """
        clamped = torch.maximum(torch.minimum(points, self.hi), self.lo)
        outside = (points - clamped).norm(dim=-1)
        return self._sample(self.sdf_grid, clamped)[..., 0] + outside

    def normals(self, points: torch.Tensor) -> torch.Tensor:
        """points: (B, N, 3) -> (B, N, 3) unit outward normal (SDF gradient direction)."""
        clamped = torch.maximum(torch.minimum(points, self.hi), self.lo)
        return F.normalize(self._sample(self.normal_grid, clamped), dim=-1)


def build_object_field(
    *,
    sdf_fn: SdfFn,
    lo: np.ndarray,
    hi: np.ndarray,
    surface_points: np.ndarray,
    surface_normals: np.ndarray,
    resolution: int = 64,
    padding: float = 0.03,
) -> ObjectField:
    """Tabulate ``sdf_fn`` on a ``resolution``³ grid over the box [lo − pad, hi + pad].

    sdf_fn: maps (N, 3) float64 points to (N,) signed distances (negative inside)
    lo, hi: (3,) corners of the object's bounding box
    surface_points, surface_normals: (P, 3) surface sample with outward unit normals
    """
    if resolution < 4:
        raise ValueError(f"SDF grid resolution must be at least 4, got {resolution}")
    lo = np.asarray(lo, dtype=np.float64) - padding
    hi = np.asarray(hi, dtype=np.float64) + padding
    axes = [np.linspace(lo[i], hi[i], resolution) for i in range(3)]
    zz, yy, xx = np.meshgrid(axes[2], axes[1], axes[0], indexing="ij")
    nodes = np.stack([xx, yy, zz], axis=-1).reshape(-1, 3)
    sdf = np.asarray(sdf_fn(nodes), dtype=np.float64).reshape(resolution, resolution, resolution)
    spacing = (hi - lo) / (resolution - 1)
    # np.gradient over [z, y, x]: central differences inside, one-sided at the border.
    gz, gy, gx = np.gradient(sdf, spacing[2], spacing[1], spacing[0])
    grad = np.stack([gx, gy, gz], axis=0)
    grad /= np.linalg.norm(grad, axis=0, keepdims=True).clip(min=1e-12)
    return ObjectField(
        sdf_grid=torch.as_tensor(sdf, dtype=torch.float32)[None, None],
        normal_grid=torch.as_tensor(grad, dtype=torch.float32)[None],
        lo=torch.as_tensor(lo, dtype=torch.float32),
        hi=torch.as_tensor(hi, dtype=torch.float32),
        surface_points=torch.as_tensor(surface_points, dtype=torch.float32),
        surface_normals=torch.as_tensor(surface_normals, dtype=torch.float32),
    )


# ----------------------------------------------------------------------------------------------
# Energy terms. Every term returns one value per candidate: (B,).
# ----------------------------------------------------------------------------------------------


def contact_energy(
    *, zone_sdf: torch.Tensor, zone_mask: torch.Tensor, zone_weight: torch.Tensor
) -> torch.Tensor:
    """Distance from each wanted contact zone to the surface (DexGraspNet E_dis).

    zone_sdf: (B, Z, k) signed distance of k vertices of each of Z zones (padded zones repeat
        a vertex)
    zone_mask: (Z, k) bool, which of the k entries are real vertices of the zone
    zone_weight: (B, Z) float ≥ 0, how much each candidate wants each zone in contact
    Returns (B,): Σ_z w_z · min_{v ∈ z} |sdf(v)|.
    """
    dist = zone_sdf.abs().masked_fill(~zone_mask, float("inf"))
    return (dist.min(dim=-1).values * zone_weight).sum(dim=-1)


def zone_contacts(
    *, zone_points: torch.Tensor, zone_sdf: torch.Tensor, zone_mask: torch.Tensor
) -> torch.Tensor:
    """The vertex of each zone closest to the surface: its contact point.

    zone_points: (B, Z, k, 3); zone_sdf: (B, Z, k); zone_mask: (Z, k) -> (B, Z, 3)
    """
    dist = zone_sdf.abs().masked_fill(~zone_mask, float("inf"))
    idx = dist.argmin(dim=-1)  # (B, Z)
    return torch.gather(zone_points, 2, idx[..., None, None].expand(-1, -1, 1, 3))[:, :, 0]


def force_closure_energy(
    *,
    contact_points: torch.Tensor,
    contact_normals: torch.Tensor,
    weights: torch.Tensor,
    centre: torch.Tensor,
    torque_scale: float = 0.05,
) -> torch.Tensor:
    """Residual wrench of unit normal forces at the contacts (DexGraspNet's ‖G c‖²).

    With frictionless unit pushes f_i = −n_i at points x_i, the net force Σ w_i n_i and the
    net torque Σ w_i (x_i − centre) × n_i both vanish for a balanced (force-closure
    candidate) contact set, e.g. antipodal pairs; a one-sided set leaves a large residual.
    The torque is divided by ``torque_scale`` (metres) to be commensurate with the force.

    contact_points: (B, C, 3); contact_normals: (B, C, 3) outward unit normals
    weights: (B, C) ≥ 0; centre: (3,) or (B, 3) the object's reference point
    Returns (B,), normalised by Σ w.
    """
    w = weights[..., None]
    force = (w * contact_normals).sum(dim=1)  # (B, 3)
    arm = contact_points - centre.reshape(-1, 1, 3)
    torque = (w * torch.cross(arm, contact_normals, dim=-1)).sum(dim=1) / torque_scale
    norm = weights.sum(dim=1).clamp(min=1.0)
    return (force.square().sum(-1) + torque.square().sum(-1)) / norm


def hand_penetration_energy(*, vertex_sdf: torch.Tensor) -> torch.Tensor:
    """Hand inside the object: Σ_v relu(−sdf(v)). vertex_sdf: (B, V) -> (B,)."""
    return torch.relu(-vertex_sdf).sum(dim=-1)


def vertex_normals(*, vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """Area-weighted outward vertex normals of a closed mesh.

    vertices: (B, V, 3); faces: (F, 3) long, counter-clockwise seen from outside -> (B, V, 3)
    """
    v0, v1, v2 = (vertices[:, faces[:, i]] for i in range(3))
    fn = torch.cross(v1 - v0, v2 - v0, dim=-1)  # (B, F, 3), length = 2 × area
    normals = torch.zeros_like(vertices)
    for i in range(3):
        normals = normals.index_add(1, faces[:, i], fn)
    return F.normalize(normals, dim=-1)


def object_in_hand_energy(
    *,
    object_points: torch.Tensor,
    hand_points: torch.Tensor,
    hand_normals: torch.Tensor,
) -> torch.Tensor:
    """Object points inside the hand, by the nearest hand vertex's normal (GraspTTA).

    A point p whose nearest hand vertex v has (p − v)·n_v < 0 lies behind the hand's skin,
    i.e. inside; its depth is −(p − v)·n_v.

    object_points: (P, 3) or (B, P, 3); hand_points, hand_normals: (B, V, 3) -> (B,)
    """
    B = hand_points.shape[0]
    if object_points.dim() == 2:
        object_points = object_points.expand(B, -1, -1)
    d2 = torch.cdist(object_points, hand_points)  # (B, P, V)
    idx = d2.argmin(dim=-1)  # (B, P)
    near = torch.gather(hand_points, 1, idx[..., None].expand(-1, -1, 3))
    near_n = torch.gather(hand_normals, 1, idx[..., None].expand(-1, -1, 3))
    depth = -((object_points - near) * near_n).sum(dim=-1)
    return torch.relu(depth).sum(dim=-1)


def segment_distance(*, points: torch.Tensor, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Distance from points to segments [a, b].

    points: (P, 3) or (B, P, 3); a, b: (B, S, 3) -> (B, P, S)
    """
    if points.dim() == 2:
        points = points.expand(a.shape[0], -1, -1)
    ab = b - a  # (B, S, 3)
    ap = points[:, :, None] - a[:, None]  # (B, P, S, 3)
    t = ((ap * ab[:, None]).sum(-1) / ab.square().sum(-1).clamp(min=1e-12)[:, None]).clamp(0, 1)
    return (ap - t[..., None] * ab[:, None]).norm(dim=-1)


def capsule_penetration_energy(
    *, points: torch.Tensor, a: torch.Tensor, b: torch.Tensor, radii: torch.Tensor
) -> torch.Tensor:
    """Object points inside the hand, the hand seen as capsules along its bones.

    A cheap stand-in for the GraspTTA test (:func:`object_in_hand_energy`): fingers are close
    to capsules, the palm to a fan of capsules from the wrist to the knuckles. Depth of p in
    capsule s is relu(r_s − dist(p, [a_s, b_s])).
    points: (P, 3) or (B, P, 3); a, b: (B, S, 3) bone ends; radii: (S,) -> (B,)
    """
    B = a.shape[0]
    if points.dim() == 2:
        points = points.expand(B, -1, -1)
    # Most (point, capsule) pairs are far apart: find the penetrating ones without a graph,
    # then differentiate through those pairs only (same value, far less backward work).
    with torch.no_grad():
        # Bounding spheres first (one cdist), the exact test only on the pairs they pass.
        mid = (a + b) / 2
        reach = (b - a).norm(dim=-1) / 2 + radii  # (B, S)
        bi, pi, si = (torch.cdist(points, mid) < reach[:, None]).nonzero().unbind(dim=1)
        ab = b[bi, si] - a[bi, si]
        ap = points[bi, pi] - a[bi, si]
        t = ((ap * ab).sum(-1) / ab.square().sum(-1).clamp(min=1e-12)).clamp(0, 1)
        inside = (ap - t[:, None] * ab).norm(dim=-1) < radii[si]
        bi, pi, si = bi[inside], pi[inside], si[inside]
    p = points[bi, pi]  # (H, 3)
    pa, pb = a[bi, si], b[bi, si]
    ab = pb - pa
    t = (((p - pa) * ab).sum(-1) / ab.square().sum(-1).clamp(min=1e-12)).clamp(0, 1)
    dist = (p - pa - t[:, None] * ab).norm(dim=-1)
    depth = torch.relu(radii[si] - dist)
    return torch.zeros(B, dtype=a.dtype, device=a.device).index_add(0, bi, depth)


def self_penetration_energy(
    *, centres: torch.Tensor, radii: torch.Tensor, pair_i: torch.Tensor, pair_j: torch.Tensor
) -> torch.Tensor:
    """Overlap of spheres on different fingers: Σ relu(r_i + r_j − ‖c_i − c_j‖)².

    centres: (B, S, 3); radii: (S,); pair_i, pair_j: (Q,) long, the sphere pairs to test -> (B,)
    """
    gap = (centres[:, pair_i] - centres[:, pair_j]).norm(dim=-1)
    return torch.relu(radii[pair_i] + radii[pair_j] - gap).square().sum(dim=-1)


def table_energy(
    *, vertices: torch.Tensor, plane: torch.Tensor, margin: float = 0.0
) -> torch.Tensor:
    """Hand below the table n·x + d = 0 (n up) raised by margin: Σ_v relu(margin − (n·v + d)).

    vertices: (B, V, 3); plane: (4,) one plane for all, or (B, 4) one per hand;
    margin: metres -> (B,)
    """
    if plane.dim() == 1:
        height = vertices @ plane[:3] + plane[3]
    else:
        height = (vertices * plane[:, None, :3]).sum(-1) + plane[:, None, 3]
    return torch.relu(margin - height).sum(dim=-1)


def pose_prior_energy(*, hand_pose: torch.Tensor, prior_pose: torch.Tensor) -> torch.Tensor:
    """L2 pull toward each candidate's natural grasp pose. (B, 45), (B, 45) -> (B,)."""
    return (hand_pose - prior_pose).square().sum(dim=-1)


def sphere_sdf(*, centre: np.ndarray, radius: float) -> SdfFn:
    """Analytic signed distance of a ball (for tests and examples)."""
    centre = np.asarray(centre, dtype=np.float64)
    return lambda p: np.linalg.norm(p - centre, axis=-1) - radius


def box_sdf(*, half_extents: np.ndarray) -> SdfFn:
    """Analytic signed distance of an axis-aligned box centred at the origin."""
    h = np.asarray(half_extents, dtype=np.float64)

    def fn(p: np.ndarray) -> np.ndarray:
        q = np.abs(p) - h
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
        inside = np.minimum(q.max(axis=-1), 0.0)
        return outside + inside

    return fn
