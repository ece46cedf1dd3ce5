"""The one checkpoint format: save, read, and rebuild the model from a checkpoint alone.

A checkpoint holds everything needed to continue a run exactly or to use its model without the
YAML it came from (the nanoGPT habit): the resolved config as a plain dict, the model
weights, the optimizer and LR-scheduler states, the epoch / step / position inside the epoch,
the random-number states of every process (python, numpy, torch CPU, torch CUDA), the last
validation metrics and, when the run keeps one, the moving average (EMA) of the weights, which
the loader and the export use in place of the raw weights. Files are written atomically
(temporary name, then rename), so a job killed while saving leaves the previous checkpoint
intact.

Everything is stored as tensors and plain Python values, so ``torch.load(weights_only=True)``
reads it: loading a checkpoint never executes pickled code.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import random
import re
import socket
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from s2hgrasp.config import ConfigError, config_to_dict
from s2hgrasp.io import atomic_path

CHECKPOINT_FORMAT = "s2hgrasp-checkpoint/1"


@dataclasses.dataclass
class TrainState:
    """Where a run stands.

    epoch: epochs completed (the next epoch to run is ``epoch``).
    step: optimizer steps taken since the start of the run.
    samples_in_epoch: samples of epoch ``epoch`` this process has already consumed (a
        mid-epoch checkpoint; the same on every rank); 0 at an epoch boundary.
    """

    epoch: int = 0
    step: int = 0
    samples_in_epoch: int = 0


@dataclasses.dataclass
class Checkpoint:
    """The raw contents of a checkpoint file, all tensors on the CPU."""

    config: dict[str, Any]
    model: dict[str, torch.Tensor]
    optimizer: dict[str, Any] | None
    scheduler: dict[str, Any] | None
    state: TrainState
    rng: list[dict[str, Any]]  # one entry per process rank; empty when not saved
    metrics: dict[str, float]
    # Per rank: the running sums behind the next log lines, so a resumed run logs the same.
    accumulators: list[dict[str, Any]]
    # The weights' moving average: {"decay": float, "updates": int, "model": state dict};
    # None when the run keeps none (or wrote the file before there was one).
    ema: dict[str, Any] | None = None

    def weights(self, which: Literal["ema", "raw"] = "ema") -> dict[str, torch.Tensor]:
        """The weights to use: the moving average when the file holds one (``which="ema"``),
        else the raw trained weights."""
        if which not in ("ema", "raw"):
            raise ValueError(f"weights must be 'ema' or 'raw', got {which!r}")
        if which == "ema" and self.ema is not None:
            return self.ema["model"]
        return self.model


@dataclasses.dataclass
class LoadedCheckpoint:
    """A model rebuilt from a checkpoint, with its config and the raw file contents."""

    model: nn.Module
    cfg: Any
    state: TrainState
    checkpoint: Checkpoint


def capture_rng() -> dict[str, Any]:
    """The random-number states of this process, as tensors and plain values."""
    np_state = np.random.get_state()
    return {
        "python": random.getstate(),
        "numpy": {
            "bit_generator": str(np_state[0]),
            "keys": torch.from_numpy(np.asarray(np_state[1], dtype=np.int64)),
            "pos": int(np_state[2]),
            "has_gauss": int(np_state[3]),
            "cached_gaussian": float(np_state[4]),
        },
        "torch": torch.get_rng_state(),
        "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else [],
    }


def restore_rng(states: dict[str, Any]) -> None:
    """Set this process's random-number states from :func:`capture_rng`'s output."""
    version, internal, gauss_next = states["python"]
    random.setstate((version, tuple(internal), gauss_next))
    npst = states["numpy"]
    np.random.set_state(
        (
            npst["bit_generator"],
            npst["keys"].numpy().astype(np.uint32),
            npst["pos"],
            npst["has_gauss"],
            npst["cached_gaussian"],
        )
    )
    torch.set_rng_state(states["torch"])
    if states["cuda"] and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(states["cuda"])


def save_checkpoint(
    path: str | Path,
    *,
    config: Any,
    model: nn.Module,
    state: TrainState,
    optimizer: torch.optim.Optimizer | None = None,
    scheduler: torch.optim.lr_scheduler.LRScheduler | None = None,
    rng: list[dict[str, Any]] | None = None,
    metrics: dict[str, float] | None = None,
    accumulators: list[dict[str, Any]] | None = None,
    ema: dict[str, Any] | None = None,
) -> None:
    """Write a checkpoint atomically.

    config: the resolved config dataclass (stored as a plain dict).
    model: the bare model (not a DDP wrapper; pass ``model.module``).
    rng: per-rank states from :func:`capture_rng`, gathered to the saving rank.
    accumulators: per-rank running sums of the training loop's logs (tensors and numbers).
    ema: the weights' moving average, ``{"decay", "updates", "model"}`` (see ``Checkpoint``).
    """
    if isinstance(model, nn.parallel.DistributedDataParallel):
        raise TypeError("save_checkpoint: pass the bare model (ddp.module), not the DDP wrapper")
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": config_to_dict(config),
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "optimizer": optimizer.state_dict() if optimizer is not None else None,
        "scheduler": scheduler.state_dict() if scheduler is not None else None,
        "state": dataclasses.asdict(state),
        "rng": list(rng or []),
        "metrics": {k: float(v) for k, v in (metrics or {}).items()},
        "accumulators": list(accumulators or []),
        "ema": _cpu_ema(ema),
        "torch_version": str(torch.__version__),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


def _cpu_ema(ema: dict[str, Any] | None) -> dict[str, Any] | None:
    if ema is None:
        return None
    return {
        "decay": float(ema["decay"]),
        "updates": int(ema["updates"]),
        "model": {k: v.detach().cpu() for k, v in ema["model"].items()},
    }


def read_checkpoint(path: str | Path) -> Checkpoint:
    """Read a checkpoint file (CPU tensors); a clear error for a missing or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for corrupt / foreign files
        raise ValueError(f"checkpoint {path} cannot be read: {exc}".splitlines()[0]) from None
    if not isinstance(payload, dict) or payload.get("format") != CHECKPOINT_FORMAT:
        raise ValueError(f"{path} is not an s2hgrasp checkpoint (format {CHECKPOINT_FORMAT})")
    return Checkpoint(
        config=payload["config"],
        model=payload["model"],
        optimizer=payload["optimizer"],
        scheduler=payload["scheduler"],
        state=TrainState(**payload["state"]),
        rng=payload["rng"],
        metrics=payload["metrics"],
        accumulators=payload.get("accumulators", []),
        ema=payload.get("ema"),
    )


