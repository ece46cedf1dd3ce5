"""The levelled view: a capture from a camera turned about its axis (or held any way at the same
place) reaches the model in one frame, and its grasps come back in the capture's own frame."""

import math

import numpy as np
import pytest
import torch
from capture_scenes import make_scene
from capture_scenes import prepare_as_seen as prepare_scene

from s2hgrasp.capture import PreprocessConfig
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.hand import load_hand
from s2hgrasp.inference import generate_grasps
from s2hgrasp.models.s2hgrasp_net import S2HGraspNet
from s2hgrasp.models.synthetic import tiny_model_config
from s2hgrasp.objects.primitives import rotation_matrix
from s2hgrasp.sampling import SamplingConfig

SMALL = PreprocessConfig(object_points=128, table_points=128)


def _turn(axis, deg: float) -> np.ndarray:
    """The rotation by ``deg`` about ``axis``."""
    return rotation_matrix(np.asarray(axis, dtype=np.float64), math.radians(deg))


def _angle_deg(R: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, (np.trace(R) - 1.0) / 2.0))))


@pytest.fixture(scope="module")
def scene():
    return make_scene(distractor=False)


@pytest.fixture(scope="module")
def net():
    torch.manual_seed(0)
    return S2HGraspNet(tiny_model_config(denoiser_layers=1), load_hand("open")).eval()


def test_an_upright_camera_aimed_at_the_object_is_left_alone(scene):
    from s2hgrasp.scenes.cameras import level_view

    prepared = prepare_scene(scene.points)
    # The synthetic camera is upright and aimed at the box's middle; the levelled camera would
    # aim at the visible points' centroid instead, less than 2° away: not applied.
    centre = prepared.object_cloud.astype(np.float64).mean(axis=0)
    turn = _angle_deg(level_view(target=centre, table_plane=prepared.table_plane))
    assert 0.05 < turn < PreprocessConfig().level_min_turn_deg
    np.testing.assert_array_equal(prepared.view_rotation, np.eye(3))
    applied = prepare_scene(scene.points, config=PreprocessConfig(level_min_turn_deg=0.0))
    assert _angle_deg(applied.view_rotation) == pytest.approx(turn, abs=0.01)  # before smoothing
    for mode in ("roll", "none"):
        other = prepare_scene(scene.points, config=PreprocessConfig(level_view=mode))
        np.testing.assert_array_equal(other.view_rotation, np.eye(3))
        np.testing.assert_array_equal(other.points, prepared.points)


@pytest.mark.parametrize("roll_deg", [30.0, 90.0, 180.0])
def test_a_camera_turned_about_its_axis_is_levelled_back(scene, roll_deg):
    from s2hgrasp.scenes.cameras import level_view

    base = prepare_scene(scene.points)
    Q = _turn([0.0, 0.0, 1.0], roll_deg)  # the same camera held turned: points turn about z
    turned = prepare_scene((scene.points.astype(np.float64) @ Q.T).astype(np.float32))
    assert turned.stats.object_points == base.stats.object_points
    # The upright capture's own levelled frame (its turn, under 2°, is not applied to it).
    aimed = level_view(
        target=base.object_cloud.astype(np.float64).mean(axis=0), table_plane=base.table_plane
    )
    np.testing.assert_allclose(turned.view_rotation @ Q, aimed, atol=1e-4)
    assert _angle_deg(turned.view_rotation) == pytest.approx(roll_deg, abs=5.0)


