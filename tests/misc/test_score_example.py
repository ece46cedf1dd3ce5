"""scripts/score_example.py's cameras: the example's is the example capture's, and the others
see the same object on the same table from where they say."""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def score_example():
    spec = importlib.util.spec_from_file_location(
        "score_example_under_test", REPO / "scripts" / "score_example.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    yield module
    del sys.modules[spec.name]


def test_the_example_camera_renders_the_shipped_capture(score_example, monkeypatch):
    monkeypatch.chdir(REPO)  # _scenes compares against data/examples/duck_on_table.ply
    ((name, cloud, *_),) = score_example._scenes(0, 0, "example")
    assert name == "duck" and cloud.shape[1] == 3


@pytest.mark.parametrize("camera", ["far", "low", "high", "vga"])
def test_each_camera_sees_the_object_from_its_distance_and_elevation(score_example, camera):
    from s2hgrasp.capture.example import duck_mesh
    from s2hgrasp.data.builder import table_plane_in_camera

    v, f = duck_mesh()
    cloud, extrinsic = score_example._render(v, f, camera)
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
    _, extrinsic = score_example._render(v, f, "far")
    pts = score_example._true_surface(SimpleMesh(v, f), extrinsic, 3000)
    assert pts.shape == (3000, 3)
    # Back in the world frame every point is on the duck's surface.
    world = (pts - extrinsic[:3, 3]) @ extrinsic[:3, :3]
    _, dist, _ = trimesh.proximity.closest_point(trimesh.Trimesh(v, f, process=False), world)
    assert dist.max() < 1e-9


class SimpleMesh:
    def __init__(self, vertices, faces):
        self.vertices, self.faces = vertices, faces
