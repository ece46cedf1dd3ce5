"""The lattice steps of the clean-up: a cloud that is no depth image's pixel lattice (voxel-
downsampled, thinned) is sampled again on one, on the surfaces it shows; a depth image's own
points are left as they are."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from s2hgrasp.capture.preprocess import (
    LATTICE_SPREAD,
    PreprocessConfig,
    lattice_object,
    lattice_table,
    prepare_scene,
)

# The table z = 0.5 m in front of a camera looking straight down it is simplest; here a tilted
# one, n·x + d = 0 with n toward the camera, as a camera looking down at a table sees it.
N = np.array([0.0, -np.sin(0.8), -np.cos(0.8)])
PLANE = np.append(N, 0.45)


def _spread(points: np.ndarray) -> float:
    image = points[:, :2] / points[:, 2:3]
    d = cKDTree(image).query(image, k=2)[0][:, 1]
    low, high = np.percentile(d, [10, 90])
    return high / low


def _on_plane_grid(spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres on PLANE (even in space, as a voxel grid leaves them)."""
    u = np.cross(N, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(N, u)
    origin = -PLANE[3] * N
    g = np.arange(-0.3, 0.3, spacing)
    a, b = np.meshgrid(g, g)
    pts = origin + a.ravel()[:, None] * u + b.ravel()[:, None] * v
    return pts[pts[:, 2] > 0.1]


def _pixel_rays(pitch: float, half: float = 0.4) -> np.ndarray:
    g = np.arange(-half, half, pitch)
    uu, vv = np.meshgrid(g, g)
    return np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1)


def test_an_even_table_is_sampled_on_a_lattice_on_its_plane():
    table = _on_plane_grid(0.005)
    assert _spread(table) > LATTICE_SPREAD  # even in space: no lattice in the image
    out, count = lattice_table(table.astype(np.float32), plane=PLANE)
    assert count == len(out) > len(table)
    assert np.abs(out.astype(np.float64) @ N + PLANE[3]).max() < 1e-6  # on the plane
    assert _spread(out) <= 1.01  # a lattice now
    # Only where the table was seen: each new point's ray passes near one of the old points.
    old = table[:, :2] / table[:, 2:3]
    new = out[:, :2].astype(np.float64) / out[:, 2:3]
    pitch = np.median(cKDTree(old).query(old, k=2)[0][:, 1])  # (the step measures a subset)
    assert cKDTree(old).query(new)[0].max() <= 1.05 * pitch


def test_a_depth_images_points_are_left_as_they_are():
    rays = _pixel_rays(0.004)
    table = rays * (-PLANE[3] / (rays @ N))[:, None]
    table = table[table[:, 2] > 0].astype(np.float32)
    out, count = lattice_table(table, plane=PLANE)
    assert count == 0 and out is table
    sphere = table[:2000]  # any lattice: the object step leaves it alone too
    out, count = lattice_object(sphere)
    assert count == 0 and out is sphere


def test_an_even_object_is_sampled_on_a_lattice_on_its_surface():
    # A sphere's near cap (radius 5 cm, 0.6 m away), points about 4 mm apart in space.
    rng = np.random.default_rng(0)
    centre, radius = np.array([0.0, 0.0, 0.6]), 0.05
    d = rng.normal(size=(4000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    cap = centre + radius * d[d[:, 2] < -0.3]  # the part facing the camera
    out, count = lattice_object(cap.astype(np.float32))
    assert count == len(out) > len(cap)
    assert _spread(out) <= 1.01
    # On the sphere to the sag of the triangles (edges of a few mm on a 5 cm radius).
    off = np.abs(np.linalg.norm(out.astype(np.float64) - centre, axis=1) - radius)
    assert np.percentile(off, 99) < 1e-3 and off.max() < 2e-3
    # A flat patch is exact: 1/z is linear across the image of a plane.
    flat = _on_plane_grid(0.006)
    flat = flat[np.linalg.norm(flat - flat.mean(axis=0), axis=1) < 0.08]
    out, count = lattice_object(flat.astype(np.float32))
    assert count > 0
    assert np.abs(out.astype(np.float64) @ N + PLANE[3]).max() < 1e-5


@pytest.mark.parametrize("voxel", [0.005, 0.01])
def test_a_voxel_downsampled_capture_reaches_the_model_as_a_lattice(voxel):
    import open3d as o3d

    from s2hgrasp.capture.io import read_capture

    raw = read_capture("data/examples/duck_on_table.ply").points
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(raw.astype(np.float64)))
    sparse = np.asarray(pc.voxel_down_sample(voxel).points, dtype=np.float32)
    full = prepare_scene(raw, config=PreprocessConfig())
    assert full.stats.table_lattice_points == full.stats.object_lattice_points == 0
    s = prepare_scene(sparse, config=PreprocessConfig(smooth_neighbours=0))  # points as made
    assert s.stats.table_lattice_points > 0 and s.stats.object_lattice_points > 0
    assert _spread(s.table_cloud) <= 1.01 and _spread(s.object_cloud) <= 1.01
    # The object where the full capture has it: centroids within a few millimetres.
    gap = np.linalg.norm(s.object_cloud.mean(axis=0) - full.object_cloud.mean(axis=0))
    assert gap < 0.004


def test_repeated_points_are_no_finer_lattice():
    rays = _pixel_rays(0.004)
    table = rays * (-PLANE[3] / (rays @ N))[:, None]
    table = table[table[:, 2] > 0].astype(np.float32)
    twice = np.concatenate([table, table])  # every pixel given twice: still the same lattice
    out, count = lattice_table(twice, plane=PLANE)
    assert count == 0 and out is twice
    out, count = lattice_object(np.repeat(table[:500], 3, axis=0))
    assert count == 0


def test_a_cloud_fused_from_two_sides_keeps_its_points():
    # A sphere seen from the camera and from behind (the far cap, 10 cm deeper, behind the
    # near one): no one camera sees both, so the object is left as given.
    rng = np.random.default_rng(1)
    centre, radius = np.array([0.0, 0.0, 0.6]), 0.05
    d = rng.normal(size=(6000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    near = (centre + radius * d[d[:, 2] < -0.3]).astype(np.float32)
    both = (centre + radius * d[np.abs(d[:, 2]) > 0.3]).astype(np.float32)
    assert lattice_object(near)[1] > 0
    out, count = lattice_object(both)
    assert count == 0 and out is both
