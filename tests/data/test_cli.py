"""The command-line tools end to end on the tiny config: build, pictures, bench; bad input."""

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from data_fixtures import hand_model_name, write_box_grasps
from PIL import Image

from s2hgrasp.config import load_config
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.objects import iter_objects

REPO = Path(__file__).parents[2]


def _run(*args):
    return subprocess.run(
        [sys.executable, *args], cwd=REPO, capture_output=True, text=True, timeout=300
    )


@pytest.fixture(scope="module")
def tiny_grasps(tmp_path_factory, hand, hand_spec):
    cfg = load_config(BuildConfig, REPO / "configs/data/tiny.yaml")
    folder = tmp_path_factory.mktemp("tiny_grasps")
    for obj in iter_objects(cfg.objects):
        write_box_grasps(
            grasp_dir=folder, obj=obj, hand=hand, hand_model=hand_model_name(hand_spec)
        )
    return folder


def test_tiny_config_builds_in_under_a_minute_and_renders(tmp_path, tiny_grasps, hand_spec):
    out = tmp_path / "tiny"
    start = time.perf_counter()
    r = _run(
        "scripts/build_dataset.py", "--config", "configs/data/tiny.yaml", "--no-progress",
        f"out={out}", f"grasps={tiny_grasps}", f"hand={hand_spec}",
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert time.perf_counter() - start < 60
    assert "views/s" in r.stdout and "dataset tiny" in r.stdout
    card = json.loads((out / "card.json").read_text())
    assert card["objects"] == 4 and card["samples"] > 0
    assert card["splits"]["object_s2hgd"]["test_objects"] == 2
    pics = tmp_path / "pics"
    r = _run("scripts/render_samples.py", "--root", str(out), "--out", str(pics), "--count", "2")
    assert r.returncode == 0, r.stderr
    pngs = sorted(pics.glob("*.png"))
    assert len(pngs) == 2
    with Image.open(pngs[0]) as im:
        assert im.size[0] > 500 and im.size[1] > 300
        assert len(im.getcolors(maxcolors=1 << 20) or range(1000)) > 50  # not a blank image


@pytest.mark.parametrize(
    "args, message",
    [
        (["--config", "configs/data/missing.yaml"], "does not exist"),
        (["--config", "configs/data/tiny.yaml", "cloud.object_pts=3"], "unknown config key"),
        (["--config", "configs/data/tiny.yaml", "--shard", "2/2"], "shards are numbered from 0"),
        (["--config", "configs/data/tiny.yaml", "settle.poses=0"], "settle.poses"),
        (
            ["--config", "configs/data/medium_cams.yaml", "cameras.distance_range=[0.9,0.3]"],
            "cameras.distance_range",
        ),
        (
            ["--config", "configs/data/medium_cams.yaml", "cameras.elevation_range_deg=[10,95]"],
            "cameras.elevation_range_deg",
        ),
    ],
)
def test_build_cli_bad_input_is_one_line(args, message, tmp_path):
    r = _run("scripts/build_dataset.py", *args, f"out={tmp_path / 'x'}")
    assert r.returncode != 0
    err = [line for line in r.stderr.splitlines() if line.strip()]
    assert len(err) == 1 and message in err[0] and "Traceback" not in r.stderr


def test_bench_script_runs_on_a_small_synthetic_dataset():
    r = _run("scripts/bench_dataset.py", "--samples", "300", "--workers", "0")
    assert r.returncode == 0, r.stderr
    assert "samples/s" in r.stdout
