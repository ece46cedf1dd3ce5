"""Camera rings and random cameras: counts, spacing, look-at geometry and the pinhole model;
the viewpoint of a view recovered from its camera-frame cloud and table plane; the levelled
view of a camera turned about its axis or aimed past the object."""

import math

import numpy as np
import pytest

from s2hgrasp.objects.primitives import rotation_matrix
from s2hgrasp.scenes.cameras import (
    CameraIntrinsics,
    camera_rings,
    level_view,
    look_at,
    random_cameras,
    viewpoint,
)


def test_rings_default_heights_counts_and_spacing():
    target = np.array([0.01, -0.02, 0.05])
    rig = camera_rings(target=target)
    assert len(rig) == 36
    for ring, h in enumerate((0.25, 0.45, 0.65)):
        sel = rig.ring == ring
        assert sel.sum() == 12
        np.testing.assert_allclose(rig.positions[sel, 2], h)
        rel = rig.positions[sel, :2] - target[:2]
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 0.40)
        az = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
        np.testing.assert_allclose(np.diff(az), math.radians(30.0), atol=1e-12)


def test_cameras_look_at_the_target_with_opencv_axes():
    target = np.array([0.0, 0.0, 0.04])
    rig = camera_rings(target=target)
    for E, eye in zip(rig.extrinsics, rig.positions, strict=True):
        R = E[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R @ eye + E[:3, 3], 0.0, atol=1e-12)  # centre maps to 0
        t_cam = R @ target + E[:3, 3]
        np.testing.assert_allclose(t_cam[:2], 0.0, atol=1e-12)  # target on the optical axis
        assert t_cam[2] == pytest.approx(np.linalg.norm(target - eye))
        up_cam = R @ np.array([0.0, 0.0, 1.0])
        assert up_cam[1] < 0  # world up is image up (-y)
        assert abs(up_cam[0]) < 1e-12  # no roll


def test_look_at_rejects_degenerate_views():
    with pytest.raises(ValueError, match="parallel"):
        look_at(eye=np.array([0.0, 0.0, 1.0]), target=np.zeros(3))
    with pytest.raises(ValueError, match="coincide"):
        look_at(eye=np.zeros(3), target=np.zeros(3))


def test_intrinsics_from_fov_projects_the_fov_edges():
    intr = CameraIntrinsics.from_fov(width=640, height=480, hfov_deg=60.0)
    assert intr.fx == pytest.approx(320.0 / math.tan(math.radians(30.0)))
    # A point at the half-FoV angle lands half a pixel outside the outermost pixel centres.
    u = intr.fx * math.tan(math.radians(30.0)) + intr.cx
    assert u == pytest.approx(639.5)
    K = intr.K
    assert K.shape == (3, 3) and K[0, 2] == pytest.approx(319.5) and K[1, 2] == pytest.approx(239.5)
    with pytest.raises(ValueError, match="hfov"):
        CameraIntrinsics.from_fov(width=640, height=480, hfov_deg=180.0)


def _random_rig(seed=0, **kw):
    args = dict(
        target=np.array([0.02, -0.01, 0.06]),
        rings=3,
        per_ring=12,
        distance_range=(0.35, 1.1),
        elevation_range_deg=(10.0, 75.0),
        rng=np.random.default_rng(seed),
    )
    args.update(kw)
    return args["target"], random_cameras(**args)


def test_random_cameras_lie_in_their_ranges_and_go_round_each_group():
    target, rig = _random_rig()
    assert len(rig) == 36 and np.bincount(rig.ring).tolist() == [12, 12, 12]
    rel = rig.positions - target
    dist = np.linalg.norm(rel, axis=1)
    elev = np.degrees(np.arcsin(rel[:, 2] / dist))
    assert dist.min() >= 0.35 and dist.max() <= 1.1
    assert elev.min() >= 10.0 and elev.max() <= 75.0
    assert dist.std() > 0.1 and elev.std() > 10.0  # really spread, not one ring
    np.testing.assert_allclose(rig.heights, rig.positions[:, 2])
    for g in range(3):
        az = np.unwrap(np.arctan2(rel[rig.ring == g, 1], rel[rig.ring == g, 0]))
        np.testing.assert_allclose(np.diff(az), math.radians(30.0), atol=1e-9)
    for E, eye in zip(rig.extrinsics, rig.positions, strict=True):
        R = E[:3, :3]
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
        t_cam = R @ target + E[:3, 3]
        np.testing.assert_allclose(t_cam[:2], 0.0, atol=1e-12)  # target on the optical axis
        assert t_cam[2] == pytest.approx(np.linalg.norm(target - eye))


