"""Depth images and per-pixel labels by ray casting, and back-projection to camera-frame points.

Stands in for the paper's BlenderProc RGB-D capture (§4): one open3d ``RaycastingScene`` holds
the posed object and the table slab; each pixel's ray reports the z-depth of its first hit and
which geometry it hit, so point labels come from the hit itself, never from a guess afterwards.
open3d's ray casting runs headless on the CPU.

Depth is z-depth (distance along the optical axis), metres; pixels whose ray hits nothing hold
``np.inf`` and label ``LABEL_NONE``. Optional depth noise (off by default, as in the paper) is
zero-mean Gaussian with a standard deviation that grows with the square of the depth,
``sigma(z) = depth_noise_std * z**2`` (``depth_noise_std`` is the deviation at 1 m, metres), the
usual model of structured-light sensors.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from s2hgrasp.scenes.cameras import CameraIntrinsics

__all__ = [
    "LABEL_NONE",
    "LABEL_OBJECT",
    "LABEL_TABLE",
    "DepthRender",
    "SceneRaycaster",
    "backproject",
    "table_slab",
]

LABEL_TABLE = 0
LABEL_OBJECT = 1
LABEL_NONE = 255


def table_slab(*, size: float = 1.2, thickness: float = 0.03) -> tuple[np.ndarray, np.ndarray]:
    """A square table top: (8, 3) vertices and (12, 3) faces, top face on z = 0, centred at 0."""
    h = size / 2.0
    xs = np.array([-h, h])
    zs = np.array([-thickness, 0.0])
    verts = np.array([[x, y, z] for z in zs for y in xs for x in xs], dtype=np.float64)
    # Vertex k = 4*iz + 2*iy + ix; outward-facing triangles of the box.
    faces = np.array(
        [
            [4, 5, 7], [4, 7, 6],  # top (z = 0), normal +z
            [0, 3, 1], [0, 2, 3],  # bottom
            [0, 1, 5], [0, 5, 4],  # y = -h
            [2, 7, 3], [2, 6, 7],  # y = +h
            [0, 4, 6], [0, 6, 2],  # x = -h
            [1, 3, 7], [1, 7, 5],  # x = +h
        ],
        dtype=np.int64,
    )  # fmt: skip
    return verts, faces


@dataclasses.dataclass
class DepthRender:
    """One camera's view.

    depth: (H, W) float32 z-depth in metres, ``inf`` where nothing was hit.
    labels: (H, W) uint8, LABEL_OBJECT / LABEL_TABLE / LABEL_NONE per pixel.
    """

    depth: np.ndarray
    labels: np.ndarray


class SceneRaycaster:
    """A table slab plus one posed object in world coordinates, ready for many cameras.

    object_vertices: (V, 3) float, world-frame metres (the mesh already in its resting pose).
    object_faces: (F, 3) int.
    """

    def __init__(
        self,
        *,
        object_vertices: np.ndarray,
        object_faces: np.ndarray,
        table_size: float = 1.2,
        nthreads: int = 0,
    ) -> None:
        import open3d as o3d  # imported here: backproject() alone must not pay for open3d

        self._o3d = o3d
        self._scene = o3d.t.geometry.RaycastingScene(nthreads=nthreads)
        self._object_id = self._scene.add_triangles(
            o3d.core.Tensor(np.asarray(object_vertices, dtype=np.float32)),
            o3d.core.Tensor(np.asarray(object_faces, dtype=np.uint32)),
        )
        tv, tf = table_slab(size=table_size)
        self._table_id = self._scene.add_triangles(
            o3d.core.Tensor(tv.astype(np.float32)), o3d.core.Tensor(tf.astype(np.uint32))
        )
        self._nthreads = nthreads
        self._pixel_cache: dict[CameraIntrinsics, np.ndarray] = {}

    def _camera_rays(self, intrinsics: CameraIntrinsics) -> np.ndarray:
        """(H, W, 3) float64 camera-frame ray directions with unit z (so t_hit is z-depth)."""
        if intrinsics not in self._pixel_cache:
            u, v = np.meshgrid(np.arange(intrinsics.width), np.arange(intrinsics.height))
            d = np.stack(
                [
                    (u - intrinsics.cx) / intrinsics.fx,
                    (v - intrinsics.cy) / intrinsics.fy,
                    np.ones(u.shape),
                ],
                axis=-1,
            )
            self._pixel_cache[intrinsics] = d
        return self._pixel_cache[intrinsics]

    def render(
        self,
        *,
        intrinsics: CameraIntrinsics,
        extrinsic: np.ndarray,
        depth_noise_std: float = 0.0,
        rng: np.random.Generator | None = None,
    ) -> DepthRender:
        """Cast one ray per pixel from the camera ``extrinsic`` (4, 4 world → camera)."""
        extrinsic = np.asarray(extrinsic, dtype=np.float64)
        rot, trans = extrinsic[:3, :3], extrinsic[:3, 3]
        origin = -rot.T @ trans
        dirs_world = self._camera_rays(intrinsics) @ rot  # (H, W, 3): R^T d per pixel
        rays = np.empty((intrinsics.height, intrinsics.width, 6), dtype=np.float32)
        rays[..., :3] = origin
        rays[..., 3:] = dirs_world
        hit = self._scene.cast_rays(self._o3d.core.Tensor(rays), nthreads=self._nthreads)
        depth = hit["t_hit"].numpy().astype(np.float32)
        gid = hit["geometry_ids"].numpy()
        labels = np.full(gid.shape, LABEL_NONE, dtype=np.uint8)
        labels[gid == self._object_id] = LABEL_OBJECT
        labels[gid == self._table_id] = LABEL_TABLE
        depth[labels == LABEL_NONE] = np.inf
        if depth_noise_std > 0.0:
            if rng is None:
                raise ValueError("depth noise needs an explicit random generator")
            valid = np.isfinite(depth)
            z = depth[valid]
            depth[valid] = z + rng.normal(size=z.shape) * depth_noise_std * z**2
        return DepthRender(depth=depth, labels=labels)


def backproject(
    *, depth: np.ndarray, intrinsics: CameraIntrinsics, pixels: np.ndarray | None = None
) -> np.ndarray:
    """Camera-frame points of depth pixels.

    depth: (H, W) float z-depth, metres.
    pixels: (n,) int flat pixel indices (row-major); default every finite pixel.
    Returns (n, 3) float64 points in the OpenCV camera frame, metres.
    """
    flat = depth.reshape(-1)
    if pixels is None:
        pixels = np.flatnonzero(np.isfinite(flat))
    v, u = np.divmod(np.asarray(pixels), intrinsics.width)
    z = flat[pixels].astype(np.float64)
    x = (u - intrinsics.cx) / intrinsics.fx * z
    y = (v - intrinsics.cy) / intrinsics.fy * z
    return np.stack([x, y, z], axis=-1)