def test_grasps_of_a_turned_capture_are_the_turned_grasps(scene, net):
    """Sampling a capture and the same capture from a camera held another way gives the same
    grasps, turned, once the view is levelled; without levelling the network (untrained here, as
    any network trained on upright cameras) gives other grasps, so the check can fail."""
    prepared = prepare_scene(scene.points, config=SMALL)
    cloud = prepared.points.astype(np.float64)
    plane = prepared.table_plane
    R = prepared.view_rotation
    # 120° about a diagonal: a camera held on its side and aimed elsewhere; a signed permutation,
    # so the turned cloud and R Qᵀ are exact and the levelled clouds agree to rounding (the
    # network's farthest-point sampling would amplify larger differences).
    Q = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    turned_cloud = (cloud @ Q.T).astype(np.float32)
    turned_plane = np.append(Q @ plane[:3], plane[3])
    config = SamplingConfig(steps=5, guidance=GuidanceConfig(mode="none"))

    def draw(points, table, rotation):
        return generate_grasps(
            points, net, num=3, config=config, seed=7, table_plane=table, view_rotation=rotation
        )

    ref = draw(cloud.astype(np.float32), plane, R)
    got = draw(turned_cloud, turned_plane, R @ Q.T)
    np.testing.assert_allclose(got.vertices, ref.vertices @ Q.T, atol=1e-5)
    np.testing.assert_allclose(got.joints, ref.joints @ Q.T, atol=1e-5)
    np.testing.assert_allclose(got.hand[:, :55], ref.hand[:, :55], atol=1e-5)  # β, θ unchanged
    np.testing.assert_allclose(got.table_plane[:3], Q @ ref.table_plane[:3], atol=1e-5)
    np.testing.assert_allclose(got.table_plane[3], ref.table_plane[3], atol=1e-6)
    raw = draw(cloud.astype(np.float32), plane, None)
    raw_turned = draw(turned_cloud, turned_plane, None)
    assert np.abs(raw_turned.vertices - raw.vertices @ Q.T).max() > 1e-2  # 1 cm


def test_view_rotation_must_be_a_rotation(scene, net):
    prepared = prepare_scene(scene.points, config=SMALL)
    for bad in (np.eye(4), 2.0 * np.eye(3), np.diag([1.0, 1.0, -1.0])):
        with pytest.raises(ValueError, match="rotation"):
            generate_grasps(prepared.points, net, num=1, view_rotation=bad)


def _plane_capture(aim_offset_deg: float, *, half=(0.4, 0.3), pitch=0.004):
    """A table z = 0 seen through a pinhole window of half-widths ``half`` (x / z, y / z) by a
    camera 0.45 m up and 0.4 m away from the object's foot (0, 0, 0), upright, turned
    ``aim_offset_deg`` to the side of it: (table points (T, 3), object centroid (3,),
    plane (4,), seen bounds (4,)), capture frame."""
    from s2hgrasp.scenes.cameras import look_at

    eye = np.array([0.4, 0.0, 0.45])
    yaw = _turn([0.0, 0.0, 1.0], aim_offset_deg)
    target = eye + yaw @ (np.array([0.0, 0.0, 0.04]) - eye)
    E = look_at(eye=eye, target=target)
    u, v = np.meshgrid(np.arange(-half[0], half[0], pitch), np.arange(-half[1], half[1], pitch))
    rays = np.stack([u.ravel(), v.ravel(), np.ones(u.size)], axis=1)
    n = E[:3, :3] @ np.array([0.0, 0.0, 1.0])
    d = -n @ E[:3, 3]
    t = -d / (rays @ n)
    table = rays[t > 0] * t[t > 0, None]
    centre = E[:3, :3] @ np.array([0.0, 0.0, 0.04]) + E[:3, 3]
    seen = np.array([u.min(), u.max(), v.min(), v.max()])
    return table, centre, np.append(n, d), seen, E


def test_a_centred_capture_keeps_its_table_as_it_is():
    from s2hgrasp.capture.preprocess import centre_table

    table, centre, plane, seen, _ = _plane_capture(0.0)
    out, filled = centre_table(table, plane=plane, centre=centre, seen=seen, radius=0.6)
    assert out is table and filled == 0


