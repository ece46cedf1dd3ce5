"""The training loop on the tiny task: learning, schedule, files, validation, stages, errors."""

import dataclasses

import pytest
import torch
import yaml
from tiny_task import TinyDataset, TinyLosses, build_tiny, tiny_config

from s2hgrasp.engine.checkpoint import read_checkpoint
from s2hgrasp.engine.distributed import DistEnv
from s2hgrasp.engine.logging import read_log
from s2hgrasp.engine.train import evaluate_losses, fit, loss_terms


def test_fit_learns_and_writes_the_run_directory(tmp_path, tiny_train_set, tiny_val_set):
    cfg = tiny_config(tmp_path, "run", schedule={"epochs": 4, "milestones": (2, 3)})
    model = build_tiny(cfg)
    res = fit(cfg=cfg, model=model, train_set=tiny_train_set, val_set=tiny_val_set)
    assert res.state.epoch == 4 and res.state.step == 4 * 5 and res.state.samples_in_epoch == 0
    # The last validation equals an independent evaluation of the trained model's weight
    # average (run.ema_decay), which the checkpoint holds beside the raw weights.
    averaged = build_tiny(cfg)
    averaged.load_state_dict(read_checkpoint(res.last_checkpoint).ema["model"])
    averaged.eval()
    again = evaluate_losses(averaged, tiny_val_set, env=DistEnv(), batch_size=5)
    assert again == pytest.approx(res.metrics, rel=1e-5)
    names = sorted(p.name for p in res.run_dir.iterdir())
    assert names == [
        "ckpt_epoch0001.pt",
        "ckpt_epoch0002.pt",
        "ckpt_epoch0003.pt",
        "ckpt_epoch0004.pt",
        "ckpt_last.pt",
        "config.yaml",
        "metrics.jsonl",
    ]
    written = yaml.safe_load((res.run_dir / "config.yaml").read_text())
    assert written["schedule"]["milestones"] == [2, 3] and written["model"]["hidden"] == 16
    ck = read_checkpoint(res.last_checkpoint)
    assert ck.config == written  # the checkpoint holds the same resolved config
    records = read_log(res.run_dir / "metrics.jsonl")
    lrs = {r["epoch"]: r["lr"] for r in records if r["kind"] == "train"}
    # lr 1e-2, halved after epochs 2 and 3 (MultiStepLR stepped once per epoch).
    assert lrs == {0: 1e-2, 1: 1e-2, 2: 5e-3, 3: 2.5e-3}
    train_steps = [r["step"] for r in records if r["kind"] == "train"]
    assert train_steps == [1, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20]  # log_every_steps = 2
    assert [r["epoch"] for r in records if r["kind"] == "val"] == [1, 2, 3, 4]
    first = next(r for r in records if r["kind"] == "train")
    assert set(first) == {"kind", "epoch", "step", "total", "param", "category", "lr"}
    epoch_rec = [r for r in records if r["kind"] == "epoch"]
    assert len(epoch_rec) == 4 and all(r["samples_per_s"] > 0 for r in epoch_rec)
    assert epoch_rec[-1]["total"] < 0.7 * epoch_rec[0]["total"]  # it learns


def test_seeded_runs_repeat_and_seeds_differ(tmp_path, tiny_train_set):
    def run(name, seed):
        cfg = tiny_config(tmp_path, name, schedule={"max_steps": 4}, run={"seed": seed})
        return read_checkpoint(
            fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set).last_checkpoint
        ).model

    a, b, c = run("a", 0), run("b", 0), run("c", 1)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_stage_forward_trains_only_its_part(tmp_path, tiny_train_set):
    cfg = tiny_config(tmp_path, "gsp", schedule={"max_steps": 3})
    model = build_tiny(cfg)
    start = {k: v.clone() for k, v in model.state_dict().items()}
    fit(
        cfg=cfg,
        model=model,
        train_set=tiny_train_set,
        stage_forward=lambda m, batch: m.gsp_losses(batch),
    )
    changed = {k for k, v in model.state_dict().items() if not torch.equal(v, start[k])}
    assert changed == {"encoder.0.weight", "encoder.0.bias"}


def test_keep_every_and_step_checkpoints(tmp_path, tiny_train_set):
    cfg = tiny_config(
        tmp_path,
        "keep",
        schedule={"epochs": 4, "milestones": ()},
        run={"keep_every_epochs": 3, "ckpt_every_steps": 7, "val_every_epochs": 0},
    )
    res = fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    assert sorted(p.name for p in res.run_dir.glob("ckpt_*")) == [
        "ckpt_epoch0003.pt",
        "ckpt_epoch0004.pt",
        "ckpt_last.pt",
    ]  # every 3rd and the last
    assert read_checkpoint(res.run_dir / "ckpt_epoch0003.pt").state.step == 15


def test_a_fresh_run_starts_a_fresh_log(tmp_path, tiny_train_set):
    cfg = tiny_config(tmp_path, "fresh", schedule={"max_steps": 2})
    fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    res = fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    assert [r["step"] for r in read_log(res.run_dir / "metrics.jsonl")] == [1, 2]


