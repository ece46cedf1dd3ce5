"""The shipped example capture: pybullet's duck standing on a table, seen by one depth camera.

An object the model never saw in training (it is not one of the procedural categories), made
with the dataset builder's own ray caster (``s2hgrasp.scenes.raycast``) so that it looks like a
sensor's output: z-depth with depth-dependent noise (``depth_noise_std`` at 1 m, growing as z²)
quantised to whole millimetres like a 16-bit depth PNG, missing pixels where a ray hits
nothing. The point cloud is the back-projection of exactly that PNG, so the cloud file and the
depth image with its intrinsics describe the same capture (a test relies on it).

The camera is a downscaled sensor (256×192 pixels, 45° horizontal field of view) so that the
three files stay well under 1 MB; it stands 0.40 m from the duck's vertical axis and 0.45 m above
the table, like the middle ring of the S2HGD cameras (``s2hgrasp.scenes.cameras``).

Everything is deterministic: the same files on every run.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from s2hgrasp.capture.io import depth_to_points
from s2hgrasp.io import atomic_path, atomic_write_text
from s2hgrasp.scenes.cameras import CameraIntrinsics, look_at
from s2hgrasp.scenes.raycast import SceneRaycaster

__all__ = ["ExampleCapture", "duck_mesh", "make_example_capture", "write_ply"]

EXAMPLE_STEM = "duck_on_table"
DUCK_LENGTH = 0.12  # metres, the duck's longest side (a bath-toy duck)


@dataclasses.dataclass(frozen=True)
class ExampleCapture:
    """Paths written by ``make_example_capture`` and the camera they share."""

    cloud: Path
    depth: Path
    intrinsics_file: Path
    intrinsics: CameraIntrinsics
    extrinsic: np.ndarray  # (4, 4) world -> camera
    object_pixels: int


def duck_mesh() -> tuple[np.ndarray, np.ndarray]:
    """pybullet_data's duck, z up, scaled to ``DUCK_LENGTH``, standing on z = 0 at the origin.

    Returns (V, 3) float64 world-frame metres and (F, 3) int64 faces.
    """
    import pybullet_data

    from s2hgrasp.objects.folder import load_mesh_file

    path = Path(pybullet_data.getDataPath()) / "duck.obj"
    # The file's unit is arbitrary (about 1.6 across); read it as cm and rescale below.
    mesh = load_mesh_file(path, category="duck", category_id=-1, units="cm")
    v = mesh.vertices
    v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)  # the file is y up -> z up
    v = v * (DUCK_LENGTH / np.ptp(v, axis=0).max())
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    v = v - np.array([centre[0], centre[1], v[:, 2].min()])
    return v, mesh.faces


def write_ply(path: str | Path, points: np.ndarray) -> None:
    """Write (N, 3) points as a binary little-endian float32 PLY, atomically."""
    pts = np.ascontiguousarray(points, dtype="<f4")
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"element vertex {len(pts)}\n"
        "property float x\nproperty float y\nproperty float z\nend_header\n"
    )
    with atomic_path(path) as tmp:
        tmp.write_bytes(header.encode("ascii") + pts.tobytes())


def make_example_capture(
    *,
    out_dir: str | Path,
    width: int = 256,
    height: int = 192,
    hfov_deg: float = 45.0,
    azimuth_deg: float = 30.0,
    distance: float = 0.40,
    camera_height: float = 0.45,
    depth_noise_std: float = 0.0015,
    seed: int = 0,
) -> ExampleCapture:
    """Ray-cast the duck scene and write ``duck_on_table.ply``, ``duck_on_table_depth.png``
    (uint16 millimetres, 0 = no return) and ``duck_on_table_intrinsics.json`` into ``out_dir``.
    """
    from PIL import Image

    out_dir = Path(out_dir)
    vertices, faces = duck_mesh()
    caster = SceneRaycaster(object_vertices=vertices, object_faces=faces, nthreads=1)
    intrinsics = CameraIntrinsics.from_fov(width=width, height=height, hfov_deg=hfov_deg)
    phi = math.radians(azimuth_deg)
    target = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    eye = np.array(
        [target[0] + distance * math.cos(phi), target[1] + distance * math.sin(phi), camera_height]
    )
    extrinsic = look_at(eye=eye, target=target)
    render = caster.render(
        intrinsics=intrinsics,
        extrinsic=extrinsic,
        depth_noise_std=depth_noise_std,
        rng=np.random.default_rng(seed),
    )
    depth_mm = np.where(np.isfinite(render.depth), np.round(render.depth * 1000.0), 0.0)
    depth_mm = np.clip(depth_mm, 0, 65535).astype(np.uint16)
    # The same arithmetic as reading the PNG back (s2hgrasp.capture.io.read_depth_image).
    depth_m = (depth_mm.astype(np.float64) * 1e-3).astype(np.float32)
    depth_m[depth_mm == 0] = np.nan
    points = depth_to_points(depth=depth_m, intrinsics=intrinsics)

    paths = ExampleCapture(
        cloud=out_dir / f"{EXAMPLE_STEM}.ply",
        depth=out_dir / f"{EXAMPLE_STEM}_depth.png",
        intrinsics_file=out_dir / f"{EXAMPLE_STEM}_intrinsics.json",
        intrinsics=intrinsics,
        extrinsic=extrinsic,
        object_pixels=int((render.labels == 1).sum()),
    )
    write_ply(paths.cloud, points)
    with atomic_path(paths.depth) as tmp:
        Image.fromarray(depth_mm).save(tmp, format="PNG", optimize=True)
    camera = {
        "width": width,
        "height": height,
        "fx": intrinsics.fx,
        "fy": intrinsics.fy,
        "cx": intrinsics.cx,
        "cy": intrinsics.cy,
        "depth_unit": "mm",
        "note": "pinhole, OpenCV axes, pixel centres at integer coordinates",
    }
    atomic_write_text(paths.intrinsics_file, json.dumps(camera, indent=2) + "\n")
    return paths
