"""Penetration volume: the GraspTTA voxel count and the exact boolean intersection volume.

DESIGN.md "Metrics" item 2. The paper's number follows GraspTTA (Jiang et al., ICCV 2021):
the OBJECT is voxelized at 0.5 cm pitch with trimesh's ``voxelized(pitch).points``, the
voxel centres inside the HAND mesh are counted, and the count is multiplied by pitch³.
trimesh's ``voxelized`` marks the voxels the surface passes through, so the points form a
hollow shell of the object and the count under-reports deep penetration; it is kept because
published tables use it. The grid is anchored at integer multiples of the pitch in the
frame the object's vertices are given in (s2hgrasp scores in the object's own frame).

The exact variant, ``intersection_volume_cm3``, is the volume of the boolean intersection of
the two watertight meshes (manifold3d, double precision).
"""

from __future__ import annotations

import manifold3d as mf
import numpy as np
import trimesh

from s2hgrasp.geometry import MeshQuery

GRASPTTA_PITCH_M = 0.005
"""Voxel pitch of the GraspTTA protocol: 0.5 cm."""

M3_TO_CM3 = 1e6


def object_voxel_points(
    *, vertices: np.ndarray, faces: np.ndarray, pitch: float = GRASPTTA_PITCH_M
) -> np.ndarray:
    """Centres of the voxels the object surface passes through: (K, 3) float64, metres.

    vertices: (V, 3) float, metres; faces: (F, 3) int. Computed once per object and reused.
    """
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    return np.asarray(mesh.voxelized(pitch).points, dtype=np.float64)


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
    solid = mf.Manifold(mesh)
    if solid.status() != mf.Error.NoError:
        raise ValueError(f"mesh is not a closed manifold for boolean ops: {solid.status()}")
    return solid


def intersection_volume_cm3(*, hand: mf.Manifold, obj: mf.Manifold) -> float:
    """Exact volume of hand ∩ object in cm³ (both from ``to_manifold``, same frame)."""
    return float((hand ^ obj).volume()) * M3_TO_CM3
