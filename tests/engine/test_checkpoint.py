"""Checkpoints: round trip, atomic writes, RNG states, rebuild from the file alone, exact resume."""

import random

import numpy as np
import pytest
import torch
from tiny_task import TinyTrainConfig, build_tiny, tiny_config

from s2hgrasp.config import ConfigError
from s2hgrasp.engine.checkpoint import (
    TrainState,
    capture_rng,
    export_checkpoint,
    load_checkpoint,
    load_matching_weights,
    read_checkpoint,
    restore_rng,
    save_checkpoint,
)
from s2hgrasp.engine.train import build_optimizer, build_scheduler, fit


def _draws() -> tuple:
    return (
        random.random(),
        float(np.random.rand()),
        float(np.random.randn()),
        float(torch.rand(())),
    )


def test_rng_capture_restore_replays_the_same_draws():
    np.random.randn()  # leave a cached gaussian in numpy's state
    saved = capture_rng()
    first = [_draws() for _ in range(3)]
    restore_rng(saved)
    assert [_draws() for _ in range(3)] == first


def test_round_trip_holds_everything(tmp_path):
    cfg = tiny_config(tmp_path, model={"hidden": 12})
    model = build_tiny(cfg)
    opt = build_optimizer(cfg.optim, model.parameters())
    sched = build_scheduler(cfg.schedule, opt)
    model(  # one step so that the optimizer has state
        {
            "points": torch.randn(2, 5, 3),
            "hand": torch.randn(2, 61),
            "category": torch.tensor([0, 1]),
        }
    ).total.backward()
    opt.step()
    sched.step()
    state = TrainState(epoch=2, step=17, samples_in_epoch=8)
    path = tmp_path / "c.pt"
    save_checkpoint(
        path,
        config=cfg,
        model=model,
        state=state,
        optimizer=opt,
        scheduler=sched,
        rng=[capture_rng()],
        metrics={"loss/total": 0.5},
    )
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]  # no temporary file left
    ck = read_checkpoint(path)
    assert ck.state == state
    assert ck.metrics == {"loss/total": 0.5}
    assert ck.config["model"]["hidden"] == 12
    assert ck.scheduler["last_epoch"] == 1
    for k, v in model.state_dict().items():
        assert torch.equal(ck.model[k], v)
    opt2 = build_optimizer(cfg.optim, model.parameters())
    opt2.load_state_dict(ck.optimizer)
    s1, s2 = opt.state_dict()["state"], opt2.state_dict()["state"]
    assert all(torch.equal(s1[i]["exp_avg"], s2[i]["exp_avg"]) for i in s1)

    # The model is rebuilt from the file alone, with the stored config (hidden = 12).
    loaded = load_checkpoint(path, config_cls=TinyTrainConfig, build_model=build_tiny)
    assert isinstance(loaded.cfg, TinyTrainConfig) and loaded.cfg.model.hidden == 12
    assert not loaded.model.training
    for k, v in model.state_dict().items():
        assert torch.equal(loaded.model.state_dict()[k], v)
    with pytest.raises(ConfigError, match="unknown config key model.hiden"):
        load_checkpoint(
            path, config_cls=TinyTrainConfig, build_model=build_tiny, overrides=("model.hiden=3",)
        )


def test_failed_save_keeps_the_previous_file(tmp_path):
    cfg = tiny_config(tmp_path)
    model = build_tiny(cfg)
    path = tmp_path / "c.pt"
    save_checkpoint(path, config=cfg, model=model, state=TrainState(step=1))
    with pytest.raises(TypeError):
        save_checkpoint(
            path, config=cfg, model=model, state=TrainState(step=2), metrics={"bad": object()}
        )
    assert read_checkpoint(path).state.step == 1
    assert [p.name for p in tmp_path.iterdir()] == ["c.pt"]


