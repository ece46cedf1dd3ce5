"""The one checkpoint format: save, read, and rebuild the model from a checkpoint alone.

A checkpoint holds everything needed to continue a run exactly or to use its model without the
YAML it came from (the nanoGPT habit, STYLE.md): the resolved config as a plain dict, the model
weights, the optimizer and LR-scheduler states, the epoch / step / position inside the epoch,
the random-number states of every process (python, numpy, torch CPU, torch CUDA) and the last
validation metrics. Files are written atomically (temporary name, then rename), so a job killed
while saving leaves the previous checkpoint intact.

Everything is stored as tensors and plain Python values, so ``torch.load(weights_only=True)``
reads it: loading a checkpoint never executes pickled code.
"""

from __future__ import annotations

import dataclasses
import random
from collections.abc import Callable
from pathlib import Path
from typing import Any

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
) -> None:
    """Write a checkpoint atomically.

    config: the resolved config dataclass (stored as a plain dict).
    model: the bare model (not a DDP wrapper; pass ``model.module``).
    rng: per-rank states from :func:`capture_rng`, gathered to the saving rank.
    accumulators: per-rank running sums of the training loop's logs (tensors and numbers).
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
        "torch_version": str(torch.__version__),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)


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
    )


def export_checkpoint(src: str | Path, dst: str | Path, *, half: bool = False) -> Path:
    """Write a model-only copy of a checkpoint (to ship or share): the config, the weights, the
    train state and last metrics; no optimizer, scheduler, RNG or log state, so it cannot resume
    training but loads with :func:`load_checkpoint` like any other. half: store floating-point
    weights as float16 (restored to float32 on load by ``load_state_dict``)."""
    ckpt = read_checkpoint(src)
    weights = {
        k: (v.half() if half and v.is_floating_point() else v) for k, v in ckpt.model.items()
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
) -> LoadedCheckpoint:
    """Rebuild the model from a checkpoint alone: the one loader for train, evaluate and sample.

    overrides: ``key=value`` strings applied to the stored config before it is rebuilt.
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
    model.load_state_dict(ckpt.model)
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
