"""scripts/bench_hand.py: its timing helpers (a smoke test of the table, not a timing test)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

_SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "bench_hand.py"


def _bench():
    spec = importlib.util.spec_from_file_location("bench_hand_script", _SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # for its dataclass
    spec.loader.exec_module(module)
    return module


def test_benchmark_rows_and_table(synthetic_hand):
    bench = _bench()
    benchmark_forward, format_table = bench.benchmark_forward, bench.format_table
    rows = benchmark_forward(synthetic_hand, batch_sizes=(1, 3), min_seconds=0.0, min_calls=2)
    assert [r.batch_size for r in rows] == [1, 3]
    for r in rows:
        assert r.ms_per_call > 0
        assert r.hands_per_s == pytest.approx(r.batch_size / (r.ms_per_call / 1e3))
        assert r.num_vertices == synthetic_hand.num_vertices and r.device == "cpu"
    table = format_table(rows).splitlines()
    assert len(table) == 4 and "hands/s" in table[0]
    with pytest.raises(ValueError, match="batch sizes"):
        benchmark_forward(synthetic_hand, batch_sizes=(0,))


def test_script_fails_with_one_line_for_a_missing_model(tmp_path):
    missing = tmp_path / "MANO_RIGHT.pkl"
    proc = subprocess.run(
        [sys.executable, str(_SCRIPT), "--hand", str(missing), "--cpu-only"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "MANO_RIGHT.pkl" in proc.stderr
    assert "Traceback" not in proc.stderr