def test_random_cameras_follow_the_seed():
    _, a = _random_rig(seed=3)
    _, b = _random_rig(seed=3)
    _, c = _random_rig(seed=4)
    np.testing.assert_array_equal(a.extrinsics, b.extrinsics)
    assert not np.allclose(a.positions, c.positions)


@pytest.mark.parametrize(
    "kw",
    [
        {"distance_range": (0.8, 0.4)},
        {"distance_range": (0.0, 0.4)},
        {"elevation_range_deg": (10.0, 90.0)},
        {"elevation_range_deg": (-5.0, 30.0)},
        {"rings": 0},
    ],
)
def test_random_cameras_reject_impossible_ranges(kw):
    with pytest.raises(ValueError):
        _random_rig(**kw)


def _to_camera(E, points_world, plane_world):
    R, t = E[:3, :3], E[:3, 3]
    normal = R @ plane_world[:3]
    return points_world @ R.T + t, np.append(normal, plane_world[3] - normal @ t)


def test_viewpoint_recovers_each_random_cameras_distance_and_elevation():
    target = np.array([0.02, -0.01, 0.06])
    rig = random_cameras(
        target=target, rings=3, per_ring=4, distance_range=(0.35, 1.1),
        elevation_range_deg=(10.0, 75.0), rng=np.random.default_rng(3),
    )  # fmt: skip
    # Points symmetric about the target (centroid = target); the table z = 0, its plane scaled.
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.03
    for E, eye in zip(rig.extrinsics, rig.positions, strict=True):
        pts, plane = _to_camera(E, target + corners, np.array([0.0, 0.0, 3.0, 0.0]))
        distance, elevation = viewpoint(object_points=pts, table_plane=plane)
        true_distance = np.linalg.norm(eye - target)
        assert distance == pytest.approx(true_distance, abs=1e-9)
        assert elevation == pytest.approx(
            math.degrees(math.asin((eye[2] - target[2]) / true_distance)), abs=1e-7
        )
        assert 10.0 <= elevation <= 75.0


def test_viewpoint_of_a_camera_below_the_table_is_negative_and_bad_input_raises():
    target = np.array([0.0, 0.0, 0.1])
    E = look_at(eye=np.array([0.5, 0.0, -0.4]), target=target)
    pts, plane = _to_camera(E, target[None], np.array([0.0, 0.0, 1.0, 0.0]))
    distance, elevation = viewpoint(object_points=pts, table_plane=plane)
    assert distance == pytest.approx(math.hypot(0.5, 0.5))
    assert elevation == pytest.approx(-45.0)
    with pytest.raises(ValueError, match="finite object point"):
        viewpoint(object_points=np.zeros((0, 3)), table_plane=plane)
    with pytest.raises(ValueError, match="finite object point"):
        viewpoint(object_points=np.array([[np.nan, 0.0, 1.0]]), table_plane=plane)
    with pytest.raises(ValueError, match="no normal"):
        viewpoint(object_points=pts, table_plane=np.zeros(4))


def _roll(deg: float) -> np.ndarray:
    """(3, 3) camera-frame rotation of a camera turned by ``deg`` about its optical axis."""
    a = math.radians(deg)
    return np.array([[math.cos(a), math.sin(a), 0.0], [-math.sin(a), math.cos(a), 0.0], [0, 0, 1]])


def _turn(axis, deg: float) -> np.ndarray:
    """The rotation by ``deg`` about ``axis``."""
    return rotation_matrix(np.asarray(axis, dtype=np.float64), math.radians(deg))


