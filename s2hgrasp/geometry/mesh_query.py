"""Point-to-mesh queries: signed distance, inside tests and closest surface points.

This is the one place in s2hgrasp for point-in-mesh and point-to-surface questions.
It wraps open3d's ``o3d.t.geometry.RaycastingScene`` (Embree BVH):

- unsigned distance and closest points are exact (BVH nearest-triangle search);
- inside/outside is decided by ray parity, as trimesh's ``contains`` does, but by a majority
  vote over ``nsamples`` rays in random directions, so a ray that grazes an edge or vertex
  cannot flip the answer. Parity is correct for watertight meshes; for open or
  self-intersecting meshes "inside" is whatever the vote says (document it where it matters).

Precision: open3d works in float32. The mesh is shifted by its vertex centroid (in float64)
before the conversion, so coordinates far from the origin (camera-frame scenes) keep their
sub-micrometre precision relative to the mesh size. Results are returned as float64.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d


def _as_points(points: np.ndarray) -> np.ndarray:
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 3:
        raise ValueError(f"points must have shape (N, 3), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ValueError("points contain NaN or infinite values")
    return points


class MeshQuery:
    """Distance and inside queries against one triangle mesh.

    vertices: (V, 3) float, metres (any frame; queries use the same frame).
    faces: (F, 3) int, vertex ids; consistent orientation is not needed (parity test).
    nsamples: odd number of random-direction rays voted on for each inside test.
    nthreads: threads for open3d (0 = all cores; worker processes pass 1).
    """

    def __init__(
        self,
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        nsamples: int = 3,
        nthreads: int = 0,
    ) -> None:
        vertices = np.asarray(vertices, dtype=np.float64)
        faces = np.asarray(faces)
        if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
            raise ValueError(f"vertices must have shape (V>0, 3), got {vertices.shape}")
        if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
            raise ValueError(f"faces must have shape (F>0, 3), got {faces.shape}")
        if not np.all(np.isfinite(vertices)):
            raise ValueError("vertices contain NaN or infinite values")
        if faces.min() < 0 or faces.max() >= len(vertices):
            raise ValueError(f"faces index outside 0..{len(vertices) - 1}")
        if nsamples < 1 or nsamples % 2 == 0:
            raise ValueError(f"nsamples must be a positive odd number, got {nsamples}")
        self.nsamples = int(nsamples)
        self.nthreads = int(nthreads)
        self.origin = vertices.mean(axis=0)
        self.bounds = np.stack([vertices.min(axis=0), vertices.max(axis=0)])  # (2, 3)
        self._scene = o3d.t.geometry.RaycastingScene()
        self._scene.add_triangles(
            o3d.core.Tensor((vertices - self.origin).astype(np.float32)),
            o3d.core.Tensor(faces.astype(np.uint32)),
        )

    def _local(self, points: np.ndarray) -> o3d.core.Tensor:
        return o3d.core.Tensor((points - self.origin).astype(np.float32))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) float -> (N,) float64, unsigned distance to the surface (metres)."""
        points = _as_points(points)
        if len(points) == 0:
            return np.zeros(0)
        d = self._scene.compute_distance(self._local(points), nthreads=self.nthreads)
        return d.numpy().astype(np.float64)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) float -> (N,) bool, True strictly inside the (watertight) mesh."""
        points = _as_points(points)
        if len(points) == 0:
            return np.zeros(0, dtype=bool)
        occ = self._scene.compute_occupancy(
            self._local(points), nthreads=self.nthreads, nsamples=self.nsamples
        )
        return occ.numpy() > 0.5

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) float -> (N,) float64 metres, negative inside, positive outside.

        The sign comes from ``contains``, so the two never disagree.
        """
        points = _as_points(points)
        dist = self.distance(points)
        return np.where(self.contains(points), -dist, dist)

    def closest_points(self, points: np.ndarray) -> np.ndarray:
        """points: (N, 3) float -> (N, 3) float64, nearest point on the surface."""
        points = _as_points(points)
        if len(points) == 0:
            return np.zeros((0, 3))
        out = self._scene.compute_closest_points(self._local(points), nthreads=self.nthreads)
        return out["points"].numpy().astype(np.float64) + self.origin