def test_foreign_and_missing_files_fail_clearly(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        read_checkpoint(tmp_path / "none.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not an s2hgrasp checkpoint"):
        read_checkpoint(tmp_path / "other.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="cannot be read"):
        read_checkpoint(tmp_path / "junk.pt")


def test_load_matching_weights_copies_a_prefix_and_rejects_mismatches(tmp_path):
    cfg = tiny_config(tmp_path)
    src, dst = build_tiny(cfg), build_tiny(cfg)
    with torch.no_grad():
        for p in src.parameters():
            p.add_(1.0)
    names = load_matching_weights(dst, src.state_dict(), prefixes=("encoder.",))
    assert names == ["encoder.0.weight", "encoder.0.bias"]
    assert torch.equal(dst.encoder[0].weight, src.encoder[0].weight)
    assert not torch.equal(dst.out_hand.weight, src.out_hand.weight)
    with pytest.raises(ValueError, match="no weights under prefixes"):
        load_matching_weights(dst, src.state_dict(), prefixes=("gsp.",))
    bad = {"encoder.0.weight": torch.zeros(3, 3)}
    with pytest.raises(ValueError, match="has shape"):
        load_matching_weights(dst, bad)


def _params(path) -> dict:
    return read_checkpoint(path).model


@pytest.mark.parametrize("split_step", [3, 5, 10])
def test_resume_equals_straight_run(tmp_path, tiny_train_set, tiny_val_set, split_step):
    """N steps straight == N/2 steps, checkpoint, resume, N/2 more: bit for bit on the CPU.

    40 samples / batch 8 = 5 batches per epoch; splits at 3 (mid-epoch), 5 (epoch boundary,
    after validation) and 10 cover both kinds of checkpoint; the run crosses the LR milestones.
    """
    total = 13
    straight = tiny_config(tmp_path, "straight", schedule={"max_steps": total})
    res_a = fit(
        cfg=straight, model=build_tiny(straight), train_set=tiny_train_set, val_set=tiny_val_set
    )
    assert res_a.state.step == total and res_a.state.epoch == 2

    first = tiny_config(tmp_path, "split", schedule={"max_steps": split_step})
    res_b = fit(cfg=first, model=build_tiny(first), train_set=tiny_train_set, val_set=tiny_val_set)
    assert res_b.state.step == split_step
    assert res_b.state.samples_in_epoch == (split_step % 5) * 8
    # "Kill" here, and garble the model so that only the checkpoint can restore it.
    torch.manual_seed(999)
    np.random.seed(999)
    second = tiny_config(tmp_path, "split", schedule={"max_steps": total})
    model = build_tiny(second)
    with torch.no_grad():
        for p in model.parameters():
            p.normal_()
    res_c = fit(
        cfg=second,
        model=model,
        train_set=tiny_train_set,
        val_set=tiny_val_set,
        resume=res_b.last_checkpoint,
    )
    assert res_c.state == res_a.state
    a, c = _params(res_a.last_checkpoint), _params(res_c.last_checkpoint)
    for k in a:
        assert torch.equal(a[k], c[k]), k
    oa, oc = read_checkpoint(res_a.last_checkpoint), read_checkpoint(res_c.last_checkpoint)
    assert oa.scheduler == oc.scheduler
    assert oa.metrics == oc.metrics  # same validation numbers too

    # The resumed run's log reads like the straight one's (the killed run's tail dropped).
    from s2hgrasp.engine.logging import read_log

    log_a = read_log(res_a.run_dir / "metrics.jsonl")
    log_c = read_log(res_c.run_dir / "metrics.jsonl")
    strip = [{k: v for k, v in r.items() if k not in ("time_s", "samples_per_s")} for r in log_a]
    assert strip == [
        {k: v for k, v in r.items() if k not in ("time_s", "samples_per_s")} for r in log_c
    ]


def test_export_keeps_the_model_and_drops_training_state(tmp_path):
    cfg = tiny_config(tmp_path, model={"hidden": 12})
    model = build_tiny(cfg)
    opt = build_optimizer(cfg.optim, model.parameters())
    model(
        {
            "points": torch.randn(2, 5, 3),
            "hand": torch.randn(2, 61),
            "category": torch.tensor([0, 1]),
        }
    ).total.backward()
    opt.step()
    full = tmp_path / "full.pt"
    save_checkpoint(
        full,
        config=cfg,
        model=model,
        state=TrainState(epoch=3),
        optimizer=opt,
        rng=[capture_rng()],
        metrics={"contact_pct": 91.0},
    )
    small = export_checkpoint(full, tmp_path / "ship.pt")
    ck = read_checkpoint(small)
    assert ck.optimizer is None and ck.rng == [] and ck.state.epoch == 3
    assert ck.metrics == {"contact_pct": 91.0}
    assert small.stat().st_size < full.stat().st_size
    loaded = load_checkpoint(small, config_cls=TinyTrainConfig, build_model=build_tiny)
    for k, v in model.state_dict().items():
        assert torch.equal(loaded.model.state_dict()[k], v)
    half = load_checkpoint(
        export_checkpoint(full, tmp_path / "h.pt", half=True),
        config_cls=TinyTrainConfig,
        build_model=build_tiny,
    )
    for k, v in model.state_dict().items():
        assert torch.allclose(half.model.state_dict()[k], v, rtol=1e-3, atol=1e-4)