def test_level_view_is_the_identity_for_every_dataset_camera():
    """The dataset's cameras are upright and aimed at the target: levelling leaves them alone."""
    target = np.array([0.01, -0.02, 0.05])
    rig = camera_rings(target=target)
    for E in rig.extrinsics:
        t_cam, plane = _to_camera(E, target[None], np.array([0.0, 0.0, 1.0, 0.0]))
        for mode in ("aim", "roll", "none"):
            R = level_view(target=t_cam[0], table_plane=plane, mode=mode)
            np.testing.assert_allclose(R, np.eye(3), atol=1e-12)


@pytest.mark.parametrize("roll_deg", [-170.0, -90.0, -20.0, 5.0, 30.0, 90.0, 135.0])
def test_level_view_undoes_a_camera_turned_about_its_axis(roll_deg):
    """A camera of the ring turned about its optical axis: "roll" and "aim" turn it back."""
    target = np.array([0.0, 0.0, 0.04])
    E = look_at(eye=np.array([0.3, 0.25, 0.45]), target=target)
    t_cam, plane = _to_camera(E, target[None], np.array([0.0, 0.0, 2.0, 0.0]))
    Q = _roll(roll_deg)
    for mode in ("aim", "roll"):
        R = level_view(
            target=Q @ t_cam[0], table_plane=np.append(Q @ plane[:3], plane[3]), mode=mode
        )
        np.testing.assert_allclose(R @ Q, np.eye(3), atol=1e-9)


def test_level_view_aims_at_the_target_with_the_table_up_in_the_image():
    """Any camera orientation at the same place: the levelled camera looks at the target, the
    table normal has no sideways part and points up (−y) in its image, and it is the same
    frame whatever the camera's own orientation was (the levelled cloud does not depend on it)."""
    rng = np.random.default_rng(0)
    target = np.array([0.1, -0.05, 0.5])
    normal = np.array([0.0, -0.8, -0.6])  # a camera above the table, looking down at 37°
    plane = np.append(normal, 0.3)
    R0 = level_view(target=target, table_plane=plane)
    np.testing.assert_allclose(R0 @ R0.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R0) == pytest.approx(1.0)
    aimed = R0 @ target
    np.testing.assert_allclose(aimed[:2], 0.0, atol=1e-12)
    assert aimed[2] == pytest.approx(np.linalg.norm(target))
    up = R0 @ normal
    assert abs(up[0]) < 1e-12 and up[1] < 0
    for _ in range(5):
        Q = _turn(rng.normal(size=3), rng.uniform(5.0, 175.0))
        R = level_view(target=Q @ target, table_plane=np.append(Q @ normal, 0.3))
        np.testing.assert_allclose(R @ Q, R0, atol=1e-9)  # same levelled frame
        # "roll" keeps the optical axis: the levelled camera still looks along +z.
        Rr = level_view(target=Q @ target, table_plane=np.append(Q @ normal, 0.3), mode="roll")
        np.testing.assert_allclose(Rr[2], [0.0, 0.0, 1.0], atol=1e-12)
        up = Rr @ Q @ normal
        assert abs(up[0]) < 1e-9 and up[1] < 0


def test_level_view_of_a_camera_looking_straight_down_and_bad_input():
    plane = np.array([0.0, 0.0, -1.0, 0.5])  # the table faces the camera head-on
    np.testing.assert_allclose(
        level_view(target=np.array([0.0, 0.0, 0.4]), table_plane=plane), np.eye(3)
    )
    np.testing.assert_allclose(
        level_view(target=np.array([0.1, 0.0, 0.4]), table_plane=plane, mode="roll"), np.eye(3)
    )
    with pytest.raises(ValueError, match="mode"):
        level_view(target=np.ones(3), table_plane=plane, mode="upright")
    with pytest.raises(ValueError, match="no normal"):
        level_view(target=np.ones(3), table_plane=np.zeros(4))
    with pytest.raises(ValueError, match="off the camera"):
        level_view(target=np.zeros(3), table_plane=plane)
