"""scripts/score_example.py's cameras: the example's is the example capture's, and the others
see the same object on the same table from where they say."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def score_example(load_script):
    return load_script("score_example")


def test_the_example_camera_renders_the_shipped_capture(score_example, monkeypatch):
    monkeypatch.chdir(REPO)  # _scenes compares against data/examples/duck_on_table.ply
    ((name, cloud, *_),) = score_example._scenes(0, 0, "example")
    assert name == "duck" and cloud.shape[1] == 3


@pytest.mark.parametrize("camera", ["far", "low", "high", "vga"])
def test_each_camera_sees_the_object_from_its_distance_and_elevation(score_example, camera):
    from s2hgrasp.capture.example import duck_mesh
    from s2hgrasp.data.builder import table_plane_in_camera

    v, f = duck_mesh()
    cloud, extrinsic, _ = score_example._render(v, f, camera)
    distance, height, width, rows, _ = score_example.CAMERAS[camera]
    assert len(cloud) <= width * rows and np.isfinite(cloud).all()
    # The camera centre in the world is where CAMERAS puts it: `distance` from the object's
    # vertical axis, `height` above the table.
    rot, t = extrinsic[:3, :3], extrinsic[:3, 3]
    eye = -rot.T @ t
    target = 0.5 * (v.min(axis=0) + v.max(axis=0))
    assert math.hypot(*(eye[:2] - target[:2])) == pytest.approx(distance, abs=1e-9)
    assert eye[2] == pytest.approx(height, abs=1e-9)
    # Every returned point is on or above the table (the sensor noise is a few millimetres),
    # and some of them are the duck (more than 1 cm above the table).
    plane = table_plane_in_camera(extrinsic)
    heights = cloud @ plane[:3] + plane[3]
    assert heights.min() > -0.01
    assert (heights > 0.01).sum() > 50


def test_true_surface_points_lie_on_the_mesh_placed_in_the_camera_frame(score_example):
    import trimesh

    from s2hgrasp.capture.example import duck_mesh

    v, f = duck_mesh()
    _, extrinsic, _ = score_example._render(v, f, "far")
    pts = score_example._true_surface(SimpleMesh(v, f), extrinsic, 3000)
    assert pts.shape == (3000, 3)
    # Back in the world frame every point is on the duck's surface.
    world = (pts - extrinsic[:3, 3]) @ extrinsic[:3, :3]
    _, dist, _ = trimesh.proximity.closest_point(trimesh.Trimesh(v, f, process=False), world)
    assert dist.max() < 1e-9


class SimpleMesh:
    def __init__(self, vertices, faces):
        self.vertices, self.faces = vertices, faces


def test_the_sensor_options_change_the_render_as_they_say(score_example):
    from s2hgrasp.capture.example import duck_mesh
    from s2hgrasp.data.builder import table_plane_in_camera

    v, f = duck_mesh()
    clean, extrinsic, _ = score_example._render(v, f, "example")
    flat, *_ = score_example._render(v, f, "example", score_example.Sensor(depth_noise=0.0))
    flying, *_ = score_example._render(v, f, "example", score_example.Sensor(flying_pixels=1.0))
    assert clean.shape == flat.shape == flying.shape  # the same pixels return
    # Without noise the table points lie on the table to the millimetre quantisation.
    plane = table_plane_in_camera(extrinsic)
    heights = flat @ plane[:3] + plane[3]
    on_table = heights < 0.003
    assert np.abs(heights[on_table]).max() < 0.002
    assert np.abs(heights[on_table]).max() < np.abs((clean @ plane[:3] + plane[3])[on_table]).max()
    # Flying pixels: points hang in the air between the duck and the table behind it.
    from s2hgrasp.geometry import MeshQuery

    duck = MeshQuery(v, f, nthreads=1)

    def off_both(cloud):
        world = (cloud.astype(np.float64) - extrinsic[:3, 3]) @ extrinsic[:3, :3]
        return int(((duck.distance(world) > 0.01) & (world[:, 2] > 0.01)).sum())

    assert off_both(clean) == 0 and off_both(flying) > 20


def test_a_turned_or_aimed_past_camera_renders_as_it_says(score_example):
    """--camera-roll turns the camera about its axis (the same points, turned: the table's up
    direction turns in the image), --camera-aim-offset aims it to the side (the object leaves
    the image centre), and each render's extrinsic is the camera that took it."""
    import math

    from s2hgrasp.capture.example import duck_mesh
    from s2hgrasp.data.builder import table_plane_in_camera

    v, f = duck_mesh()
    Sensor = score_example.Sensor
    _, upright, _ = score_example._render(v, f, "example")
    cloud, turned, _ = score_example._render(v, f, "example", Sensor(roll_deg=90.0))
    # The same camera centre, the same optical axis, turned by 90° about it.
    np.testing.assert_allclose(np.linalg.inv(turned)[:3, 3], np.linalg.inv(upright)[:3, 3])
    np.testing.assert_allclose(turned[2, :3], upright[2, :3], atol=1e-12)
    up = table_plane_in_camera(turned)[:3]
    assert math.degrees(math.atan2(-up[0], -up[1])) == pytest.approx(90.0, abs=1e-6)
    world = (cloud.astype(np.float64) - turned[:3, 3]) @ turned[:3, :3]
    assert np.abs(world[world[:, 2] < 0.003, 2]).max() < 0.003  # the table is still z = 0
    cloud, aimed, _ = score_example._render(v, f, "example", Sensor(aim_offset=0.15))
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    c = aimed[:3, :3] @ centre + aimed[:3, 3]
    assert math.degrees(math.atan2(-c[0], c[2])) == pytest.approx(15.0, abs=1.0)  # to the left
    assert table_plane_in_camera(aimed)[0] == pytest.approx(0.0, abs=1e-12)  # still upright


