"""The weight average (run.ema_decay) and the warm-up + cosine schedule (run.lr_schedule):
closed-form values, exact resume, old checkpoints and configs, validation and export."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch
from tiny_task import TinyTrainConfig, build_tiny, tiny_config
from torch import nn

from s2hgrasp.config import config_to_dict
from s2hgrasp.engine.checkpoint import export_checkpoint, load_checkpoint, read_checkpoint
from s2hgrasp.engine.config import TrainConfig, config_from_dict
from s2hgrasp.engine.distributed import DistEnv, seed_everything
from s2hgrasp.engine.logging import read_log
from s2hgrasp.engine.train import (
    build_ema,
    evaluate_losses,
    fit,
    load_ema_state,
    warmup_cosine_factor,
)

# 40 samples / batch 8: 5 steps per epoch, 3 epochs (tiny_config).
STEPS_PER_EPOCH = 5


def test_warmup_cosine_factor_closed_form():
    f = [warmup_cosine_factor(s, warmup=4, total=12) for s in range(14)]
    assert f[:4] == pytest.approx([0.25, 0.5, 0.75, 1.0])
    assert f[4] == pytest.approx(1.0)
    assert f[8] == pytest.approx(0.5)  # half-way through the cosine part
    assert f[6] == pytest.approx(0.5 * (1 + math.cos(math.pi * 2 / 8)))
    assert f[12] == pytest.approx(0.0, abs=1e-12) and f[13] == pytest.approx(0.0, abs=1e-12)
    assert all(a >= b for a, b in zip(f[4:], f[5:], strict=False))  # decreasing after warm-up
    assert warmup_cosine_factor(0, warmup=0, total=10) == pytest.approx(1.0)


def test_ema_updates_follow_the_warmed_up_decay():
    torch.manual_seed(0)
    net = nn.Sequential(nn.Linear(3, 4), nn.BatchNorm1d(4))
    decay = 0.9
    ema = build_ema(net, decay)
    weights, means = [], []
    for _ in range(4):
        with torch.no_grad():
            for p in net.parameters():
                p.add_(torch.randn_like(p))
        net.train()(torch.randn(8, 3))  # moves the BatchNorm statistics
        ema.update_parameters(net)
        weights.append(net[0].weight.detach().clone())
        means.append(net[1].running_mean.clone())
    # Update 0 copies; update n >= 1 uses d_n = min(decay, (1 + n) / (10 + n)).
    exp_w, exp_m = weights[0], means[0]
    for n in range(1, 4):
        d = min(decay, (1 + n) / (10 + n))
        exp_w = d * exp_w + (1 - d) * weights[n]
        exp_m = d * exp_m + (1 - d) * means[n]
    torch.testing.assert_close(ema.module[0].weight, exp_w)
    torch.testing.assert_close(ema.module[1].running_mean, exp_m)
    assert int(ema.module[1].num_batches_tracked) == int(net[1].num_batches_tracked) == 4
    assert int(ema.n_averaged) == 4
    assert not any(p.requires_grad for p in ema.parameters())
    # The average moves, the model's own weights are untouched by it.
    assert not torch.equal(ema.module[0].weight, net[0].weight)
    # A state round trip is exact.
    other = build_ema(net, decay)
    load_ema_state(other, {"decay": decay, "updates": 4, "model": ema.module.state_dict()})
    assert int(other.n_averaged) == 4
    theirs = other.module.state_dict()
    for k, v in ema.module.state_dict().items():
        assert torch.equal(v, theirs[k]), k
    with pytest.raises(ValueError, match="ema_decay"):
        build_ema(net, 1.0)


def _cfg(tmp_path, name, *, max_steps, ema=0.99, schedule="warmup_cosine", **run):
    return tiny_config(
        tmp_path,
        name,
        schedule={"max_steps": max_steps},
        run={"ema_decay": ema, "lr_schedule": schedule, "warmup_steps": 4, **run},
    )


@pytest.mark.parametrize("split_step", [3, 5])
def test_resume_with_ema_and_cosine_equals_straight_run(
    tmp_path, tiny_train_set, tiny_val_set, split_step
):
    """Mid-epoch (3) and epoch-boundary (5, after validation) splits: raw weights, the
    average, the optimizer, the scheduler and the validation numbers all match bit for bit."""
    total = 12
    straight = _cfg(tmp_path, "straight", max_steps=total)
    res_a = fit(
        cfg=straight, model=build_tiny(straight), train_set=tiny_train_set, val_set=tiny_val_set
    )
    first = _cfg(tmp_path, "split", max_steps=split_step)
    fit(cfg=first, model=build_tiny(first), train_set=tiny_train_set, val_set=tiny_val_set)
    second = _cfg(tmp_path, "split", max_steps=total)
    model = build_tiny(second)
    with torch.no_grad():
        for p in model.parameters():
            p.normal_()
    res_c = fit(
        cfg=second,
        model=model,
        train_set=tiny_train_set,
        val_set=tiny_val_set,
        resume=tmp_path / "split" / "ckpt_last.pt",
    )
    a, c = read_checkpoint(res_a.last_checkpoint), read_checkpoint(res_c.last_checkpoint)
    assert c.state == a.state
    for k in a.model:
        assert torch.equal(a.model[k], c.model[k]), k
    assert a.ema is not None and c.ema is not None and c.ema["updates"] == total
    for k in a.ema["model"]:
        assert torch.equal(a.ema["model"][k], c.ema["model"][k]), k
    assert a.scheduler == c.scheduler
    assert a.optimizer["param_groups"] == c.optimizer["param_groups"]
    assert a.metrics == c.metrics and a.metrics

    # The learning rate logged after step s (from 1) is lr × the factor of step s (from 0):
    # the next step's; the cosine spans the 3 epochs (max_steps only stops the run).
    lr = straight.optim.lr
    span = straight.schedule.epochs * STEPS_PER_EPOCH
    logged = [r for r in read_log(res_a.run_dir / "metrics.jsonl") if r["kind"] == "train"]
    assert logged
    for r in logged:
        want = lr * warmup_cosine_factor(r["step"], warmup=4, total=span)
        assert r["lr"] == pytest.approx(want, rel=1e-12)


def test_validation_scores_the_average(tmp_path, tiny_train_set, tiny_val_set):
    cfg = _cfg(tmp_path, "val", max_steps=None, schedule="constant")
    cfg = dataclasses.replace(cfg, schedule=dataclasses.replace(cfg.schedule, epochs=1))
    res = fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set, val_set=tiny_val_set)
    ck = read_checkpoint(res.last_checkpoint)
    assert ck.ema["updates"] == STEPS_PER_EPOCH
    env = DistEnv()

    def losses_of(weights):
        net = build_tiny(cfg)
        net.load_state_dict(weights)
        seed_everything(cfg.run.seed + 1_000_000)
        return evaluate_losses(net, tiny_val_set, env=env, batch_size=cfg.data.val_batch_size)

    assert res.metrics == pytest.approx(losses_of(ck.ema["model"]), rel=1e-6)
    assert res.metrics["loss/total"] != pytest.approx(losses_of(ck.model)["loss/total"], rel=1e-6)


def test_a_checkpoint_without_an_average_resumes_with_one(tmp_path, tiny_train_set, capsys):
    """An old run (no EMA in its checkpoint): the average starts from its weights, with a note;
    training itself goes on exactly as without the average."""
    old = _cfg(tmp_path, "old", max_steps=3, ema=0.0, schedule="constant")
    fit(cfg=old, model=build_tiny(old), train_set=tiny_train_set)
    path = tmp_path / "old3.pt"
    payload = torch.load(tmp_path / "old" / "ckpt_last.pt", weights_only=True)
    del payload["ema"]  # the file format before the average existed
    torch.save(payload, path)
    w3 = read_checkpoint(path).model
    assert read_checkpoint(path).ema is None
    assert load_checkpoint(path, config_cls=TinyTrainConfig, build_model=build_tiny).model

    # One more step: the average is the resumed weights, then one warmed-up update.
    one = _cfg(tmp_path, "one", max_steps=4, ema=0.99, schedule="constant")
    capsys.readouterr()
    res = fit(cfg=one, model=build_tiny(one), train_set=tiny_train_set, resume=path)
    assert "holds no weight average" in capsys.readouterr().out
    ck = read_checkpoint(res.last_checkpoint)
    assert ck.ema["updates"] == 2
    d = min(0.99, 2 / 11)
    for k, w4 in ck.model.items():
        if w4.is_floating_point():
            torch.testing.assert_close(ck.ema["model"][k], d * w3[k] + (1 - d) * w4)

    # Two more steps: the raw weights are those of a run that never had an average.
    two = _cfg(tmp_path, "two", max_steps=5, ema=0.99, schedule="constant")
    res = fit(cfg=two, model=build_tiny(two), train_set=tiny_train_set, resume=path)
    plain = _cfg(tmp_path, "plain", max_steps=5, ema=0.0, schedule="constant")
    ref = fit(cfg=plain, model=build_tiny(plain), train_set=tiny_train_set)
    got, want = read_checkpoint(res.last_checkpoint), read_checkpoint(ref.last_checkpoint)
    assert got.ema["updates"] == 3 and want.ema is None
    for k in want.model:
        assert torch.equal(got.model[k], want.model[k]), k


def test_resuming_with_another_schedule_is_refused(tmp_path, tiny_train_set):
    cfg = _cfg(tmp_path, "sched", max_steps=2, schedule="constant")
    fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    other = _cfg(tmp_path, "sched", max_steps=4, schedule="warmup_cosine")
    with pytest.raises(ValueError, match="lr_schedule=constant"):
        fit(
            cfg=other,
            model=build_tiny(other),
            train_set=tiny_train_set,
            resume=tmp_path / "sched" / "ckpt_last.pt",
        )
    bad = _cfg(tmp_path, "bad", max_steps=2, ema=1.5)
    with pytest.raises(ValueError, match="ema_decay"):
        fit(cfg=bad, model=build_tiny(bad), train_set=tiny_train_set)


def test_a_saved_config_without_the_new_keys_still_loads():
    saved = config_to_dict(TrainConfig())
    for key in ("ema_decay", "lr_schedule", "warmup_steps"):
        del saved["run"][key]
    cfg = config_from_dict(TrainConfig, saved)
    assert (cfg.run.ema_decay, cfg.run.lr_schedule, cfg.run.warmup_steps) == (
        0.999,
        "constant",
        0,
    )


def test_export_ships_the_average_or_the_raw_weights(tmp_path, tiny_train_set):
    cfg = _cfg(tmp_path, "exp", max_steps=4)
    res = fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    ck = read_checkpoint(res.last_checkpoint)
    for which, expected in (("ema", ck.ema["model"]), ("raw", ck.model)):
        out = export_checkpoint(res.last_checkpoint, tmp_path / f"{which}.pt", weights=which)
        shipped = read_checkpoint(out)
        assert shipped.ema is None and shipped.optimizer is None
        for k, v in expected.items():
            assert torch.equal(shipped.model[k], v), k
    assert not all(torch.equal(ck.ema["model"][k], ck.model[k]) for k in ck.model)
    # Sampling / evaluation from the training checkpoint itself uses the average too.
    loaded = load_checkpoint(
        res.last_checkpoint, config_cls=TinyTrainConfig, build_model=build_tiny
    )
    for k, v in ck.ema["model"].items():
        assert torch.equal(loaded.model.state_dict()[k], v), k


def test_extending_a_cosine_run_follows_the_new_length(tmp_path, tiny_train_set):
    short = _cfg(tmp_path, "ext", max_steps=None)
    short = dataclasses.replace(short, schedule=dataclasses.replace(short.schedule, epochs=2))
    res = fit(cfg=short, model=build_tiny(short), train_set=tiny_train_set)
    assert read_checkpoint(res.last_checkpoint).optimizer["param_groups"][0]["lr"] == 0.0
    at_10 = read_checkpoint(res.last_checkpoint).model
    # The first resumed step (step 10 from 0) runs at the new schedule's lr, not the stored 0.
    one = dataclasses.replace(
        short, schedule=dataclasses.replace(short.schedule, epochs=3, max_steps=11)
    )
    res = fit(cfg=one, model=build_tiny(one), train_set=tiny_train_set, resume=res.last_checkpoint)
    at_11 = read_checkpoint(res.last_checkpoint).model
    assert not torch.equal(at_10["out_hand.weight"], at_11["out_hand.weight"])
    longer = dataclasses.replace(short, schedule=dataclasses.replace(short.schedule, epochs=3))
    res = fit(
        cfg=longer, model=build_tiny(longer), train_set=tiny_train_set, resume=res.last_checkpoint
    )
    lr = longer.optim.lr
    span = 3 * STEPS_PER_EPOCH
    logged = {r["step"]: r["lr"] for r in read_log(res.run_dir / "metrics.jsonl")}
    for step in (12, 14):  # logged after steps 12 and 14: the lr of steps 12 and 14 (from 0)
        assert logged[step] == pytest.approx(lr * warmup_cosine_factor(step, warmup=4, total=span))


def test_export_script_flag(tmp_path, tiny_train_set):
    import importlib.util
    from pathlib import Path

    script = Path(__file__).parents[2] / "scripts" / "export_checkpoint.py"
    spec = importlib.util.spec_from_file_location("export_checkpoint_script", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    cfg = _cfg(tmp_path, "cli", max_steps=3)
    res = fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    ck = read_checkpoint(res.last_checkpoint)
    assert module.main([str(res.last_checkpoint), str(tmp_path / "a.pt")]) == 0
    assert module.main([str(res.last_checkpoint), str(tmp_path / "b.pt"), "--raw-weights"]) == 0
    a, b = read_checkpoint(tmp_path / "a.pt"), read_checkpoint(tmp_path / "b.pt")
    assert all(torch.equal(a.model[k], v) for k, v in ck.ema["model"].items())
    assert all(torch.equal(b.model[k], v) for k, v in ck.model.items())