@pytest.mark.parametrize("aim_offset_deg", [12.0, -20.0])
def test_an_off_centre_capture_gets_the_table_of_a_camera_aimed_at_the_object(aim_offset_deg):
    """A camera turned to the side of the object: every point on the plane and within the
    radius, the kept points the capture's own, and the table the camera aimed at the object
    sees (the same camera, built directly through its own window) reached left and right."""
    from s2hgrasp.capture.preprocess import centre_table

    table, centre, plane, seen, E = _plane_capture(aim_offset_deg)
    out, filled = centre_table(table, plane=plane, centre=centre, seen=seen, radius=0.6)
    out = out.astype(float)
    assert 0 < filled < len(out)
    kept = out[: len(out) - filled]  # the filled ones come last
    assert np.all(np.isin(kept.view("V24"), table.astype(float).view("V24")))
    np.testing.assert_allclose(out @ plane[:3] + plane[3], 0.0, atol=1e-9)  # on the table
    foot = centre - (centre @ plane[:3] + plane[3]) * plane[:3]
    assert np.linalg.norm(out - foot, axis=1).max() <= 0.6 + 1e-9

    def world(points, extrinsic):
        return (np.asarray(points, dtype=float) - extrinsic[:3, 3]) @ extrinsic[:3, :3]

    aimed, _, _, _, E0 = _plane_capture(0.0)  # the same camera aimed at the object
    truth = world(aimed, E0)
    got, before = world(out, E), world(table, E)
    # Across the view (world y; the camera stands at x = 0.4 m, the object at y = 0) the table
    # reaches about as far on both sides and its centroid lies in line with the object, as in
    # the aimed camera's view; before, one side reached 0.3-0.5 m farther than the other. The
    # kept points keep the capture's pixel density, which the turn stretches, and nothing is
    # filled beyond the far side: the centroids agree to about a centimetre (10-16 cm before).
    assert abs(np.max(got[:, 1]) + np.min(got[:, 1])) < 0.1
    assert abs(np.max(before[:, 1]) + np.min(before[:, 1])) > 0.3
    assert abs(got[:, 1].mean() - truth[:, 1].mean()) < 0.02
    assert abs(before[:, 1].mean() - truth[:, 1].mean()) > 0.09
    assert np.linalg.norm(got.mean(axis=0) - truth.mean(axis=0)) < 0.02
    assert len(out) == pytest.approx(len(aimed), rel=0.05)


@pytest.mark.parametrize("aim_offset_deg", [0.0, 12.0, -20.0])
def test_the_table_is_never_filled_beyond_where_the_capture_saw_it_end(aim_offset_deg):
    """A table whose far edge is in view (a low camera, a small table): the capture's image ends
    there, not at its field of view. A centred capture is left alone (the far side does not
    count when judging the middle), and an off-centre one is filled only as far from the
    camera as the table it saw."""
    from s2hgrasp.capture.preprocess import centre_table

    table, centre, plane, _, E = _plane_capture(aim_offset_deg)
    world = (table - E[:3, 3]) @ E[:3, :3]
    table = table[world[:, 0] > -0.25]  # the far edge, 0.25 m behind the object's foot
    slope = table[:, :2] / table[:, 2:3]
    seen = np.array([slope[:, 0].min(), slope[:, 0].max(), slope[:, 1].min(), slope[:, 1].max()])
    out, filled = centre_table(table, plane=plane, centre=centre, seen=seen, radius=0.6)
    if aim_offset_deg == 0.0:
        assert out is table and filled == 0
        return
    assert filled > 0
    got = (out[len(out) - filled :] - E[:3, 3]) @ E[:3, :3]
    assert got[:, 0].min() >= -0.25 - 1e-6


def test_the_identity_view_rotation_samples_exactly_as_none(scene, net):
    prepared = prepare_scene(scene.points, config=SMALL)
    config = SamplingConfig(steps=3, guidance=GuidanceConfig(mode="none"))
    a = generate_grasps(prepared.points, net, num=2, config=config, view_rotation=np.eye(3))
    b = generate_grasps(prepared.points, net, num=2, config=config)
    np.testing.assert_array_equal(a.hand, b.hand)
    np.testing.assert_array_equal(a.vertices, b.vertices)
