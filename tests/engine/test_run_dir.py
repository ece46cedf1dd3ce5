"""The run directory: one training at a time (lock), no leftovers of a killed checkpoint write,
a log without repeated lines after a resume, and clear refusals of checkpoints that cannot be
resumed (model-only exports, a different model config)."""

import importlib.util
import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tiny_task import build_tiny, tiny_config

from s2hgrasp.engine.checkpoint import (
    LOCK_NAME,
    RunDirInUse,
    TrainState,
    acquire_run_lock,
    export_checkpoint,
    release_run_lock,
    remove_stale_temp_files,
    run_dir_lock,
    save_checkpoint,
)
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.engine.logging import read_log
from s2hgrasp.engine.train import build_optimizer, build_scheduler, fit, resolve_run

ROOT = Path(__file__).resolve().parents[2]
# The module (``s2hgrasp.engine.train`` the attribute is the function of that name).
train_mod = importlib.import_module("s2hgrasp.engine.train")


def _train_main():
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "scripts" / "train.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.main


def _dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def test_lock_held_by_a_live_process_refuses_a_second_run(tmp_path):
    run = tmp_path / "x"
    lock = acquire_run_lock(run)
    held = json.loads((run / LOCK_NAME).read_text())
    assert held["pid"] == os.getpid() and held["host"] == socket.gethostname()
    with pytest.raises(RunDirInUse, match=rf"run directory {run} is in use by pid {os.getpid()} "):
        acquire_run_lock(run)
    release_run_lock(lock)
    assert not (run / LOCK_NAME).exists()
    acquire_run_lock(run)  # free again


def test_a_dead_holders_lock_is_taken_over(tmp_path, capsys):
    run = tmp_path / "x"
    run.mkdir()
    pid = _dead_pid()
    stale = {"pid": pid, "host": socket.gethostname(), "started": "then", "token": "t"}
    (run / LOCK_NAME).write_text(json.dumps(stale))
    with run_dir_lock(run) as lock:
        assert lock.pid == os.getpid()
        assert json.loads((run / LOCK_NAME).read_text())["pid"] == os.getpid()
    assert f"pid {pid}" in capsys.readouterr().err
    assert not (run / LOCK_NAME).exists()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_reused_pid_does_not_keep_a_stale_lock(tmp_path):
    """The holder died and its pid now names another (here: this) process, started later."""
    run = tmp_path / "x"
    run.mkdir()
    held = {"pid": os.getpid(), "host": socket.gethostname(), "started": "s", "pid_start": 1}
    (run / LOCK_NAME).write_text(json.dumps(held))
    lock = acquire_run_lock(run)
    assert json.loads((run / LOCK_NAME).read_text())["token"] == lock.token


def test_a_lock_of_another_host_is_never_taken_over(tmp_path):
    run = tmp_path / "x"
    run.mkdir()
    other = {"pid": _dead_pid(), "host": "elsewhere-" + socket.gethostname(), "started": "s"}
    (run / LOCK_NAME).write_text(json.dumps(other))
    with pytest.raises(RunDirInUse, match="on host elsewhere-"):
        acquire_run_lock(run)


def test_lock_is_released_when_the_run_fails(tmp_path):
    run = tmp_path / "x"
    with pytest.raises(KeyError):
        with run_dir_lock(run):
            raise KeyError("boom")
    assert not (run / LOCK_NAME).exists()


def test_fit_refuses_a_locked_run_directory_and_releases_its_own(tmp_path, tiny_train_set):
    cfg = tiny_config(tmp_path, schedule={"max_steps": 2})
    run = tmp_path / cfg.run.name
    lock = acquire_run_lock(run)
    with pytest.raises(RunDirInUse, match="is in use by pid"):
        fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    assert not (run / "ckpt_last.pt").exists() and not (run / "metrics.jsonl").exists()
    release_run_lock(lock)
    fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set)
    assert (run / "ckpt_last.pt").is_file() and not (run / LOCK_NAME).exists()


def test_stale_temp_files_are_removed_and_nothing_else(tmp_path):
    run = tmp_path / "x"
    run.mkdir()
    stale = [".ckpt_last.k3j_x9ab.tmp.pt", ".ckpt_epoch0004.a1b2c3d4.tmp.pt", ".config.zz.tmp.yaml"]
    keep = ["ckpt_last.pt", ".ckpt_last.tmp.pt", "notes.k3j.tmp.pt", ".mine.k3j_x9ab.tmp.pt"]
    for name in stale + keep:
        (run / name).write_bytes(b"")
    removed = remove_stale_temp_files(run)
    assert sorted(p.name for p in removed) == sorted(stale)
    assert sorted(p.name for p in run.iterdir()) == sorted(keep)


def _strip(records):
    return [{k: v for k, v in r.items() if k not in ("time_s", "samples_per_s")} for r in records]