def test_csv_rows_read_back(score_example, tmp_path):
    import csv

    row = tuple(float(i) for i in range(len(score_example.COLUMNS)))
    path = tmp_path / "scores.csv"
    score_example._write_csv(str(path), [("refined", "far", "duck", row)])
    with open(path, newline="") as fh:
        (read,) = list(csv.DictReader(fh))
    assert (read["mode"], read["camera"], read["scene"]) == ("refined", "far", "duck")
    assert [float(read[c]) for c in score_example.COLUMNS] == list(row)


def test_clutter_stands_cans_round_the_object_where_it_says(score_example):
    """--clutter GAP: a can on each side, GAP from the object's extreme point that way, on the
    table, seen in the render, with the camera still aimed at the object."""
    from s2hgrasp.capture.example import duck_mesh

    v, f = duck_mesh()
    _, plain, none = score_example._render(v, f, "example")
    cloud, extrinsic, cans = score_example._render(v, f, "example", clutter=0.03)
    assert none is None
    assert np.array_equal(plain, extrinsic)  # the same camera, aimed at the duck
    assert len(cans.vertices) == 3 * (len(cans.vertices) // 3) and cans.faces.max() < len(
        cans.vertices
    )
    n = len(cans.vertices) // 3
    rot, t = extrinsic[:3, :3], extrinsic[:3, 3]
    eye = -rot.T @ t
    centre = 0.5 * (v.min(axis=0) + v.max(axis=0))
    right = rot.T @ np.array([1.0, 0.0, 0.0])  # the image's x axis in the world
    right = right / np.linalg.norm(right[:2])
    away = (centre - eye) * np.array([1.0, 1.0, 0.0])
    away = away / np.linalg.norm(away)
    for k, side in enumerate((-right, right, away)):  # CLUTTER_SIDES: left, right, behind
        can = cans.vertices[k * n : (k + 1) * n]
        assert can[:, 2].min() == pytest.approx(0.0, abs=1e-9)  # standing on the table
        gap = (can[:, :2] @ side[:2]).min() - (v[:, :2] @ side[:2]).max()
        assert gap == pytest.approx(0.03, abs=1e-3)
    # The render sees the cans: points more than 12 cm above the table (the duck is lower).
    world = (cloud - t) @ rot
    assert v[:, 2].max() < 0.12 and (world[:, 2] > 0.12).sum() > 100
    one, *_ = score_example._render(v, f, "example", clutter=0.03, clutter_sides=("behind",))
    world_one = (one - t) @ rot
    high = world_one[world_one[:, 2] > 0.12]  # only the can behind the duck stands that tall
    assert len(high) > 50 and np.all((high[:, :2] - centre[:2]) @ away[:2] > 0.03)


def test_clutter_csv_has_the_neighbour_columns(score_example, tmp_path):
    import csv

    columns = (*score_example.COLUMNS, *score_example.CLUTTER_COLUMNS)
    row = tuple(float(i) for i in range(len(columns)))
    path = tmp_path / "scores.csv"
    score_example._write_csv(str(path), [("refined", "example", "duck", row)], clutter=True)
    with open(path, newline="") as fh:
        (read,) = list(csv.DictReader(fh))
    assert [float(read[c]) for c in columns] == list(row)
