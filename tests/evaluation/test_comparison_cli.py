"""The scripts that compare methods across evaluations: plot_tradeoff.py (methods of several
evaluations in one trade-off plot, a shared method taken from the first directory that holds
it) and compare_methods.py (paired differences with bootstrap intervals); bad input as one
line and status 2."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from s2hgrasp.evaluation.records import GraspRecord, chosen_methods, records_csv
from s2hgrasp.metrics import GraspMetrics

SCRIPTS = Path(__file__).resolve().parents[2] / "scripts"


def _record(
    method: str, scene: int, volume: float, displacement: float, *, object_id: str = ""
) -> GraspRecord:
    return GraspRecord(
        method=method,
        scene=scene,
        grasp=0,
        object_id=object_id or f"box_{scene}",
        category="box",
        pose_id=0,
        view_id=scene,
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


def _run(*args: str, script: str = "plot_tradeoff.py") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(SCRIPTS / script), *args], capture_output=True, text=True, timeout=120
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
        "plot_tradeoff.py: error: --method: Nobody: not among the methods (Ours)"
    ], done.stderr
    (tmp_path / "bad.csv").write_text("not,an,evaluation\n1,2,3\n")
    done = _run(str(tmp_path / "bad.csv"), "--out", str(tmp_path / "t.png"))
    assert done.returncode == 2 and "not an s2hgrasp evaluation CSV" in done.stderr
    assert not (tmp_path / "t.png").exists()


def test_paired_difference_of_a_constant_offset_and_of_a_copy(tmp_path):
    # B's volumes are A's minus 2 cm³ on every scene, listed in another order; displacements equal.
    values = [(3.0, 1.0), (5.0, 2.0), (9.0, 0.5), (4.0, 7.0)]
    a = tmp_path / "a"
    a.mkdir()
    rows = [_record("A", i, v, d, object_id=f"o{i % 2}") for i, (v, d) in enumerate(values)]
    (a / "grasps.csv").write_text(records_csv(rows))
    b = tmp_path / "b"
    b.mkdir()
    rows = [_record("B", i, v - 2.0, d, object_id=f"o{i % 2}") for i, (v, d) in enumerate(values)]
    (b / "grasps.csv").write_text(records_csv(rows[::-1]))
    done = _run(
        f"{a}:A", f"{b}:B", "--metric", "penetration_volume_cm3", "--metric", "displacement_cm",
        script="compare_methods.py",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith("4 paired scenes of 2 objects")
    assert lines[1] == (
        "penetration_volume_cm3: +2.000 (scenes +2.000 to +2.000; objects +2.000 to +2.000; n 4)"
    )
    assert lines[2] == (
        "displacement_cm: +0.000 (scenes +0.000 to +0.000; objects +0.000 to +0.000; n 4)"
    )


def test_bootstrap_intervals_hold_the_mean_and_widen_when_objects_are_resampled(tmp_path):
    # Two objects whose scenes differ in opposite directions: the scene interval is narrower.
    d = tmp_path / "e"
    d.mkdir()
    rows = []
    for i in range(40):
        obj, sign = ("o0", 1.0) if i < 20 else ("o1", -1.0)
        rows += [_record("A", i, 5.0 + sign * (1.0 + 0.1 * (i % 3)), 1.0, object_id=obj)]
        rows += [_record("B", i, 5.0, 1.0, object_id=obj)]
    (d / "grasps.csv").write_text(records_csv(rows))
    done = _run(
        f"{d}:A", f"{d}:B", "--metric", "penetration_volume_cm3", script="compare_methods.py"
    )
    assert done.returncode == 0, done.stderr
    line = done.stdout.splitlines()[1]
    nums = [
        float(t.strip("();,")) for t in line.split() if t.strip("();,").lstrip("+-")[:1].isdigit()
    ]
    mean, lo_s, hi_s, lo_o, hi_o = nums[:5]
    assert lo_s <= mean <= hi_s and lo_o <= mean <= hi_o
    assert hi_o - lo_o > 2 * (hi_s - lo_s)


def test_compare_methods_bad_input_is_one_line_and_status_2(tmp_path):
    a = _eval_dir(tmp_path, "a", {"Ours": [(10.0, 2.0)]})
    for args, message in (
        ([f"{a}:Nobody", f"{a}:Ours"], "no method 'Nobody'"),
        ([f"{a}", f"{a}:Ours"], "expected DIR:METHOD"),
        ([f"{a}:Ours", f"{a}:Ours", "--metric", "speed"], "--metric: unknown speed"),
    ):
        done = _run(*args, script="compare_methods.py")
        err = done.stderr.strip().splitlines()
        assert done.returncode == 2 and len(err) == 1 and message in err[0], done.stderr


def test_chosen_methods_keeps_the_wanted_order_or_every_method_and_names_the_missing():
    available = ["GT", "Ours", "GC", "Ours"]
    assert chosen_methods(available, None) == ["GT", "Ours", "GC"]
    assert chosen_methods(available, []) == ["GT", "Ours", "GC"]
    assert chosen_methods(available, ["GC", "GT", "GC"]) == ["GC", "GT"]
    message = r"^--method: A; B: not among the methods \(GT; Ours; GC\)$"
    with pytest.raises(ValueError, match=message):
        chosen_methods(available, ["A", "Ours", "B"])
