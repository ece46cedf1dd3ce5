"""scripts/plot_tradeoff.py: methods of several evaluations in one trade-off plot, a shared
method taken from the first directory that holds it, bad input as one line and status 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

from s2hgrasp.evaluation.records import GraspRecord, records_csv
from s2hgrasp.metrics import GraspMetrics

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "plot_tradeoff.py"


def _record(method: str, scene: int, volume: float, displacement: float) -> GraspRecord:
    return GraspRecord(
        method=method,
        scene=scene,
        grasp=0,
        object_id=f"box_{scene}",
        category="box",
        pose_id=0,
        view_id=0,
        sample_index=scene,
        metrics=GraspMetrics(
            penetration_depth_cm=0.1,
            penetration_volume_cm3=volume,
            intersection_volume_cm3=0.0,
            displacement_cm=displacement,
            contact=True,
            table_penetration_cm=0.0,
            fingers_in_contact=3,
        ),
        hand=np.zeros(61, dtype=np.float32),
    )


def _eval_dir(root: Path, name: str, rows: dict[str, list[tuple[float, float]]]) -> Path:
    out = root / name
    out.mkdir()
    records = [_record(m, i, v, d) for m, values in rows.items() for i, (v, d) in enumerate(values)]
    (out / "grasps.csv").write_text(records_csv(records))
    return out


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=120
    )


def test_methods_of_two_evaluations_in_one_plot(tmp_path):
    a = _eval_dir(
        tmp_path, "a", {"GT": [(1.0, 1.0), (1.0, 2.0)], "Ours": [(10.0, 2.0), (12.0, 4.0)]}
    )
    b = _eval_dir(
        tmp_path,
        "b",
        {"GT": [(9.0, 9.0)] * 2, "Ours": [(0.0, 0.0)] * 2, "GC, λ 2": [(6.0, 3.0), (8.0, 5.0)]},
    )
    png = tmp_path / "t.png"
    done = _run(str(a), str(b / "grasps.csv"), "--out", str(png))
    assert done.returncode == 0, done.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    lines = done.stdout.splitlines()
    # Means over the scenes; "GT" and "Ours" from the first directory, "GC, λ 2" from the second.
    assert "GT: volume 1.00 cm³, displacement 1.50 cm" in lines
    assert "Ours: volume 11.00 cm³, displacement 3.00 cm" in lines
    assert "GC, λ 2: volume 7.00 cm³, displacement 4.00 cm" in lines
    assert sum("skipped" in line for line in lines) == 2

    kept = _run(str(a), str(b), "--out", str(png), "--method", "GC, λ 2", "--method", "Ours")
    assert kept.returncode == 0, kept.stderr
    plotted = [line.split(":")[0] for line in kept.stdout.splitlines() if "volume" in line]
    assert plotted == ["GC, λ 2", "Ours"]


def test_unknown_method_and_foreign_csv_are_one_line_and_status_2(tmp_path):
    a = _eval_dir(tmp_path, "a", {"Ours": [(10.0, 2.0)]})
    done = _run(str(a), "--out", str(tmp_path / "t.png"), "--method", "Ours", "--method", "Nobody")
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        "plot_tradeoff.py: error: --method: not in the evaluations: Nobody"
    ], done.stderr
    (tmp_path / "bad.csv").write_text("not,an,evaluation\n1,2,3\n")
    done = _run(str(tmp_path / "bad.csv"), "--out", str(tmp_path / "t.png"))
    assert done.returncode == 2 and "not an s2hgrasp evaluation CSV" in done.stderr
    assert not (tmp_path / "t.png").exists()
