"""Penetration volume: the GraspTTA voxel count and the exact boolean intersection volume.

Metric 2 of the protocol. The paper's number follows GraspTTA (Jiang et al., ICCV 2021): the
OBJECT is voxelized at 0.5 cm pitch with trimesh's ``voxelized(pitch).points``, the
voxel centres inside the HAND mesh are counted, and the count is multiplied by pitch³.
trimesh's ``voxelized`` marks the voxels the surface passes through, so the points form a
hollow shell of the object and the count under-reports deep penetration; it is kept because
published tables use it. The grid is anchored at integer multiples of the pitch in the
frame the object's vertices are given in (s2hgrasp scores in the object's own frame).

trimesh voxelizes by subdividing the surface until every edge is shorter than pitch / 2, so
its memory grows with the object's size squared (about 200 bytes per subdivided face): a
mesh in millimetres read as metres (a 183 m "cup") asks for tens of GB. Before voxelizing,
``check_voxel_budget`` bounds both the bounding-box grid (``MAX_GRID_VOXELS``) and the
estimated number of subdivided faces (``MAX_SUBDIVIDED_FACES``, about 2 GB at most) and
raises ValueError above either, so no input can exhaust memory here.

The exact variant, ``intersection_volume_cm3``, is the volume of the boolean intersection of
the two watertight meshes (manifold3d, double precision).
"""

from __future__ import annotations

import dataclasses

import manifold3d as mf
import numpy as np
import trimesh

from s2hgrasp.geometry import MeshQuery

GRASPTTA_PITCH_M = 0.005
"""Voxel pitch of the GraspTTA protocol: 0.5 cm."""

M3_TO_CM3 = 1e6

MAX_GRID_VOXELS = 10_000_000
"""Cap on the voxels of the object's bounding-box grid, prod(ceil(extent / pitch) + 1):
at 0.5 cm pitch a 1.07 m cube. Hand-held objects (< 0.5 m) use under 1.1 M."""

MAX_SUBDIVIDED_FACES = 10_000_000
"""Cap on the faces trimesh's subdivision is estimated to make (~200 bytes each, ~2 GB)."""

_TRIMESH_MAX_ITER = 10  # trimesh's voxelize_subdivide default: at most 4**10 faces per face


@dataclasses.dataclass(frozen=True)
class VoxelBudget:
    """What voxelizing a mesh at ``pitch`` would cost, from its bounds and edge lengths."""

    grid_voxels: int  # prod(ceil(extent / pitch) + 1) over the bounding box
    subdivided_faces: int  # sum over faces of 4**k, k = ceil(log2(longest edge / (pitch/2)))


def voxel_budget(
    *, vertices: np.ndarray, faces: np.ndarray, pitch: float = GRASPTTA_PITCH_M
) -> VoxelBudget:
    """Estimate the cost of ``voxelized(pitch)`` without doing it.

    vertices: (V, 3) float, metres; faces: (F, 3) int. Each subdivision pass halves the long
    edges and at most quadruples a face, so a face whose longest edge is L needs about
    k = ceil(log2(L / (pitch / 2))) passes and becomes at most 4**k faces.
    """
    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    extent = v.max(axis=0) - v.min(axis=0)
    grid = float(np.prod(np.ceil(extent / pitch) + 1.0))
    corners = v[f]  # (F, 3, 3)
    longest = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
    with np.errstate(divide="ignore"):
        passes = np.ceil(np.log2(np.maximum(longest, 1e-300) / (pitch / 2.0)))
    passes = np.clip(passes, 0, _TRIMESH_MAX_ITER + 1)
    faces_est = float(np.sum(4.0**passes))
    big = 2**62
    return VoxelBudget(grid_voxels=int(min(grid, big)), subdivided_faces=int(min(faces_est, big)))


