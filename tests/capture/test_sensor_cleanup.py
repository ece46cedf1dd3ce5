"""The capture clean-up for real sensors: flying pixels dropped, noise smoothed, table flattened,
against scenes whose true surfaces are known."""

import numpy as np
import pytest
import trimesh

from s2hgrasp.capture import PreprocessConfig, prepare_scene
from s2hgrasp.capture.preprocess import plane_distance, smooth_points, veil_mask
from s2hgrasp.scenes.cameras import CameraIntrinsics, look_at
from s2hgrasp.scenes.raycast import SceneRaycaster, backproject
from s2hgrasp.scenes.sensor import add_flying_pixels

INTR = CameraIntrinsics.from_fov(width=160, height=120, hfov_deg=45.0)


def _points(depth):
    flat = depth.reshape(-1)
    pixels = np.flatnonzero(np.isfinite(flat))
    return backproject(depth=depth, intrinsics=INTR, pixels=pixels), pixels


def _step_scene(near=0.5, far=0.8):
    """A fronto-parallel square at ``near`` in front of a wall at ``far``: (depth, mask)."""
    depth = np.full((INTR.height, INTR.width), far, dtype=np.float32)
    square = np.zeros(depth.shape, bool)
    square[40:80, 60:100] = True
    depth[square] = near
    return depth


def test_flying_pixels_between_two_surfaces_are_veil_points_and_nothing_else_is():
    clean = _step_scene()
    noisy = add_flying_pixels(clean, probability=1.0, rng=np.random.default_rng(0))
    points, pixels = _points(noisy)
    veil = veil_mask(points, np.arange(len(points)), config=PreprocessConfig())
    moved = (noisy != clean).reshape(-1)[pixels]
    z = noisy.reshape(-1)[pixels]
    mid_air = moved & (z > 0.5 + 0.02) & (z < 0.8 - 0.02)  # 2 cm or more off both surfaces
    assert mid_air.sum() > 100
    assert veil[mid_air].mean() > 0.9
    assert not veil[~moved].any()  # no point of either true surface is dropped
    clean_points, _ = _points(clean)
    everything = np.arange(len(clean_points))
    assert not veil_mask(clean_points, everything, config=PreprocessConfig()).any()


def test_a_grazing_plane_and_a_hidden_dense_surface_are_kept():
    # A plane seen 13-15 degrees off edge-on: depth rises steeply from pixel to pixel.
    normal = np.array([0.0, -np.cos(np.radians(15.0)), np.sin(np.radians(15.0))])
    v, u = np.mgrid[0 : INTR.height, 0 : INTR.width]
    rays = np.stack([(u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones(u.shape)], -1)
    depth = (0.3 / (rays @ normal)).astype(np.float32)
    grazing = np.abs(rays @ normal) / np.linalg.norm(rays, axis=-1)  # sin(ray-to-plane angle)
    depth[(depth <= 0) | (depth > 3.0) | (grazing < np.sin(np.radians(13.0)))] = np.inf
    points, _ = _points(depth)
    assert not veil_mask(points, np.arange(len(points)), config=PreprocessConfig()).any()
    # A cloud fused from two views: the square's back face 4 cm behind its front, as dense.
    front, _ = _points(_step_scene())
    square = np.abs(front[:, 2] - 0.5) < 1e-6
    back = front[square] * (0.54 / 0.5)
    fused = np.concatenate([front, back])
    assert not veil_mask(fused, np.arange(len(fused)), config=PreprocessConfig()).any()


def test_smoothing_reduces_noise_and_keeps_a_curved_surface():
    rng = np.random.default_rng(0)
    g = np.arange(-0.04, 0.04, 0.002)
    x, y = np.meshgrid(g, g)
    plane = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.5)], axis=1)
    noisy = plane + rng.normal(scale=0.002, size=plane.shape) * [0, 0, 1]
    smoothed = smooth_points(noisy, config=PreprocessConfig())
    assert np.std(smoothed[:, 2] - 0.5) < 0.5 * np.std(noisy[:, 2] - 0.5)
    shift = np.linalg.norm(smoothed - noisy, axis=1)
    assert shift.max() <= PreprocessConfig().smooth_max_shift + 1e-12
    # A clean sphere of radius 4 cm sampled about 2 mm apart barely moves (its curvature).
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=0.04).vertices
    moved = np.abs(np.linalg.norm(smooth_points(sphere, config=PreprocessConfig()), axis=1) - 0.04)
    assert moved.max() < 3e-4
    off = smooth_points(noisy, config=PreprocessConfig(smooth_neighbours=0))
    np.testing.assert_array_equal(off, noisy)


def _box_capture(*, flying: float, noise: float = 0.0):
    box = trimesh.creation.box(extents=(0.06, 0.06, 0.10))
    verts = np.asarray(box.vertices) + [0.0, 0.0, 0.05]
    caster = SceneRaycaster(object_vertices=verts, object_faces=np.asarray(box.faces))
    extrinsic = look_at(eye=np.array([0.35, 0.2, 0.45]), target=np.array([0.0, 0.0, 0.05]))
    render = caster.render(
        intrinsics=INTR, extrinsic=extrinsic, depth_noise_std=noise, rng=np.random.default_rng(0)
    )
    depth = render.depth
    if flying:
        depth = add_flying_pixels(depth, probability=flying, rng=np.random.default_rng(1))
    points, _ = _points(depth)
    mesh = trimesh.Trimesh(verts, np.asarray(box.faces))
    return points.astype(np.float32), mesh, extrinsic