def is_model_only(ckpt: Checkpoint) -> bool:
    """True for a model-only export (:func:`export_checkpoint`): no optimizer state to resume."""
    return ckpt.optimizer is None or ckpt.scheduler is None


# The sections of a config that decide the network's shape: a resumed run must match them.
MODEL_SECTIONS = ("arch", "baseline", "model")


def _flatten(data: Any, prefix: str) -> dict[str, Any]:
    if isinstance(data, dict):
        out: dict[str, Any] = {}
        for k, v in data.items():
            out.update(_flatten(v, f"{prefix}.{k}" if prefix else str(k)))
        return out
    return {prefix: data}


def check_resumable(ckpt: Checkpoint, *, path: str | Path, config: Any) -> None:
    """Raise a one-line ``ValueError`` when the run ``config`` cannot resume from ``ckpt``.

    A model-only export has no optimizer / scheduler / RNG state. A checkpoint whose model
    sections (``arch``, ``baseline``, ``model``) differ from the run's would load the wrong
    weights; the message names each differing key as ``key checkpoint != run``. config: None
    checks only the first.
    """
    if is_model_only(ckpt):
        raise ValueError(
            f"{path} is a model-only export; it cannot resume training: start a new run "
            f"with init_from={path} to copy its pre-trained parts (s2hgrasp: encoder and GSP), "
            "or resume from the run's own ckpt_last.pt"
        )
    if config is None:
        return
    run = config_to_dict(config) if not isinstance(config, dict) else config
    stored = ckpt.config
    if not isinstance(config, dict):
        # Through the dataclass, so that a field added since the checkpoint (with its default)
        # is not a difference; a stored key the schema no longer has stays visible.
        from s2hgrasp.engine.config import config_from_dict

        try:
            stored = config_to_dict(config_from_dict(type(config), ckpt.config))
        except ConfigError:
            pass
    theirs, ours = {}, {}
    for section in MODEL_SECTIONS:
        if section in run or section in stored:
            theirs.update(_flatten(stored.get(section), section))
            ours.update(_flatten(run.get(section), section))
    missing = object()
    diffs = [
        f"{k} {theirs.get(k, 'absent')!s} != {ours.get(k, 'absent')!s}"
        for k in sorted(set(theirs) | set(ours))
        if theirs.get(k, missing) != ours.get(k, missing)
    ]
    if diffs:
        shown = ", ".join(diffs[:6]) + (f", ... ({len(diffs)} keys)" if len(diffs) > 6 else "")
        raise ValueError(f"{path}: the checkpoint's model config differs from this run's: {shown}")


