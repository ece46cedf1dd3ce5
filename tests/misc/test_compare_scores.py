"""scripts/compare_scores.py: paired differences of two score_example.py --csv files, with
bootstrap intervals checked against analytic answers, and its refusals."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
COLUMNS = ("depth_cm", "volume_cm3", "contact_pct", "three_tips_pct", "displacement_cm")


@pytest.fixture(scope="module")
def compare(load_script):
    return load_script("compare_scores")


def _write(path, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(("mode", "camera", "scene", *COLUMNS))
        for r in rows:
            w.writerow(r)
    return path


def _rows(values, *, cameras=("example", "far"), mode="refined"):
    """One row per (camera, scene), metric columns from ``values[i]`` (five numbers)."""
    out, i = [], 0
    for camera in cameras:
        for s in range(len(values) // len(cameras)):
            out.append((mode, camera, f"obj{s}", *values[i]))
            i += 1
    return out


def test_a_constant_shift_is_the_difference_and_its_intervals(tmp_path, compare, capsys):
    rng = np.random.default_rng(0)
    base = rng.uniform(0, 5, size=(20, 5))
    a = _write(tmp_path / "a.csv", _rows(base + [0.1, 0, 0, 0, -2.0]))
    b = _write(tmp_path / "b.csv", _rows(base))
    assert compare.main([str(a), str(b)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("20 paired rows (0 only in A, 0 only in B), 10 objects")
    depth = next(line for line in out.splitlines() if line.startswith("depth_cm"))
    assert depth.split()[3:] == ["0.100", "0.100", "to", "0.100", "0.100", "to", "0.100"]
    disp = next(line for line in out.splitlines() if line.startswith("displacement_cm"))
    assert disp.split()[3] == "-2.000"


def test_intervals_match_the_normal_approximation():
    from s2hgrasp.evaluation.paired import paired_intervals

    rng = np.random.default_rng(1)
    diff = rng.normal(0.5, 2.0, size=400)
    rows, objects = paired_intervals(
        diff, np.arange(400), samples=4000, rng=np.random.default_rng(0)
    )
    half = 1.96 * diff.std(ddof=1) / np.sqrt(len(diff))
    for lo, hi in (rows, objects):  # one row per object: both resample the same units
        assert lo < diff.mean() < hi
        assert (hi - lo) / 2 == pytest.approx(half, rel=0.1)
    # Rows in pairs of equal values (one object seen twice): resampling rows is too narrow by
    # about sqrt(2); resampling objects is not.
    twice = np.repeat(diff[:200], 2)
    rows, objects = paired_intervals(
        twice, np.repeat(np.arange(200), 2), samples=4000, rng=np.random.default_rng(0)
    )
    half = 1.96 * diff[:200].std(ddof=1) / np.sqrt(200)
    assert (objects[1] - objects[0]) / 2 == pytest.approx(half, rel=0.1)
    assert (rows[1] - rows[0]) / 2 == pytest.approx(half / np.sqrt(2), rel=0.1)


def test_rows_pair_by_key_and_mode(tmp_path, compare, capsys):
    values = np.ones((4, 5))
    a = _write(tmp_path / "a.csv", _rows(values) + _rows(values * 3, mode="none"))
    b = _write(tmp_path / "b.csv", _rows(values[:2], cameras=("example",)))
    assert compare.main([str(a), str(b), "--mode", "refined", "--metric", "depth_cm"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("2 paired rows (2 only in A, 0 only in B), 2 objects")


def test_missing_values_are_skipped_with_a_note(tmp_path, compare, capsys):
    values = np.ones((4, 5))
    rows = [(*r[:-1], "nan") for r in _rows(values)]
    a = _write(tmp_path / "a.csv", rows)
    assert compare.main([str(a), str(a)]) == 0
    assert "displacement_cm  skipped: not a number in every paired row" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: [str(d / "nope.csv"), str(d / "nope.csv")], "does not exist"),
        (lambda d: [str(_write(d / "x.csv", [])), str(d / "x.csv"), "--samples", "5"], "--samples"),
        (
            lambda d: [
                str(_write(d / "p.csv", _rows(np.ones((2, 5))))),
                str(_write(d / "q.csv", _rows(np.ones((2, 5)), mode="none"))),
            ],
            "no (mode, camera, scene) row is in both",
        ),
        (
            lambda d: [
                str(_write(d / "p.csv", _rows(np.ones((2, 5))))),
                str(d / "p.csv"),
                "--metric",
                "speed",
            ],
            "no column speed",
        ),
        (
            lambda d: [
                str(_write(d / "p.csv", [("refined", "far", "obj0", 1.0)])),
                str(d / "p.csv"),
                "--metric",
                "depth_cm",
                "--metric",
                "volume_cm3",
            ],
            "cut short",
        ),
    ],
)
def test_bad_input_is_one_line_and_status_2(tmp_path, make, message):
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "compare_scores.py"), *make(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.count("\n") == 1 and message in proc.stderr, proc.stderr