def test_loss_terms_contract():
    t = torch.tensor(2.0)
    total, terms = loss_terms(TinyLosses(total=t, param=t, category=t, n_points=3))
    assert total.shape == () and set(terms) == {"total", "param", "category"}
    assert set(loss_terms({"total": t, "x": t})[1]) == {"total", "x"}
    with pytest.raises(TypeError, match="scalar tensor field 'total'"):
        loss_terms({"loss": t})
    with pytest.raises(TypeError, match="expected a losses dataclass"):
        loss_terms(t)


def test_errors_are_clear(tmp_path, tiny_train_set):
    cfg = tiny_config(tmp_path, "big", data={"batch_size": 64})
    with pytest.raises(ValueError, match="smaller than one batch of 64"):
        fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)

    class Exploding(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.w = torch.nn.Parameter(torch.ones(()))

        def forward(self, batch):
            return {"total": self.w * float("nan")}

    cfg = tiny_config(tmp_path, "nan")
    with pytest.raises(FloatingPointError, match="loss is nan at step 1"):
        fit(cfg=cfg, model=Exploding(), train_set=tiny_train_set)


def test_validation_does_not_disturb_training(tmp_path, tiny_train_set, tiny_val_set):
    """Validation draws random numbers under its own seed: training is the same without it."""

    def run(name, val_every):
        cfg = tiny_config(
            tmp_path, name, schedule={"max_steps": 12}, run={"val_every_epochs": val_every}
        )
        res = fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set, val_set=tiny_val_set)
        return read_checkpoint(res.last_checkpoint).model

    a, b = run("with_val", 1), run("no_val", 0)
    assert all(torch.equal(a[k], b[k]) for k in a)


def test_validation_every_steps(tmp_path, tiny_train_set, tiny_val_set):
    """run.val_every_steps adds validations mid-epoch (one per step at most) and leaves
    training unchanged; a run resumed from such a step does not validate it again."""
    # 40 samples / batch 8 = 5 steps per epoch; 3 epochs = 15 steps; validation every 3 steps
    # and at every epoch end, so step 15 (both) is validated once.
    run = {"val_every_epochs": 1, "val_every_steps": 3}
    cfg = tiny_config(tmp_path, "vsteps", run=run)
    res = fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set, val_set=tiny_val_set)
    records = read_log(res.run_dir / "metrics.jsonl")
    val_steps = [r["step"] for r in records if r["kind"] == "val"]
    assert val_steps == [3, 5, 6, 9, 10, 12, 15]
    # The last validation is of the final weights' average.
    averaged = build_tiny(cfg)
    averaged.load_state_dict(read_checkpoint(res.last_checkpoint).ema["model"])
    averaged.eval()
    again = evaluate_losses(averaged, tiny_val_set, env=DistEnv(), batch_size=16)
    assert again == pytest.approx(res.metrics, rel=1e-5)

    plain = tiny_config(tmp_path, "plain", run={"val_every_epochs": 0})
    ref = fit(cfg=plain, model=build_tiny(plain), train_set=tiny_train_set)
    a, b = read_checkpoint(res.last_checkpoint).model, read_checkpoint(ref.last_checkpoint).model
    assert all(torch.equal(a[k], b[k]) for k in a)

    # Stop at step 6 (validated mid-epoch), resume to the end: the same validations once each.
    part = tiny_config(tmp_path, "split", run=run, schedule={"max_steps": 6})
    first = fit(cfg=part, model=build_tiny(part), train_set=tiny_train_set, val_set=tiny_val_set)
    rest = tiny_config(tmp_path, "split", run=run)
    fit(cfg=rest, model=build_tiny(rest), train_set=tiny_train_set, val_set=tiny_val_set,
        resume=first.last_checkpoint)  # fmt: skip
    resumed = read_log(first.run_dir / "metrics.jsonl")
    assert [r["step"] for r in resumed if r["kind"] == "val"] == val_steps


def test_workers_give_the_same_run(tmp_path):
    data = TinyDataset(24, seed=3)
    base = tiny_config(tmp_path, "w0", schedule={"max_steps": 5})
    w2 = dataclasses.replace(
        base,
        data=dataclasses.replace(base.data, num_workers=2),
        run=dataclasses.replace(base.run, name="w2"),
    )
    a = read_checkpoint(fit(cfg=base, model=build_tiny(base), train_set=data).last_checkpoint)
    b = read_checkpoint(fit(cfg=w2, model=build_tiny(w2), train_set=data).last_checkpoint)
    assert all(torch.equal(a.model[k], b.model[k]) for k in a.model)


def test_extending_a_finished_run_follows_the_new_schedule(tmp_path, tiny_train_set):
    short = tiny_config(
        tmp_path, "ext", schedule={"epochs": 2, "milestones": ()}, run={"val_every_epochs": 0}
    )
    res = fit(cfg=short, model=build_tiny(short), train_set=tiny_train_set)
    longer = tiny_config(
        tmp_path, "ext", schedule={"epochs": 4, "milestones": (3,)}, run={"val_every_epochs": 0}
    )
    fit(cfg=longer, model=build_tiny(longer), train_set=tiny_train_set, resume=res.last_checkpoint)
    lrs = {
        r["epoch"]: r["lr"] for r in read_log(res.run_dir / "metrics.jsonl") if r["kind"] == "train"
    }
    assert lrs == {0: 1e-2, 1: 1e-2, 2: 1e-2, 3: 5e-3}