# -- the run directory: one writer at a time, no temporary files left behind ----------------

LOCK_NAME = "train.lock"
# The temporary names s2hgrasp.io.atomic_path gives the run files (".ckpt_last.k3j_x9ab.tmp.pt").
_RUN_TEMP = re.compile(
    r"^\.(ckpt_last|ckpt_epoch\d+|config|metrics)\.[A-Za-z0-9_]+\.tmp\.(pt|yaml|jsonl)$"
)
# A lock file that is still empty this long after it was created was left by a killed writer.
_EMPTY_LOCK_GRACE_S = 30.0


class RunDirInUse(OSError):
    """Another live process holds the run directory's lock."""


@dataclasses.dataclass(frozen=True)
class RunLock:
    """A held run-directory lock: the file and what it says."""

    path: Path
    pid: int
    host: str
    token: str


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by another user
        return True
    return True


def _pid_start(pid: int) -> int | None:
    """The start time of process ``pid`` (clock ticks since boot; Linux), None if unknown.

    Stored in the lock so that a dead holder whose pid was reused is still seen as dead.
    """
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rfind(")") + 2 :].split()  # after "pid (comm) ": state is field 3
    try:
        return int(fields[19])  # field 22: starttime
    except (IndexError, ValueError):
        return None


def _holder_alive(held: dict[str, Any]) -> bool:
    if not _pid_alive(held["pid"]):
        return False
    started = held.get("pid_start")
    now = _pid_start(held["pid"])
    return started is None or now is None or started == now


def _read_lock(path: Path) -> dict[str, Any] | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and isinstance(data.get("pid"), int) else None


def acquire_run_lock(run_dir: str | Path) -> RunLock:
    """Take ``run_dir/train.lock`` (created with O_CREAT | O_EXCL, holding pid, host, start).

    A lock held by a live process raises :class:`RunDirInUse` naming it; a lock of a process
    that no longer exists on this host (or whose pid now belongs to a process started later)
    is taken over, with a note on stderr. A lock written by
    another host cannot be checked and is never taken over.
    """
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / LOCK_NAME
    host = socket.gethostname()
    token = os.urandom(8).hex()
    record = {
        "pid": os.getpid(),
        "host": host,
        "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        "pid_start": _pid_start(os.getpid()),
        "token": token,
    }
    for _ in range(5):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            held = _read_lock(path)
            if held is None:
                try:
                    age = time.time() - path.stat().st_mtime
                except FileNotFoundError:
                    continue  # released meanwhile
                if age < _EMPTY_LOCK_GRACE_S:
                    raise RunDirInUse(
                        f"run directory {run_dir} is being locked by another process ({path})"
                    ) from None
                print(f"note: {path} is unreadable; taking it over", file=sys.stderr)
            elif held.get("host") == host and not _holder_alive(held):
                print(
                    f"note: taking over the lock of {run_dir} left by pid {held['pid']}, "
                    f"which is gone (started {held.get('started', '?')})",
                    file=sys.stderr,
                )
            else:
                where = "" if held.get("host") == host else f" on host {held.get('host')}"
                raise RunDirInUse(
                    f"run directory {run_dir} is in use by pid {held['pid']}{where} "
                    f"(started {held.get('started', '?')}); wait for it, or remove {path} "
                    "if that run is gone"
                ) from None
            # Stale: remove it, then race for it again (O_EXCL picks one winner).
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(json.dumps(record) + "\n")
        return RunLock(path=path, pid=record["pid"], host=host, token=token)
    raise RunDirInUse(f"run directory {run_dir}: could not take {path}")


def release_run_lock(lock: RunLock) -> None:
    """Remove the lock file if it is still this lock (not one taken over since)."""
    held = _read_lock(lock.path)
    if held is not None and held.get("token") == lock.token:
        lock.path.unlink(missing_ok=True)


@contextlib.contextmanager
def run_dir_lock(run_dir: str | Path, *, enabled: bool = True) -> Iterator[RunLock | None]:
    """Hold the run directory's lock for the ``with`` block (released on any exit).

    enabled: False on DDP ranks other than 0, which take no lock (yields None).
    """
    if not enabled:
        yield None
        return
    lock = acquire_run_lock(run_dir)
    try:
        yield lock
    finally:
        release_run_lock(lock)


