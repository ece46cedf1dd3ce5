"""End to end: build a tiny S2HGD dataset, train through scripts/train.py, resume, plot.

Slow (a dataset build and the real network on 2 cores): run with ``-m slow``.
"""

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest
from tiny_task import TINY_MODEL

from s2hgrasp.config import load_config
from s2hgrasp.data.builder import build_dataset
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.engine.checkpoint import read_checkpoint
from s2hgrasp.engine.logging import read_log
from s2hgrasp.hand import load_hand
from s2hgrasp.objects import make_object

ROOT = Path(__file__).resolve().parents[2]


def _data_fixtures():
    """The dataset tests' fabricated grasps (hands placed facing each bounding-box face)."""
    spec = importlib.util.spec_from_file_location(
        "data_fixtures_for_engine", ROOT / "tests" / "data" / "data_fixtures.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def built_root(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("engine_data")
    hand = load_hand("open")
    objects = [make_object("box", 0), make_object("can", 0)]
    fixtures = _data_fixtures()
    for obj in objects:
        fixtures.write_box_grasps(grasp_dir=base / "grasps", obj=obj, hand=hand)
    cfg = load_config(
        BuildConfig,
        None,
        [
            f"out={base / 'ds'}",
            f"grasps={base / 'grasps'}",
            "objects=procedural:box,can:0",
            "name=engine",
            "settle.poses=2",
            "cameras.per_ring=4",
            "cameras.width=320",
            "cameras.height=240",
            "cloud.object_points=200",
            "cloud.table_points=200",
            "cloud.full_points=128",
            "splits.view_test_fraction=0.5",
            "missing_grasps=drop",
        ],
    )
    build_dataset(config=cfg, objects=objects, hand=hand, progress=False)
    return base / "ds"


def _cli(script, *args):
    proc = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / script), *args],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


@pytest.mark.slow
def test_train_resume_and_plot(tmp_path, built_root):
    args = [
        "--config",
        str(ROOT / "configs" / "small_cpu.yaml"),
        *TINY_MODEL,
        f"data.root={built_root}",
        f"run.out_dir={tmp_path}",
        "run.name=e2e",
        "data.batch_size=4",
        "data.max_train_samples=null",
        "data.max_val_samples=4",
        "schedule.epochs=2",
        "run.val_every_epochs=1",
        "run.val_metric_scenes=3",
        "run.val_steps=2",
        "run.progress=false",
        "run.log_every_steps=1",
    ]
    _cli("train.py", *args, "schedule.max_steps=3")
    run = tmp_path / "e2e"
    first = read_checkpoint(run / "ckpt_last.pt")
    assert first.state.step == 3
    _cli("train.py", *args, "--resume")  # the same command again continues the run
    last = read_checkpoint(run / "ckpt_last.pt")
    assert last.state.epoch == 2 and last.state.step > 3
    records = read_log(run / "metrics.jsonl")
    val = [r for r in records if r["kind"] == "val"]
    assert val and {"contact_pct", "penetration_depth_cm", "loss/total"} <= set(val[-1])
    assert 0.0 <= val[-1]["contact_pct"] <= 100.0
    assert [r["step"] for r in records if r["kind"] == "train"] == list(
        range(1, last.state.step + 1)
    )
    _cli("plot_training.py", str(run))
    assert (run / "training.png").is_file()
