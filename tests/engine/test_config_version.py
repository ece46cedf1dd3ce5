"""λ_pe weighs L_penetr in cm² (config_version 2); configs saved before (version 1, λ_pe per m²)
load with the same effective weight, through every path that reads a saved config."""

import dataclasses
import re
from pathlib import Path

import pytest
import torch
import yaml

from s2hgrasp.config import ConfigError, config_to_dict, load_config
from s2hgrasp.engine.checkpoint import (
    TrainState,
    check_resumable,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from s2hgrasp.engine.config import CONFIG_VERSION, TrainConfig, config_from_dict
from s2hgrasp.models.baselines import build_from_config
from s2hgrasp.models.losses import penetration_loss
from s2hgrasp.models.synthetic import tiny_model_config

CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _version_1(cfg: TrainConfig, *, model_pe: float, gc_pe: float) -> dict:
    """``cfg`` as a config saved before config_version: λ_pe per m² in both sections."""
    data = config_to_dict(cfg)
    del data["config_version"]
    data["model"]["loss"]["penetration"] = model_pe
    data["baseline"]["graspcvae"]["loss"]["penetration"] = gc_pe
    return data


def test_penetration_loss_is_in_square_centimetres():
    """One object point 5 mm inside a one-vertex 'hand' (normal away from it): 0.25 cm²."""
    v = torch.tensor([[[0.0, 0.0, 0.0]]], dtype=torch.float64)
    n = torch.tensor([[[0.0, 0.0, 1.0]]], dtype=torch.float64)
    p = torch.tensor([[[0.0, 0.0, -0.005]]], dtype=torch.float64)
    mask = torch.ones(1, 1, dtype=torch.bool)
    loss = penetration_loss(
        hand_vertices=v, hand_normals=n, object_points=p, object_mask=mask, max_dist=0.02
    )
    assert float(loss) == pytest.approx(0.25, rel=1e-9)


def test_shipped_configs_state_the_papers_weights_in_version_2():
    """Every config states the paper's λ_pe (15, or 20 for GC), but one whose name says
    ``_peNN`` for its model: that one states NN for it."""
    for path in [*CONFIGS.glob("*.yaml"), *CONFIGS.glob("small/*.yaml")]:
        cfg = load_config(TrainConfig, path)
        assert cfg.config_version == CONFIG_VERSION, path.name
        model, gc = cfg.model.loss.penetration, cfg.baseline.graspcvae.loss.penetration
        named = re.search(r"_pe(\d+)", path.stem)
        if named:
            assert model == float(named[1]), (path.name, model)
            assert gc in {15.0, 20.0}, (path.name, gc)
        else:
            assert {model, gc} <= {15.0, 20.0}, (path.name, (model, gc))
    # Each small config trains into its own run folder.
    names = [load_config(TrainConfig, path).run.name for path in CONFIGS.glob("small/*.yaml")]
    assert len(set(names)) == len(names), sorted(names)


@pytest.mark.parametrize(
    ("arch", "model_pe", "gc_pe", "expect"),
    [
        ("s2hgrasp", 1.5e5, 15.0, (15.0, 15.0)),  # runs/small_cpu: GC's default, unused, stays
        ("graspcvae", 2.0e5, 2.0e5, (20.0, 20.0)),  # runs/small_gc_object
        ("pcn_dg", 2.0e5, 15.0, (20.0, 15.0)),
        ("pcn", 1.5e5, 15.0, (15.0, 15.0)),  # trains no hand loss
        ("s2hgrasp", 15.0, 15.0, (0.0015, 15.0)),  # the ineffective paper weight stays so
    ],
)
def test_version_1_keeps_the_effective_weight_of_the_trained_arch(arch, model_pe, gc_pe, expect):
    old = _version_1(TrainConfig(arch=arch), model_pe=model_pe, gc_pe=gc_pe)
    cfg = config_from_dict(TrainConfig, old)
    assert cfg.config_version == CONFIG_VERSION
    assert (cfg.model.loss.penetration, cfg.baseline.graspcvae.loss.penetration) == expect
    trained = {"graspcvae": gc_pe, "pcn": None}.get(arch, model_pe)
    if trained is not None:  # the same λ × L_penetr: old λ per m² = new λ per cm² × 10⁴
        new = expect[1] if arch == "graspcvae" else expect[0]
        assert new * 1e4 == pytest.approx(trained)
    assert old["model"]["loss"]["penetration"] == model_pe  # the input is not modified
    # An override applies to the current version, after the upgrade.
    again = config_from_dict(TrainConfig, old, ("model.loss.penetration=30",))
    assert again.model.loss.penetration == 30.0


def test_saved_run_config_yaml_reads_as_version_2(tmp_path):
    old = _version_1(load_config(TrainConfig, CONFIGS / "small_cpu.yaml"), model_pe=1.5e5,
                     gc_pe=15.0)  # fmt: skip
    path = tmp_path / "config.yaml"
    path.write_text(yaml.safe_dump(old))
    cfg = load_config(TrainConfig, path)
    assert cfg == load_config(TrainConfig, CONFIGS / "small_cpu.yaml")


def test_version_1_checkpoint_loads_and_resumes_with_the_new_config(tmp_path):
    cfg = TrainConfig(model=tiny_model_config(denoiser_layers=1))
    torch.manual_seed(0)
    model = build_from_config(cfg)
    path = tmp_path / "old.pt"
    old = _version_1(cfg, model_pe=1.5e5, gc_pe=15.0)
    optimizer = torch.optim.Adam(model.parameters())
    scheduler = torch.optim.lr_scheduler.StepLR(optimizer, step_size=1)
    save_checkpoint(path, config=old, model=model, state=TrainState(), optimizer=optimizer,
                    scheduler=scheduler)  # fmt: skip
    loaded = load_checkpoint(path)
    assert loaded.cfg.model.loss.penetration == 15.0 and loaded.cfg == cfg
    check_resumable(read_checkpoint(path), path=path, config=cfg)  # no model-config change
    changed = dataclasses.replace(cfg, model=dataclasses.replace(cfg.model))
    changed.model.loss.penetration = 1.5e5  # the old number in the new unit is a change
    with pytest.raises(ValueError, match="model.loss.penetration 15.0 != 150000.0"):
        check_resumable(read_checkpoint(path), path=path, config=changed)


def test_a_newer_or_malformed_version_is_refused():
    data = config_to_dict(TrainConfig())
    for bad, message in ((CONFIG_VERSION + 1, "reads versions 1 to"), ("2", "an integer")):
        data["config_version"] = bad
        with pytest.raises(ConfigError, match=message):
            config_from_dict(TrainConfig, data)


def test_version_1_names_the_quick_validation_steps_val_ddim_steps():
    from s2hgrasp.engine.config import upgrade_train_config

    old = {"arch": "s2hgrasp", "run": {"val_ddim_steps": 7, "seed": 1}}
    new = upgrade_train_config(old)
    assert new["run"] == {"val_steps": 7, "seed": 1}
    assert old["run"] == {"val_ddim_steps": 7, "seed": 1}  # the input is left as it was


def test_medium_configs_load_weigh_their_losses_as_their_names_say_and_train_into_their_own_runs():
    paths = sorted(CONFIGS.glob("medium/*.yaml"))
    assert paths
    for path in paths:
        cfg = load_config(TrainConfig, path)
        assert cfg.config_version == CONFIG_VERSION, path.name
        assert str(cfg.data.root).startswith("data/built/medium_"), (path.name, cfg.data.root)
        named = re.search(r"_pe(\d+)", path.stem)
        want = float(named[1]) if named else (20.0 if "object" in path.stem else 15.0)
        weight = cfg.baseline.graspcvae.loss.penetration
        weight = weight if cfg.arch == "graspcvae" else cfg.model.loss.penetration
        assert weight == want, (path.name, weight)
        if "cmap" in path.stem:
            assert cfg.model.loss.cmap == float(re.search(r"cmap(\d+)", path.stem)[1]), path.name
    # Each trains into its own run folder: none resumes from or overwrites another's checkpoints.
    names = [load_config(TrainConfig, path).run.name for path in paths]
    assert len(set(names)) == len(names), sorted(names)
