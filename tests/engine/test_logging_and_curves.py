"""The JSONL metrics log (torn lines, NaN, truncation on resume) and the training-curve plot."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from s2hgrasp.engine.curves import plot_training_curves
from s2hgrasp.engine.logging import MetricsLogger, read_log, truncate_log

ROOT = Path(__file__).resolve().parents[2]


def _write_log(path):
    log = MetricsLogger(path)
    for step in range(1, 7):
        log.log(
            kind="train",
            epoch=step // 3,
            step=step,
            values={"total": 1.0 / step, "param": 0.5 / step, "lr": 1e-4},
        )
    log.log(
        kind="val",
        epoch=2,
        step=6,
        values={"loss/total": 0.3, "loss/param": 0.1, "contact_ratio": 0.8},
    )
    log.close()


def test_log_round_trip_truncate_and_torn_line(tmp_path):
    path = tmp_path / "metrics.jsonl"
    _write_log(path)
    MetricsLogger(path).log(kind="train", epoch=0, step=7, values={"total": float("nan")})
    with path.open("a") as fh:
        fh.write('{"kind": "train", "ep')  # a writer killed mid-line
    records = read_log(path)
    assert len(records) == 8 and records[-1]["total"] == "nan"
    assert records[0] == {
        "kind": "train",
        "epoch": 0,
        "step": 1,
        "total": 1.0,
        "param": 0.5,
        "lr": 1e-4,
    }
    truncate_log(path, step=4)
    assert [r["step"] for r in read_log(path)] == [1, 2, 3, 4]
    assert all(json.loads(line) for line in path.read_text().splitlines())  # torn line gone
    disabled = MetricsLogger(tmp_path / "other.jsonl", enabled=False)
    disabled.log(kind="train", epoch=0, step=1, values={"total": 1.0})
    assert not (tmp_path / "other.jsonl").exists()


def test_plot_draws_every_term(tmp_path):
    _write_log(tmp_path / "metrics.jsonl")
    panels = plot_training_curves(read_log(tmp_path / "metrics.jsonl"), out_path=tmp_path / "c.png")
    assert panels == ["total", "param", "lr", "contact_ratio"]
    assert (tmp_path / "c.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="nothing|no training"):
        plot_training_curves([], out_path=tmp_path / "d.png")


def test_plot_script(tmp_path):
    _write_log(tmp_path / "metrics.jsonl")
    script = ROOT / "scripts" / "plot_training.py"
    ok = subprocess.run(
        [sys.executable, str(script), str(tmp_path)], capture_output=True, text=True, timeout=60
    )
    assert ok.returncode == 0 and (tmp_path / "training.png").is_file()
    bad = subprocess.run(
        [sys.executable, str(script), str(tmp_path / "none")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "does not exist" in bad.stderr
