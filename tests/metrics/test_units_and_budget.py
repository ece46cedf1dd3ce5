"""Meshes not in metres: score.py refuses them in one line; voxelizing is bounded."""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from metric_shapes import box, sphere

from s2hgrasp.metrics import check_metres, score_grasp
from s2hgrasp.metrics.volume import (
    GRASPTTA_PITCH_M,
    MAX_GRID_VOXELS,
    MAX_SUBDIVIDED_FACES,
    object_voxel_points,
    voxel_budget,
)

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "score.py"


@pytest.fixture(scope="module")
def score_main():
    spec = importlib.util.spec_from_file_location("score_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    root = tmp_path_factory.mktemp("units")
    box((0.1, 0.08, 0.06)).export(root / "object_m.obj")
    box((100.0, 80.0, 60.0)).export(root / "object_mm.obj")  # diagonal 141 mm
    box((10.0, 8.0, 6.0)).export(root / "object_cm.obj")
    sphere(0.03, centre=(0.0, 0.0, 0.07), subdivisions=3).export(root / "hand_m.ply")
    hand_mm = sphere(30.0, centre=(0.0, 0.0, 70.0), subdivisions=3)
    hand_mm.export(root / "hand_mm.ply")
    return root


def _one_error_line(capsys) -> str:
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    return lines[0]


@pytest.mark.parametrize(
    ("hand", "obj", "words"),
    [
        ("hand_m.ply", "object_mm.obj", ["object mesh", "millimetres", "141 mm"]),
        ("hand_m.ply", "object_cm.obj", ["object mesh", "centimetres", "14.1 cm"]),
        ("hand_mm.ply", "object_m.obj", ["hand mesh", "millimetres", "104 mm"]),
    ],
)
def test_mesh_not_in_metres_exits_2_in_one_line(score_main, files, capsys, hand, obj, words):
    start = time.perf_counter()
    code = score_main([str(files / hand), str(files / obj), "--json"])
    assert code == 2
    line = _one_error_line(capsys)
    for word in words:
        assert word in line
    assert line.endswith("convert to metres")
    assert time.perf_counter() - start < 5.0  # refused before any voxelizing or simulation


def test_check_metres_threshold_is_the_bounding_box_diagonal():
    side = 1.0 / np.sqrt(3.0)  # a cube of diagonal exactly 1 m
    check_metres(vertices=box((side * 0.999,) * 3).vertices, max_diagonal_m=1.0)
    with pytest.raises(ValueError, match="centimetres"):
        check_metres(vertices=box((side * 1.001,) * 3).vertices, max_diagonal_m=1.0)


def test_same_mesh_twice_warns_and_still_scores(score_main, files, capsys):
    code = score_main([str(files / "object_m.obj"), str(files / "object_m.obj"), "--json"])
    captured = capsys.readouterr()
    assert code == 0
    assert len(captured.out.strip().splitlines()) == 1  # the JSON result
    warning = captured.err.strip().splitlines()
    assert len(warning) == 1 and "warning" in warning[0] and "same vertices" in warning[0]


def test_budget_grid_count_is_analytic():
    extents = (0.1, 0.08, 0.06)
    b = voxel_budget(vertices=box(extents).vertices, faces=box(extents).faces)
    expected = np.prod([np.ceil(e / GRASPTTA_PITCH_M) + 1 for e in extents])
    assert b.grid_voxels == int(expected)


@pytest.mark.parametrize("mesh", [box((0.1, 0.08, 0.06)), sphere(0.05, subdivisions=2)])
def test_budget_bounds_the_real_subdivision(mesh):
    b = voxel_budget(vertices=mesh.vertices, faces=mesh.faces)
    _, faces = trimesh.remesh.subdivide_to_size(
        mesh.vertices, mesh.faces, max_edge=GRASPTTA_PITCH_M / 2, max_iter=10
    )
    assert len(faces) <= b.subdivided_faces
    assert b.subdivided_faces <= 4 * len(faces)  # and it is not a wild over-estimate
    assert len(object_voxel_points(vertices=mesh.vertices, faces=mesh.faces)) > 0


@pytest.mark.parametrize(
    ("extents", "cap"),
    [
        ((183.0, 120.0, 90.0), "grid voxels"),  # a mug in millimetres: 1e13 voxels
        ((2.0, 2.0, 2.0), "grid voxels"),
        ((1.0, 1.0, 1.0), "subdivided faces"),  # 201³ grid is under the cap, 12 × 4¹⁰ faces not
    ],
)
def test_oversized_object_is_refused_before_voxelizing(extents, cap):
    mesh = box(extents)
    b = voxel_budget(vertices=mesh.vertices, faces=mesh.faces)
    assert b.grid_voxels > MAX_GRID_VOXELS or b.subdivided_faces > MAX_SUBDIVIDED_FACES
    start = time.perf_counter()
    with pytest.raises(ValueError, match=cap):
        object_voxel_points(vertices=mesh.vertices, faces=mesh.faces)
    with pytest.raises(ValueError, match="too large to voxelize"):
        score_grasp(
            hand_vertices=mesh.vertices * 0.01,
            hand_faces=mesh.faces,
            obj=mesh,
            metrics="penetration_volume",
        )
    assert time.perf_counter() - start < 2.0
