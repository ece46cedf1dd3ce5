"""The engine driving the real S2HGrasp network: GSP pre-training, init_from, rebuild, resume.

A tiny network configuration and synthetic scenes (``make_synthetic_batch``) keep it quick.
"""

import dataclasses

import pytest
import torch
from tiny_task import TINY_MODEL
from torch.utils.data import Dataset

from s2hgrasp.config import load_config
from s2hgrasp.engine.checkpoint import load_checkpoint, load_matching_weights, read_checkpoint
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.engine.train import _gsp_pretrain_forward, fit, resolve_run
from s2hgrasp.models.s2hgrasp_net import build_model
from s2hgrasp.models.synthetic import make_synthetic_batch


class SyntheticScenes(Dataset):
    """Samples of one synthetic batch, as dicts of the fields the model reads."""

    def __init__(self, n: int) -> None:
        g = torch.Generator().manual_seed(0)
        self.batch = make_synthetic_batch(batch_size=n, num_points=256, num_full=128, generator=g)

    def __len__(self) -> int:
        return len(self.batch["points"])

    def __getitem__(self, i: int) -> dict:
        return {k: v[i] for k, v in self.batch.items()}


def _cfg(tmp_path, name, *extra):
    return load_config(
        TrainConfig,
        None,
        [
            *TINY_MODEL,
            f"run.out_dir={tmp_path}",
            f"run.name={name}",
            "run.progress=false",
            "run.val_every_epochs=0",
            "data.batch_size=4",
            "schedule.max_steps=2",
            *extra,
        ],
    )


def test_pretrain_then_full_then_rebuild(tmp_path):
    data = SyntheticScenes(8)
    pre = _cfg(tmp_path, "gsp", "stage=gsp_pretrain")
    model = build_model(pre.model)
    start = {k: v.clone() for k, v in model.state_dict().items()}
    res = fit(cfg=pre, model=model, train_set=data, stage_forward=_gsp_pretrain_forward)
    changed = {
        k.split(".")[0] for k, v in model.state_dict().items() if not torch.equal(v, start[k])
    }
    assert changed == {"encoder", "gsp"}  # pre-training touches only the encoder and GSP

    full = _cfg(tmp_path, "full", f"init_from={res.last_checkpoint}")
    net = build_model(full.model)
    names = load_matching_weights(
        net, read_checkpoint(full.init_from).model, prefixes=("encoder.", "gsp.")
    )
    assert names and all(torch.equal(net.state_dict()[k], model.state_dict()[k]) for k in names)
    res_full = fit(cfg=full, model=net, train_set=data)
    assert res_full.state.step == 2

    # The one loader rebuilds the network from the checkpoint alone and it samples grasps:
    # with the weight average by default, with the trained weights on request.
    raw = load_checkpoint(res_full.last_checkpoint, weights="raw")
    for k, v in net.state_dict().items():
        assert torch.equal(raw.model.state_dict()[k], v)
    loaded = load_checkpoint(res_full.last_checkpoint)
    assert loaded.cfg == dataclasses.replace(full)
    ema = read_checkpoint(res_full.last_checkpoint).ema
    assert ema is not None and ema["updates"] == 2
    for k, v in ema["model"].items():
        assert torch.equal(loaded.model.state_dict()[k], v)
    out = loaded.model.sample(data.batch["points"][:2], num_grasps=2, steps=2)
    assert out.hand.shape == (2, 2, 61) and torch.isfinite(out.hand).all()

    # Re-running the command: a new run refuses the directory, --resume picks up its checkpoint,
    # --resume PATH takes the checkpoint's config plus overrides.
    yaml_file = tmp_path / "full.yaml"
    yaml_file.write_text((res_full.run_dir / "config.yaml").read_text())
    with pytest.raises(ValueError, match="already holds a run"):
        resolve_run(config=yaml_file, resume=None)
    assert resolve_run(config=yaml_file, resume="auto")[1] == res_full.last_checkpoint
    cfg, ck = resolve_run(
        config=None, resume=res_full.last_checkpoint, overrides=("schedule.max_steps=3",)
    )
    assert ck == res_full.last_checkpoint and cfg.schedule.max_steps == 3
    assert cfg.model == full.model
