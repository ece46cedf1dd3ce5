"""``ObjectMesh``: one graspable object as a watertight triangle mesh with its library keys.

Object frame (docs/interfaces.md): metres, origin at the centre of the mesh's axis-aligned
bounding box, z up in the category's canonical resting orientation. ``object_id`` is the key
used by scenes, grasp files and dataset samples: ``f"{category}_{seed:04d}"`` for procedural
objects, ``f"{category}/{file stem}"`` for meshes loaded from a folder.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import trimesh


class MeshError(ValueError):
    """A mesh that cannot be used as an object (unreadable, not watertight, wrong units...)."""


@dataclass(frozen=True, eq=False)
class ObjectMesh:
    """A closed object surface and its keys.

    vertices: (V, 3) float64, object-frame metres. faces: (F, 3) int64, outward winding.
    category: category name; category_id: its integer class (index into ``CATEGORIES`` for
    library categories). object_id: unique key. source: "procedural" or the file it came from.
    """

    vertices: np.ndarray
    faces: np.ndarray
    category: str
    category_id: int
    object_id: str
    source: str

    def __post_init__(self) -> None:
        verts = np.ascontiguousarray(self.vertices, dtype=np.float64)
        faces = np.ascontiguousarray(self.faces, dtype=np.int64)
        if verts.ndim != 2 or verts.shape[1] != 3:
            raise MeshError(f"{self.object_id}: vertices must be (V, 3), got {verts.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise MeshError(f"{self.object_id}: faces must be (F, 3), got {faces.shape}")
        if faces.size and (faces.min() < 0 or faces.max() >= len(verts)):
            raise MeshError(f"{self.object_id}: face index out of range")
        verts.flags.writeable = False
        faces.flags.writeable = False
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "faces", faces)

    @property
    def extents(self) -> np.ndarray:
        """(3,) float64, bounding-box size along x, y, z in metres."""
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)

    def to_trimesh(self) -> trimesh.Trimesh:
        """A fresh ``trimesh.Trimesh`` (copies the arrays; no vertex merging or reordering)."""
        return trimesh.Trimesh(
            vertices=self.vertices.copy(), faces=self.faces.copy(), process=False
        )

    def content_hash(self) -> str:
        """sha256 hex digest of the float64 vertex bytes followed by the int64 face bytes."""
        digest = hashlib.sha256()
        digest.update(self.vertices.tobytes())
        digest.update(self.faces.tobytes())
        return digest.hexdigest()

    def __repr__(self) -> str:
        size_cm = np.round(self.extents * 100.0, 1).tolist()
        return (
            f"ObjectMesh({self.object_id!r}, category_id={self.category_id}, "
            f"V={len(self.vertices)}, F={len(self.faces)}, size_cm={size_cm})"
        )