def remove_stale_temp_files(run_dir: str | Path) -> list[Path]:
    """Delete the temporary files a killed writer left in ``run_dir`` (only the names that
    :func:`s2hgrasp.io.atomic_path` gives checkpoints, config and log); returns them.

    Call it only while holding the run directory's lock, so that no live writer is robbed.
    """
    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        return []
    removed = []
    for entry in sorted(run_dir.iterdir()):
        if _RUN_TEMP.match(entry.name) and entry.is_file() and not entry.is_symlink():
            entry.unlink(missing_ok=True)
            removed.append(entry)
    return removed


def export_checkpoint(
    src: str | Path,
    dst: str | Path,
    *,
    half: bool = False,
    weights: Literal["ema", "raw"] = "ema",
) -> Path:
    """Write a model-only copy of a checkpoint (to ship or share): the config, the weights, the
    train state and last metrics; no optimizer, scheduler, RNG or log state, so it cannot resume
    training but loads with :func:`load_checkpoint` like any other. half: store floating-point
    weights as float16 (restored to float32 on load by ``load_state_dict``). weights: "ema"
    exports the moving average when the checkpoint has one (else the raw weights), "raw" the
    trained weights themselves."""
    ckpt = read_checkpoint(src)
    weights = {
        k: (v.half() if half and v.is_floating_point() else v)
        for k, v in ckpt.weights(weights).items()
    }
    payload = {
        "format": CHECKPOINT_FORMAT,
        "config": ckpt.config,
        "model": weights,
        "optimizer": None,
        "scheduler": None,
        "state": dataclasses.asdict(ckpt.state),
        "rng": [],
        "metrics": dict(ckpt.metrics),
        "accumulators": [],
        "torch_version": str(torch.__version__),
    }
    with atomic_path(dst) as tmp:
        torch.save(payload, tmp)
    return Path(dst)


def _default_build_model(cfg: Any) -> nn.Module:
    from s2hgrasp.models.baselines import build_from_config

    return build_from_config(cfg)


def _default_config_cls() -> type[Any]:
    from s2hgrasp.engine.config import TrainConfig

    return TrainConfig


def load_checkpoint(
    path: str | Path,
    *,
    device: str | torch.device = "cpu",
    overrides: tuple[str, ...] = (),
    config_cls: type[Any] | None = None,
    build_model: Callable[[Any], nn.Module] | None = None,
    weights: Literal["ema", "raw"] = "ema",
) -> LoadedCheckpoint:
    """Rebuild the model from a checkpoint alone: the one loader for train, evaluate and sample.

    overrides: ``key=value`` strings applied to the stored config before it is rebuilt.
    weights: "ema" loads the moving average of a training checkpoint that keeps one (else the
        raw weights), "raw" the trained weights themselves.
    config_cls, build_model: default to :class:`~s2hgrasp.engine.config.TrainConfig` and the
        S2HGrasp network built from ``cfg.model``; tests pass their own.
    The model is returned in eval mode on ``device``.
    """
    from s2hgrasp.engine.config import config_from_dict

    ckpt = read_checkpoint(path)
    cls = config_cls if config_cls is not None else _default_config_cls()
    try:
        cfg = config_from_dict(cls, ckpt.config, tuple(overrides))
    except ConfigError as exc:
        raise ConfigError(f"checkpoint {path}: {exc}") from None
    build = build_model if build_model is not None else _default_build_model
    model = build(cfg)
    model.load_state_dict(ckpt.weights(weights))
    model.to(device).eval()
    return LoadedCheckpoint(model=model, cfg=cfg, state=ckpt.state, checkpoint=ckpt)


def load_matching_weights(
    model: nn.Module, weights: dict[str, torch.Tensor], *, prefixes: tuple[str, ...] = ()
) -> list[str]:
    """Copy the entries of ``weights`` whose names start with one of ``prefixes`` into ``model``.

    Used to start the full model from a GSP pre-training checkpoint. Empty ``prefixes`` copies
    every entry. A selected name the model lacks, or a shape that differs, is an error: a
    silent partial initialisation is the bug this guards against. Returns the copied names.
    """
    own = model.state_dict()
    chosen = [k for k in weights if not prefixes or k.startswith(prefixes)]
    if not chosen:
        raise ValueError(f"init_from: no weights under prefixes {list(prefixes)} in checkpoint")
    for k in chosen:
        if k not in own:
            raise ValueError(f"init_from: the model has no parameter {k}")
        if own[k].shape != weights[k].shape:
            raise ValueError(
                f"init_from: {k} has shape {tuple(weights[k].shape)} in the checkpoint, "
                f"{tuple(own[k].shape)} in the model"
            )
    model.load_state_dict({k: weights[k] for k in chosen}, strict=False)
    return chosen