# The resumed epoch has no batch left, so its scheduler steps before any optimizer step.
@pytest.mark.filterwarnings("ignore:Detected call of `lr_scheduler.step\\(\\)` before")
def test_resume_after_a_kill_during_the_epoch_end_logs_each_line_once(
    tmp_path, tiny_train_set, tiny_val_set, monkeypatch
):
    """A step checkpoint at the last step of epoch 1, then the epoch and val lines, then a kill
    while writing the end-of-epoch checkpoint (a 0-byte temp file left): the resumed run must
    remove the temp file and its log must equal an uninterrupted run's."""
    sections = {"schedule": {"epochs": 2}, "run": {"ckpt_every_steps": 5}}
    straight = tiny_config(tmp_path, "straight", **sections)
    fit(cfg=straight, model=build_tiny(straight), train_set=tiny_train_set, val_set=tiny_val_set)

    cfg = tiny_config(tmp_path, "killed", **sections)
    run = tmp_path / "killed"
    side = tmp_path / "step5.pt"
    real_save = train_mod.save_checkpoint

    def save_and_keep(path, **kw):
        real_save(path, **kw)
        if kw["state"].step == 5 and kw["state"].epoch == 0:  # before epoch 1's end lines
            shutil.copy(path, side)

    monkeypatch.setattr(train_mod, "save_checkpoint", save_and_keep)
    fit(cfg=cfg, model=build_tiny(cfg), train_set=tiny_train_set, val_set=tiny_val_set)
    monkeypatch.setattr(train_mod, "save_checkpoint", real_save)
    # The "kill": the last checkpoint on disk is the step-5 one, a torn write lies beside it.
    shutil.copy(side, run / "ckpt_last.pt")
    (run / ".ckpt_last.q7w_e2rt.tmp.pt").write_bytes(b"")
    lines = read_log(run / "metrics.jsonl")
    assert [r["epoch"] for r in lines if r["kind"] == "epoch"] == [1, 2]

    fit(
        cfg=cfg,
        model=build_tiny(cfg),
        train_set=tiny_train_set,
        val_set=tiny_val_set,
        resume=run / "ckpt_last.pt",
    )
    assert not (run / ".ckpt_last.q7w_e2rt.tmp.pt").exists()
    got = _strip(read_log(run / "metrics.jsonl"))
    assert [r["epoch"] for r in got if r["kind"] == "epoch"] == [1, 2]
    assert got == _strip(read_log(tmp_path / "straight" / "metrics.jsonl"))


def _train_checkpoint(path, cfg) -> None:
    """A checkpoint with a TrainConfig (the weights do not matter to resolve_run)."""
    model = torch.nn.Linear(2, 2)
    opt = build_optimizer(cfg.optim, model.parameters())
    save_checkpoint(
        path,
        config=cfg,
        model=model,
        state=TrainState(epoch=1, step=5),
        optimizer=opt,
        scheduler=build_scheduler(cfg.schedule, opt),
    )


def test_train_cli_refuses_to_resume_a_model_only_export(tmp_path, capsys):
    main = _train_main()

    cfg = TrainConfig()
    cfg.run.out_dir = tmp_path / "runs"
    _train_checkpoint(tmp_path / "full.pt", cfg)
    export_checkpoint(tmp_path / "full.pt", tmp_path / "export.pt")
    assert main(["--resume", str(tmp_path / "export.pt")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith(f"train.py: error: {tmp_path / 'export.pt'} is a model-only export")
    assert f"init_from={tmp_path / 'export.pt'}" in err
    # The full checkpoint it was exported from resumes.
    assert resolve_run(config=None, resume=tmp_path / "full.pt")[1] == tmp_path / "full.pt"


def test_train_cli_names_the_model_keys_that_differ_from_the_checkpoint(tmp_path, capsys):
    main = _train_main()

    yaml_file = tmp_path / "c.yaml"
    yaml_file.write_text(f"run:\n  out_dir: {tmp_path / 'runs'}\n  name: r\n")
    cfg = TrainConfig()
    cfg.run.out_dir, cfg.run.name = tmp_path / "runs", "r"
    cfg.model.denoiser.dim = 32
    _train_checkpoint(tmp_path / "runs" / "r" / "ckpt_last.pt", cfg)
    default_dim = TrainConfig().model.denoiser.dim
    argv = ["--config", str(yaml_file), "--resume"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "the checkpoint's model config differs from this run's" in err
    assert f"model.denoiser.dim 32 != {default_dim}" in err
    # The same keys with a path: the checkpoint's config plus a changed override.
    assert main(["--resume", str(tmp_path / "runs" / "r" / "ckpt_last.pt"), "arch=graspcvae"]) == 2
    assert "arch s2hgrasp != graspcvae" in capsys.readouterr().err


def test_resume_check_fills_fields_added_since_the_checkpoint(tmp_path):
    """An older checkpoint lacks a model field that now has a default: not a difference."""
    from s2hgrasp.config import config_to_dict
    from s2hgrasp.engine.checkpoint import Checkpoint, check_resumable

    cfg = tiny_config(tmp_path)
    stored = config_to_dict(cfg)
    del stored["model"]["hidden"]  # written before the field existed
    ckpt = Checkpoint(
        config=stored, model={}, optimizer={}, scheduler={}, state=TrainState(), rng=[],
        metrics={}, accumulators=[],
    )  # fmt: skip
    check_resumable(ckpt, path="old.pt", config=cfg)  # the default equals this run's value
    cfg.model.hidden = 12
    with pytest.raises(ValueError, match=r"model\.hidden 16 != 12"):
        check_resumable(ckpt, path="old.pt", config=cfg)


@pytest.mark.slow  # the holder process imports torch (seconds)
def test_two_processes_one_run_directory(tmp_path):
    """Another process holds the lock: refused, naming it; once it is killed (no release), the
    stale lock is taken over."""
    run = tmp_path / "x"
    holder = subprocess.Popen(
        [sys.executable, "-c",
         "import sys, time; from s2hgrasp.engine.checkpoint import acquire_run_lock; "
         "acquire_run_lock(sys.argv[1]); print('held', flush=True); time.sleep(60)", str(run)],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        with pytest.raises(RunDirInUse, match=f"is in use by pid {holder.pid} "):
            acquire_run_lock(run)
    finally:
        holder.kill()
        holder.wait()
    lock = acquire_run_lock(run)
    assert lock.pid == os.getpid()
