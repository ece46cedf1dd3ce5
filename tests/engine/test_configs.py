"""The shipped training configs, strict config errors, and scripts/train.py's argument rules."""

import subprocess
import sys
from pathlib import Path

import pytest

from s2hgrasp.config import ConfigError, load_config
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.engine.train import resolve_run
from s2hgrasp.models.losses import LossWeights

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "configs"


def test_paper_configs_hold_the_papers_settings():
    view = load_config(TrainConfig, CONFIGS / "s2hgrasp_view.yaml")
    obj = load_config(TrainConfig, CONFIGS / "s2hgrasp_object.yaml")
    for cfg in (view, obj):
        assert cfg.optim.name == "adam" and cfg.optim.lr == 1e-4
        assert cfg.schedule.epochs == 200 and cfg.schedule.milestones == (100, 160, 180)
        assert cfg.schedule.gamma == 0.5 and cfg.data.batch_size == 60
        assert cfg.run.device == "auto" and cfg.stage == "full"
    assert view.data.split == "view" and obj.data.split == "object"
    assert view.model.loss == LossWeights()  # λ of View-S2HGD are the model's defaults
    w = obj.model.loss
    assert (w.penetration, w.param) == (20.0, 250.0)
    assert (w.gsp, w.gcp, w.vertex, w.cmap, w.plane) == (5.0, 2.0, 15.0, 300.0, 1.0)
    assert view.init_from == Path("runs/gsp_view/ckpt_last.pt")
    assert obj.init_from == Path("runs/gsp_object/ckpt_last.pt")


def test_small_cpu_config_loads():
    cfg = load_config(TrainConfig, CONFIGS / "small_cpu.yaml")
    assert cfg.data.root == Path("data/built/small_table") and cfg.init_from is None
    assert cfg.run.device == "cpu" and cfg.model.denoiser.dim < 256


@pytest.mark.parametrize(
    "override, message",
    [
        ("optim.lrr=1", "unknown config key optim.lrr"),
        ("model.encoder.sa1_sample=3", "unknown config key model.encoder.sa1_sample"),
        ("stage=pretrain", "stage: 'pretrain' is not one of"),
        ("data.batch_size=big", "data.batch_size: expected an integer"),
    ],
)
def test_config_errors_name_the_key(override, message):
    with pytest.raises(ConfigError, match=message):
        load_config(TrainConfig, CONFIGS / "small_cpu.yaml", [override])


def _train_cli(*args):
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "train.py"), *args],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=ROOT,
    )


def test_cli_fails_with_one_line(tmp_path):
    bad = _train_cli("--config", str(CONFIGS / "small_cpu.yaml"), "optim.lrr=1")
    assert bad.returncode == 2
    assert bad.stderr.count("\n") == 1 and "unknown config key optim.lrr" in bad.stderr
    missing = _train_cli(
        "--config",
        str(CONFIGS / "small_cpu.yaml"),
        "data.root=/nonexistent",
        f"run.out_dir={tmp_path}",  # not runs/, which may hold a small_cpu run
    )
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1
    assert "not a built dataset" in missing.stderr


def test_resolve_run_rules(tmp_path):
    cfg_file = tmp_path / "c.yaml"
    cfg_file.write_text(f"run:\n  out_dir: {tmp_path}\n  name: r\n")
    cfg, ckpt = resolve_run(config=cfg_file, resume=None)
    assert ckpt is None and cfg.run.name == "r"
    assert resolve_run(config=cfg_file, resume="auto")[1] is None  # nothing to resume yet
    with pytest.raises(ValueError, match="--config is required"):
        resolve_run(config=None, resume=None)
    with pytest.raises(ValueError, match="not both"):
        resolve_run(config=cfg_file, resume=tmp_path / "x.pt")
    with pytest.raises(FileNotFoundError, match="does not exist"):
        resolve_run(config=None, resume=tmp_path / "x.pt")
