"""scripts/score.py: one JSON object on stdout; bad input exits non-zero with one line."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
import trimesh
from metric_shapes import box, sphere

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "score.py"
KEYS = {
    "penetration_depth_cm",
    "penetration_volume_cm3",
    "intersection_volume_cm3",
    "displacement_cm",
    "contact",
    "table_penetration_cm",
}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120
    )


@pytest.fixture(scope="module")
def meshes(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    box((0.1, 0.1, 0.1)).export(root / "object.obj")
    sphere(0.03, centre=(0.0, 0.0, 0.07), subdivisions=3).export(root / "hand.ply")
    (root / "empty.obj").write_text("")
    open_sheet = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    open_sheet.update_faces(open_sheet.face_normals[:, 2] > 0.5)  # top face only: a sheet
    open_sheet.export(root / "sheet.obj")
    return root


def test_json_output(meshes):
    proc = run(
        str(meshes / "hand.ply"), str(meshes / "object.obj"), "--plane", "0,0,1,0.05", "--json"
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1  # nothing else (e.g. pybullet's banner) reaches stdout
    result = json.loads(lines[0])
    assert set(result) == KEYS
    assert result["contact"] is True
    assert result["penetration_depth_cm"] == pytest.approx(1.0, abs=0.05)
    assert result["table_penetration_cm"] == 0.0


@pytest.mark.parametrize(
    ("hand", "obj", "extra", "reason"),
    [
        ("missing.obj", "object.obj", [], "not found"),
        ("empty.obj", "object.obj", [], "hand mesh"),
        ("hand.ply", "sheet.obj", [], "not watertight"),
        ("hand.ply", "object.obj", ["--plane", "0,0,1"], "--plane"),
    ],
)
def test_bad_input_exits_with_one_line(meshes, hand, obj, extra, reason):
    proc = run(str(meshes / hand), str(meshes / obj), *extra, "--json")
    assert proc.returncode != 0
    assert proc.stdout == ""
    assert len(proc.stderr.strip().splitlines()) == 1
    assert reason in proc.stderr
    assert "Traceback" not in proc.stderr