def check_voxel_budget(
    *, vertices: np.ndarray, faces: np.ndarray, pitch: float = GRASPTTA_PITCH_M
) -> VoxelBudget:
    """``voxel_budget``, or ValueError when it exceeds ``MAX_GRID_VOXELS`` or
    ``MAX_SUBDIVIDED_FACES`` (usually a mesh in millimetres or centimetres)."""
    if not np.all(np.isfinite(np.asarray(vertices, dtype=np.float64))):
        raise ValueError("object mesh has NaN or infinite vertices; cannot voxelize it")
    budget = voxel_budget(vertices=vertices, faces=faces, pitch=pitch)
    v = np.asarray(vertices, dtype=np.float64)
    diagonal = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    hint = f"bounding-box diagonal {diagonal:.3g} m; is it in metres?"
    if budget.grid_voxels > MAX_GRID_VOXELS:
        raise ValueError(
            f"object too large to voxelize at {pitch * 100:g} cm pitch: {budget.grid_voxels:.3g}"
            f" grid voxels, above the cap of {MAX_GRID_VOXELS:.3g} ({hint})"
        )
    if budget.subdivided_faces > MAX_SUBDIVIDED_FACES:
        raise ValueError(
            f"object too large to voxelize at {pitch * 100:g} cm pitch: about"
            f" {budget.subdivided_faces:.3g} subdivided faces, above the cap of"
            f" {MAX_SUBDIVIDED_FACES:.3g} ({hint})"
        )
    return budget


def object_voxel_points(
    *, vertices: np.ndarray, faces: np.ndarray, pitch: float = GRASPTTA_PITCH_M
) -> np.ndarray:
    """Centres of the voxels the object surface passes through: (K, 3) float64, metres.

    vertices: (V, 3) float, metres; faces: (F, 3) int. Computed once per object and reused.
    ValueError (before any voxelizing) when ``check_voxel_budget`` refuses the mesh.
    """
    check_voxel_budget(vertices=vertices, faces=faces, pitch=pitch)
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    try:
        points = mesh.voxelized(pitch).points
    except ValueError as exc:  # trimesh's "max_iter exceeded!": an edge over 1024 × pitch / 2
        raise ValueError(f"trimesh cannot voxelize the object at pitch {pitch} m: {exc}") from exc
    return np.asarray(points, dtype=np.float64)


def voxel_penetration_volume_cm3(
    *, voxel_points: np.ndarray, hand_query: MeshQuery, pitch: float = GRASPTTA_PITCH_M
) -> float:
    """GraspTTA penetration volume in cm³: (#voxel centres inside the hand) × pitch³.

    voxel_points: (K, 3) float, metres, from ``object_voxel_points``.
    hand_query: MeshQuery of the closed hand mesh, in the same frame.
    Only the points inside the hand's bounding box are ray-tested (the rest cannot count).
    """
    lo, hi = hand_query.bounds
    near = np.all((voxel_points >= lo) & (voxel_points <= hi), axis=1)
    count = int(hand_query.contains(voxel_points[near]).sum())
    return count * pitch**3 * M3_TO_CM3


def to_manifold(*, vertices: np.ndarray, faces: np.ndarray) -> mf.Manifold:
    """A manifold3d solid of a watertight mesh; ValueError if manifold3d rejects it.

    vertices: (V, 3) float, metres; faces: (F, 3) int, outward-oriented.
    """
    # manifold3d's bindings refuse read-only buffers (ObjectMesh arrays are read-only): copy.
    mesh = mf.Mesh64(
        vert_properties=np.array(vertices, dtype=np.float64, order="C", copy=True),
        tri_verts=np.array(faces, dtype=np.uint64, order="C", copy=True),
    )
    try:
        solid = mf.Manifold(mesh)
    except getattr(mf, "ManifoldError", ()) as exc:  # manifold3d 4.x raises, 3.x sets status
        raise ValueError(f"mesh is not a closed manifold for boolean ops: {exc}") from exc
    if solid.status() != mf.Error.NoError:
        raise ValueError(f"mesh is not a closed manifold for boolean ops: {solid.status()}")
    return solid


def intersection_volume_cm3(*, hand: mf.Manifold, obj: mf.Manifold) -> float:
    """Exact volume of hand ∩ object in cm³ (both from ``to_manifold``, same frame)."""
    return float((hand ^ obj).volume()) * M3_TO_CM3