def _off_surface(mesh, extrinsic, camera_points):
    world = (np.asarray(camera_points, np.float64) - extrinsic[:3, 3]) @ extrinsic[:3, :3]
    return np.abs(trimesh.proximity.signed_distance(mesh, world))


def test_prepare_scene_drops_the_veil_behind_a_box():
    points, mesh, extrinsic = _box_capture(flying=1.0)
    kept = prepare_scene(points, config=PreprocessConfig(min_object_points=50))
    raw = prepare_scene(points, config=PreprocessConfig(min_object_points=50, veil_angle_deg=None))
    assert raw.stats.veil_points == 0 and kept.stats.veil_points > 30
    # What the test drops hangs in the air: off the box and off the table.
    above = np.flatnonzero(plane_distance(points, kept.table_plane) > 0.008)
    dropped = points[above[veil_mask(points, above, config=PreprocessConfig())]]
    assert len(dropped) == kept.stats.veil_points
    height = plane_distance(dropped, kept.table_plane)
    off = _off_surface(mesh, extrinsic, dropped)
    assert np.mean((off > 0.003) & (height > 0.008)) > 0.95
    # The object it keeps is the box.
    assert _off_surface(mesh, extrinsic, kept.object_cloud).max() < 0.005


def test_noise_is_smoothed_and_the_table_is_flat():
    points, mesh, extrinsic = _box_capture(flying=0.0, noise=0.01)  # 3.5 mm at 0.6 m
    cleaned = prepare_scene(points, config=PreprocessConfig(min_object_points=50))
    raw = prepare_scene(
        points,
        config=PreprocessConfig(min_object_points=50, smooth_neighbours=0, flatten_table=False),
    )
    err_clean = _off_surface(mesh, extrinsic, cleaned.points[cleaned.labels == 1]).mean()
    err_raw = _off_surface(mesh, extrinsic, raw.points[raw.labels == 1]).mean()
    assert err_clean < 0.8 * err_raw
    table = cleaned.points[cleaned.labels == 0]
    assert np.abs(plane_distance(table, cleaned.table_plane)).max() < 1e-6
    assert np.abs(plane_distance(raw.points[raw.labels == 0], raw.table_plane)).max() > 1e-3


@pytest.mark.parametrize(
    "field, value, match",
    [
        ("veil_angle_deg", 95.0, "veil_angle_deg"),
        ("veil_min_jump", 0.0, "veil_min_jump"),
        ("veil_neighbour_radius", 0.5, "veil_neighbour_radius"),
        ("veil_neighbours", 1, "veil_neighbours"),
        ("smooth_neighbours", 3, "smooth_neighbours"),
        ("smooth_max_shift", -1.0, "smooth_max_shift"),
        ("level_view", "upright", "level_view"),
        ("level_min_turn_deg", -1.0, "level_min_turn_deg"),
    ],
)
def test_bad_settings_are_refused(field, value, match):
    points, _, _ = _box_capture(flying=0.0)
    with pytest.raises(ValueError, match=match):
        prepare_scene(points, config=PreprocessConfig(**{field: value}))


def test_ransac_finds_the_plane_under_clutter_and_repeats_itself():
    from s2hgrasp.capture.preprocess import _ransac_plane

    rng = np.random.default_rng(0)
    normal = np.array([0.0, -0.6, -0.8])  # a table seen from above, unit normal
    u, v = np.array([1.0, 0.0, 0.0]), np.cross(normal, [1.0, 0.0, 0.0])
    on = 0.5 * -normal + rng.uniform(-0.3, 0.3, size=(3000, 2)) @ np.stack([u, v])
    on += rng.normal(scale=0.002, size=(3000, 1)) * normal
    clutter = rng.uniform(-0.4, 0.4, size=(7000, 3)) + [0.0, 0.0, 0.8]
    points = np.concatenate([on, clutter])
    config = PreprocessConfig()
    plane = _ransac_plane(points, config=config, rng=np.random.default_rng(5))
    plane = plane if plane[3] > 0 else -plane
    assert np.degrees(np.arccos(min(1.0, plane[:3] @ normal))) < 3.0
    assert abs(plane[3] - 0.5) < 0.006
    again = _ransac_plane(points, config=config, rng=np.random.default_rng(5))
    np.testing.assert_array_equal(again if again[3] > 0 else -again, plane)


def test_a_noisy_capture_prepares_to_the_same_points_every_time():
    points, _, _ = _box_capture(flying=0.5, noise=0.01)
    config = PreprocessConfig(min_object_points=50)
    first = prepare_scene(points, config=config)
    for _ in range(3):
        again = prepare_scene(points, config=config)
        np.testing.assert_array_equal(again.points, first.points)
        np.testing.assert_array_equal(again.table_plane, first.table_plane)
