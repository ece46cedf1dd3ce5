"""The speed benchmarks are plain scripts: each runs from any folder with the package installed
(no module of theirs inside ``s2hgrasp``, nothing added to ``sys.path``)."""

import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
BENCHES = ("bench_hand", "bench_dataset", "bench_metrics", "bench_model", "bench_sample")


@pytest.mark.parametrize("name", BENCHES)
def test_help_runs_from_another_folder(tmp_path, name):
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / f"{name}.py"), "--help"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith(f"usage: {name}.py")


def test_bench_metrics_refuses_an_empty_case_in_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "bench_metrics.py"), "--grasps", "0"],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    assert proc.returncode == 2
    err = proc.stderr.strip()
    assert err == "bench_metrics.py: error: --grasps and --objects must be >= 1, got 0 and 10"
