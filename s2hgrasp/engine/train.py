"""The training loop: seeded, resumable, single-process or DDP.

:func:`fit` trains any model that follows the calling convention of the S2HGrasp network:
``model(batch) -> losses``, where ``batch`` is a dict of batched tensors and ``losses`` a
dataclass (or dict) with a scalar ``total`` and any other scalar terms, which are logged by
name. It knows nothing about grasps, so the tests drive it with a tiny model.

What makes a resumed run continue exactly (same parameters as an uninterrupted run, bit for
bit on the CPU):
- every source of randomness is seeded (``run.seed + rank``) and its state saved in each
  checkpoint, for every rank;
- the sample order of epoch ``e`` depends only on ``(run.seed, e)``
  (:class:`~s2hgrasp.engine.distributed.ResumableDistributedSampler`), and a mid-epoch
  checkpoint records how many samples of the epoch were consumed, so the resumed epoch skips
  exactly those;
- DataLoader workers are seeded from ``(run.seed, rank, epoch)``, not from the global RNG;
- validation runs under its own fixed seed and restores the training RNG states afterwards.
A dataset whose ``__getitem__`` draws random numbers (augmentation) resumes exactly at epoch
boundaries; mid-epoch, only if its randomness depends on the index alone.

The schedule follows the paper (Sec. 5): Adam, lr 1e-4, halved after epochs 100, 160, 180; the
scheduler steps once per epoch. ``run.lr_schedule: warmup_cosine`` replaces it by a linear
warm-up and a cosine decay stepped once per optimizer step. ``run.ema_decay > 0`` keeps a moving
average of the weights (:func:`build_ema`), updated after every optimizer step, checkpointed
with the rest and used for validation; a run resumed from a checkpoint written without one
starts it from the checkpoint's weights. :func:`train` builds the S2HGrasp model and dataset
from a :class:`~s2hgrasp.engine.config.TrainConfig` and calls :func:`fit`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections import Counter
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.optim.swa_utils import AveragedModel
from torch.utils.data import DataLoader, Dataset, Subset

from s2hgrasp.cli import check_writable_dir
from s2hgrasp.config import ConfigError, load_config, save_config
from s2hgrasp.engine.checkpoint import (
    RunDirInUse,
    TrainState,
    acquire_run_lock,
    capture_rng,
    check_resumable,
    load_matching_weights,
    read_checkpoint,
    release_run_lock,
    remove_stale_temp_files,
    restore_rng,
    save_checkpoint,
)
from s2hgrasp.engine.config import (
    EngineSections,
    OptimConfig,
    RunConfig,
    ScheduleConfig,
    TrainConfig,
    config_from_dict,
    run_dir_of,
)
from s2hgrasp.engine.distributed import (
    DistEnv,
    ResumableDistributedSampler,
    ShardSampler,
    all_reduce_sums,
    barrier,
    broadcast_object,
    gather_objects,
    seed_everything,
    setup_distributed,
    teardown_distributed,
)
from s2hgrasp.engine.logging import MetricsLogger, format_terms, progress_bar, truncate_log

# A validation hook: (bare model, env) -> named numbers, reduced over ranks by the hook.
Validator = Callable[[nn.Module, DistEnv], dict[str, float]]
# How one training step turns a batch into losses: (model, batch) -> losses dataclass / dict.
StageForward = Callable[[nn.Module, dict[str, Any]], Any]


@dataclasses.dataclass
class FitResult:
    """The outcome of :func:`fit`."""

    state: TrainState
    run_dir: Path
    last_checkpoint: Path
    metrics: dict[str, float]  # the last validation metrics (empty when none ran)
    is_main: bool = True  # rank 0 (the process that wrote the files)


def loss_terms(losses: Any) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """``(total, {name: scalar})`` from a losses dataclass or dict that has a ``total``.

    Every scalar tensor field is a named term (``total`` included); other fields are ignored.
    """
    if dataclasses.is_dataclass(losses) and not isinstance(losses, type):
        items = {f.name: getattr(losses, f.name) for f in dataclasses.fields(losses)}
    elif isinstance(losses, Mapping):
        items = dict(losses)
    else:
        raise TypeError(f"the model returned {type(losses).__name__}; expected a losses dataclass")
    total = items.get("total")
    if not isinstance(total, torch.Tensor) or total.numel() != 1:
        raise TypeError("the model's losses need a scalar tensor field 'total'")
    terms = {k: v for k, v in items.items() if isinstance(v, torch.Tensor) and v.numel() == 1}
    return total.reshape(()), terms


def to_device(batch: Any, device: torch.device) -> Any:
    """Move a batch to ``device``: an object with ``.to(device)`` (``SampleBatch``), or every
    tensor of a nested dict / list; other leaves stay as they are."""
    if isinstance(batch, torch.Tensor):
        return batch.to(device, non_blocking=True)
    if hasattr(batch, "to") and callable(batch.to):
        return batch.to(device)
    if isinstance(batch, Mapping):
        return {k: to_device(v, device) for k, v in batch.items()}
    if isinstance(batch, (list, tuple)):
        return type(batch)(to_device(v, device) for v in batch)
    return batch


def build_optimizer(cfg: OptimConfig, params: Any) -> torch.optim.Optimizer:
    """Adam (the paper) or AdamW over ``params``."""
    table = {"adam": torch.optim.Adam, "adamw": torch.optim.AdamW}
    return table[cfg.name](params, lr=cfg.lr, betas=cfg.betas, weight_decay=cfg.weight_decay)


def build_scheduler(
    cfg: ScheduleConfig,
    optimizer: torch.optim.Optimizer,
    *,
    run: RunConfig | None = None,
    total_steps: int | None = None,
) -> torch.optim.lr_scheduler.LRScheduler:
    """The learning-rate schedule of ``run.lr_schedule`` (``constant`` when run is None).

    constant: lr × gamma after each milestone epoch (``MultiStepLR``, stepped once per epoch).
    warmup_cosine: ``LambdaLR`` stepped once per optimizer step, with factor
    :func:`warmup_cosine_factor` of the step; total_steps: the run's optimizer steps.
    """
    if run is None or run.lr_schedule == "constant":
        return torch.optim.lr_scheduler.MultiStepLR(
            optimizer, milestones=list(cfg.milestones), gamma=cfg.gamma
        )
    if run.lr_schedule != "warmup_cosine":
        raise ValueError(f"run.lr_schedule: constant or warmup_cosine, not {run.lr_schedule}")
    if total_steps is None:
        raise ValueError("the warmup_cosine schedule needs the run's total_steps")
    warmup = run.warmup_steps
    return torch.optim.lr_scheduler.LambdaLR(
        optimizer, lambda step: warmup_cosine_factor(step, warmup=warmup, total=total_steps)
    )


def warmup_cosine_factor(step: int, *, warmup: int, total: int) -> float:
    """The lr factor of optimizer step ``step`` (from 0): ``(step + 1) / warmup`` during the
    ``warmup`` first steps, then ``(1 + cos(π p)) / 2`` with p going from 0 at step ``warmup``
    to 1 at step ``total`` (0 from there on)."""
    if step < warmup:
        return (step + 1) / warmup
    p = min(1.0, (step - warmup) / max(total - warmup, 1))
    return 0.5 * (1.0 + math.cos(math.pi * p))


def _per_step_schedule(run: RunConfig) -> bool:
    return run.lr_schedule == "warmup_cosine"


_MultiAvgFn = Callable[[list[torch.Tensor], list[torch.Tensor], Any], None]


def _ema_multi_avg_fn(decay: float) -> _MultiAvgFn:
    """``AveragedModel``'s update, torch's ``get_ema_multi_avg_fn`` plus the ``num_updates``
    warm-up of the decay; integer buffers (BatchNorm's batch counter) are copied."""

    @torch.no_grad()
    def update(ema: list[torch.Tensor], current: list[torch.Tensor], n: Any) -> None:
        if not torch.is_floating_point(ema[0]):
            for e, c in zip(ema, current, strict=True):
                e.copy_(c)
            return
        n = int(n)  # AveragedModel passes the updates done so far (>= 1 here)
        d = min(decay, (1 + n) / (10 + n))
        torch._foreach_lerp_(ema, current, 1.0 - d)

    return update


def build_ema(model: nn.Module, decay: float) -> AveragedModel:
    """A moving average of ``model``'s parameters and buffers, ``update_parameters(model)``
    after each optimizer step (the first call copies the weights). Decay of update n:
    ``min(decay, (1 + n) / (10 + n))``; ``.module`` is the averaged model."""
    if not 0.0 < decay < 1.0:
        raise ValueError(f"run.ema_decay must be in (0, 1) (0 turns it off), got {decay}")
    ema = AveragedModel(model, multi_avg_fn=_ema_multi_avg_fn(decay), use_buffers=True)
    ema.requires_grad_(False)
    return ema


def ema_state(ema: AveragedModel, decay: float) -> dict[str, Any]:
    """What a checkpoint stores of the average: decay, updates so far and the weights."""
    return {"decay": decay, "updates": int(ema.n_averaged), "model": ema.module.state_dict()}


def load_ema_state(ema: AveragedModel, saved: dict[str, Any]) -> None:
    """Put a checkpoint's average (``ema_state``) back, exactly."""
    ema.module.load_state_dict(saved["model"])
    ema.n_averaged.fill_(int(saved["updates"]))


class _StageModule(nn.Module):
    """Wraps the model so that DDP's forward is the chosen stage's loss computation."""

    def __init__(self, model: nn.Module, forward: StageForward | None) -> None:
        super().__init__()
        self.model = model
        self._forward = forward

    def forward(self, batch: dict[str, Any]) -> Any:
        if self._forward is None:
            return self.model(batch)
        return self._forward(self.model, batch)


def _seed_worker(worker_id: int) -> None:
    # torch seeds each worker's torch and python RNGs from the loader's generator; numpy too.
    np.random.seed(torch.initial_seed() % 2**32)


def _loader_seed(seed: int, rank: int, epoch: int) -> int:
    return (seed * 1_000_003 + rank * 10_007 + epoch) % 2**63


def evaluate_losses(
    model: nn.Module,
    dataset: Dataset,
    *,
    env: DistEnv,
    batch_size: int,
    num_workers: int = 0,
    forward: StageForward | None = None,
    collate_fn: Callable[[list[Any]], Any] | None = None,
) -> dict[str, float]:
    """Mean of every loss term over ``dataset`` (sharded over ranks, then reduced).

    Returns ``{"loss/<term>": mean}``; the mean is over samples.
    """
    loader = DataLoader(
        dataset,
        batch_size=batch_size,
        sampler=ShardSampler(len(dataset), num_replicas=env.world_size, rank=env.rank),  # type: ignore[arg-type]
        num_workers=num_workers,
        collate_fn=collate_fn,
    )
    sums: dict[str, float] = {}
    count = 0
    was_training = model.training
    model.eval()
    with torch.no_grad():
        for batch in loader:
            batch = to_device(batch, env.device)
            losses = model(batch) if forward is None else forward(model, batch)
            _, terms = loss_terms(losses)
            n = _batch_len(batch)
            for k, v in terms.items():
                sums[f"loss/{k}"] = sums.get(f"loss/{k}", 0.0) + float(v) * n
            count += n
    model.train(was_training)
    # Every rank must reduce the same keys, also a rank whose shard is empty.
    keys = gather_objects(sorted(sums), env)
    for k in sorted({k for ks in keys for k in ks}):
        sums.setdefault(k, 0.0)
    sums["_count"] = float(count)
    sums = all_reduce_sums(sums, env)
    total = max(sums.pop("_count"), 1.0)
    return {k: v / total for k, v in sums.items()}


def _batch_len(batch: Any) -> int:
    if not isinstance(batch, Mapping) and hasattr(batch, "__len__"):
        return len(batch)
    for v in batch.values() if isinstance(batch, Mapping) else [batch]:
        if isinstance(v, torch.Tensor):
            return int(v.shape[0])
    raise TypeError("a batch needs a length or at least one tensor field")


def _check_run_options(run: RunConfig) -> None:
    if not 0.0 <= run.ema_decay < 1.0:
        raise ValueError(f"run.ema_decay must be in [0, 1) (0: off), got {run.ema_decay}")
    if run.warmup_steps < 0:
        raise ValueError(f"run.warmup_steps must be >= 0, got {run.warmup_steps}")
    if run.num_threads < 0:
        raise ValueError(f"run.num_threads must be >= 0 (0: torch's default), {run.num_threads}")


def _configure_torch(cfg: EngineSections, env: DistEnv) -> None:
    if cfg.run.num_threads > 0:
        torch.set_num_threads(cfg.run.num_threads)
    if cfg.run.deterministic:
        if env.device.type == "cuda":
            os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", ":4096:8")
        torch.use_deterministic_algorithms(True)
        torch.backends.cudnn.benchmark = False


def fit(
    *,
    cfg: EngineSections,
    model: nn.Module,
    train_set: Dataset,
    env: DistEnv | None = None,
    val_set: Dataset | None = None,
    validator: Validator | None = None,
    resume: str | Path | None = None,
    stage_forward: StageForward | None = None,
    find_unused_parameters: bool = False,
    collate_fn: Callable[[list[Any]], Any] | None = None,
) -> FitResult:
    """Train ``model`` on ``train_set`` as ``cfg`` says; return where the run ended.

    cfg: a config with sections data / optim / schedule / run (stored whole in checkpoints).
    env: this process's place in a DDP job (:func:`setup_distributed`); one CPU process if None.
    val_set: validated every ``run.val_every_epochs`` epochs and every ``run.val_every_steps``
        optimizer steps (mean loss terms), plus the named
        numbers ``validator`` returns (the quick grasp metrics).
    resume: a checkpoint of this run to continue from exactly (model, optimizer, scheduler,
        RNG states, epoch and position in the epoch).

    The run directory is locked for the whole call (``train.lock``, taken by rank 0): a second
    run into the same directory fails with :class:`RunDirInUse`. Temporary files that a killed
    checkpoint write left there are removed at the start.
    stage_forward: how a step computes losses, ``(model, batch) -> losses``; ``model(batch)``
        if None. Under DDP it becomes the wrapped module's forward.
    find_unused_parameters: passed to DDP (a stage that trains only part of the model).
    collate_fn: the DataLoader's (``collate_samples`` for the S2HGD dataset).
    """
    env = env if env is not None else DistEnv()
    lock = _lock_run_dir(run_dir_of(cfg), env)
    try:
        return _fit(
            cfg=cfg,
            model=model,
            train_set=train_set,
            env=env,
            val_set=val_set,
            validator=validator,
            resume=resume,
            stage_forward=stage_forward,
            find_unused_parameters=find_unused_parameters,
            collate_fn=collate_fn,
        )
    finally:
        if lock is not None:
            release_run_lock(lock)


def _lock_run_dir(run_dir: Path, env: DistEnv) -> Any:
    """Rank 0 takes the run directory's lock; every rank learns whether it got it."""
    lock, error = None, None
    if env.is_main:
        try:
            lock = acquire_run_lock(run_dir)
        except RunDirInUse as exc:
            error = str(exc)
    error = broadcast_object(error, env)
    if error is not None:
        raise RunDirInUse(error)
    return lock


def _fit(
    *,
    cfg: EngineSections,
    model: nn.Module,
    train_set: Dataset,
    env: DistEnv,
    val_set: Dataset | None,
    validator: Validator | None,
    resume: str | Path | None,
    stage_forward: StageForward | None,
    find_unused_parameters: bool,
    collate_fn: Callable[[list[Any]], Any] | None,
) -> FitResult:
    run_dir = run_dir_of(cfg)
    _check_run_options(cfg.run)
    _configure_torch(cfg, env)
    seed_everything(cfg.run.seed + env.rank)

    sampler = ResumableDistributedSampler(
        train_set,  # type: ignore[arg-type]
        num_replicas=env.world_size,
        rank=env.rank,
        shuffle=True,
        seed=cfg.run.seed,
        drop_last=True,
    )
    batches_per_epoch = sampler.num_samples // cfg.data.batch_size
    if batches_per_epoch == 0:
        raise ValueError(
            f"the training set ({len(train_set)} samples over {env.world_size} process(es)) "  # type: ignore[arg-type]
            f"is smaller than one batch of {cfg.data.batch_size}"
        )
    max_steps = cfg.schedule.max_steps
    # The cosine spans the run's epochs; max_steps only stops it early (like a kill).
    total_steps = cfg.schedule.epochs * batches_per_epoch
    per_step_lr = _per_step_schedule(cfg.run)

    model.to(env.device)
    optimizer = build_optimizer(cfg.optim, model.parameters())
    scheduler = build_scheduler(cfg.schedule, optimizer, run=cfg.run, total_steps=total_steps)
    ema = build_ema(model, cfg.run.ema_decay) if cfg.run.ema_decay > 0 else None
    state = TrainState()
    metrics: dict[str, float] = {}
    acc = _Accumulators()
    if resume is not None:
        ckpt = read_checkpoint(resume)
        check_resumable(ckpt, path=resume, config=cfg)
        model.load_state_dict(ckpt.model)
        optimizer.load_state_dict(ckpt.optimizer)
        saved_per_step = "milestones" not in ckpt.scheduler
        if saved_per_step != per_step_lr:
            saved = "warmup_cosine" if saved_per_step else "constant"
            raise ValueError(
                f"{resume}: the run was trained with run.lr_schedule={saved}; resume it with the "
                f"same schedule, not {cfg.run.lr_schedule}"
            )
        scheduler.load_state_dict(ckpt.scheduler)
        if per_step_lr:
            # The lr of the next step from the config's schedule (the same as the checkpoint's
            # unless schedule.epochs or run.warmup_steps changed to extend the run).
            for group, base, f in zip(
                optimizer.param_groups, scheduler.base_lrs, scheduler.lr_lambdas, strict=True
            ):
                group["lr"] = base * f(scheduler.last_epoch)
        else:
            # The optimizer's current lr is the checkpoint's; future milestones follow the
            # config (so ``schedule.milestones`` / ``epochs`` can change when extending a run).
            scheduler.milestones = Counter(cfg.schedule.milestones)
            scheduler.gamma = cfg.schedule.gamma
        if ema is not None:
            if ckpt.ema is not None:
                load_ema_state(ema, ckpt.ema)
            else:
                ema.update_parameters(model)  # the first update copies the weights
                if env.is_main:
                    print(
                        f"note: {resume} holds no weight average (EMA); starting one from its "
                        f"weights (run.ema_decay={cfg.run.ema_decay})"
                    )
        elif ckpt.ema is not None and env.is_main:
            print(f"note: run.ema_decay=0: the weight average of {resume} is not continued")
        state = dataclasses.replace(ckpt.state)
        metrics = dict(ckpt.metrics)
        if env.rank < len(ckpt.accumulators):
            acc = _Accumulators.from_saved(ckpt.accumulators[env.rank], env.device)
        if env.rank < len(ckpt.rng):
            restore_rng(ckpt.rng[env.rank])
        else:  # the job has more ranks than the one that saved: fresh, distinct seeds
            seed_everything(cfg.run.seed + env.rank + 7919 * state.step)

    last_ckpt = run_dir / "ckpt_last.pt"
    if env.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
        for path in remove_stale_temp_files(run_dir):
            print(f"removed {path} (left by a killed checkpoint write)")
        save_config(cfg, run_dir / "config.yaml")
        if resume is not None:
            truncate_log(run_dir / "metrics.jsonl", step=state.step, epoch=state.epoch)
        else:  # a fresh run: a log left by an attempt killed before its first checkpoint
            (run_dir / "metrics.jsonl").unlink(missing_ok=True)
    log = MetricsLogger(
        run_dir / "metrics.jsonl", enabled=env.is_main, tensorboard=cfg.run.tensorboard
    )

    module: nn.Module = _StageModule(model, stage_forward)
    if env.is_distributed:
        module = nn.parallel.DistributedDataParallel(
            module,
            device_ids=[env.device.index] if env.device.type == "cuda" else None,
            find_unused_parameters=find_unused_parameters,
        )

    generator = torch.Generator()
    loader = DataLoader(
        train_set,
        batch_size=cfg.data.batch_size,
        sampler=sampler,
        num_workers=cfg.data.num_workers,
        drop_last=True,
        generator=generator,
        worker_init_fn=_seed_worker,
        pin_memory=env.device.type == "cuda",
        collate_fn=collate_fn,
    )

    def checkpoint(path: Path) -> None:
        rng = gather_objects(capture_rng(), env)
        saved_acc = gather_objects(acc.to_saved(), env)
        if env.is_main:
            save_checkpoint(
                path,
                config=cfg,
                model=model,
                state=state,
                optimizer=optimizer,
                scheduler=scheduler,
                rng=rng,
                metrics=metrics,
                accumulators=saved_acc,
                ema=ema_state(ema, cfg.run.ema_decay) if ema is not None else None,
            )
        barrier(env)

    def done() -> bool:
        return max_steps is not None and state.step >= max_steps

    validated_at = [-1]  # the step of the last validation (one per step at most)

    def validate() -> None:
        nonlocal metrics
        if val_set is None or validated_at[0] == state.step:
            return
        eval_model = ema.module if ema is not None else model
        metrics = _validate(cfg, eval_model, val_set, env, validator, stage_forward, collate_fn)
        log.log(kind="val", epoch=state.epoch, step=state.step, values=metrics)
        validated_at[0] = state.step

    module.train()
    while state.epoch < cfg.schedule.epochs and not done():
        epoch = state.epoch
        sampler.set_epoch(epoch)
        sampler.set_start(state.samples_in_epoch)
        base_set = train_set.dataset if isinstance(train_set, Subset) else train_set
        if hasattr(base_set, "set_epoch"):  # a new draw from each scene's grasp pool
            base_set.set_epoch(epoch)
        generator.manual_seed(_loader_seed(cfg.run.seed, env.rank, epoch))
        t0 = time.perf_counter()
        bar = progress_bar(
            loader,
            total=batches_per_epoch - state.samples_in_epoch // cfg.data.batch_size,
            desc=f"epoch {epoch + 1}/{cfg.schedule.epochs}",
            enabled=env.is_main and cfg.run.progress,
        )
        for batch in bar:
            batch = to_device(batch, env.device)
            total, terms = loss_terms(module(batch))
            if not torch.isfinite(total):
                raise FloatingPointError(f"loss is {total.item()} at step {state.step + 1}")
            optimizer.zero_grad(set_to_none=True)
            total.backward()
            if cfg.optim.grad_clip_norm is not None:
                nn.utils.clip_grad_norm_(model.parameters(), cfg.optim.grad_clip_norm)
            optimizer.step()
            if per_step_lr:
                scheduler.step()
            if ema is not None:
                ema.update_parameters(model)
            state.step += 1
            state.samples_in_epoch += cfg.data.batch_size
            acc.add(terms)
            if state.step % cfg.run.log_every_steps == 0 or state.step == 1:
                values = _mean_over_ranks(acc.window, acc.window_n, env)
                bar.set_postfix(format_terms(values), refresh=False)
                values["lr"] = optimizer.param_groups[0]["lr"]
                log.log(kind="train", epoch=epoch, step=state.step, values=values)
                acc.window, acc.window_n = {}, 0
            every_steps = cfg.run.val_every_steps
            if every_steps > 0 and state.step % every_steps == 0 and val_set is not None:
                validate()
                checkpoint(last_ckpt)  # a resumed run does not validate this step again
            elif cfg.run.ckpt_every_steps > 0 and state.step % cfg.run.ckpt_every_steps == 0:
                checkpoint(last_ckpt)
            if done():
                break
        bar.close()
        if state.samples_in_epoch < batches_per_epoch * cfg.data.batch_size:
            checkpoint(last_ckpt)  # stopped by max_steps, part-way through the epoch
            break

        if not per_step_lr:
            scheduler.step()
        state.epoch += 1
        state.samples_in_epoch = 0
        elapsed = time.perf_counter() - t0
        epoch_values = _mean_over_ranks(acc.epoch, acc.epoch_n, env)
        epoch_values.update(
            time_s=elapsed,
            samples_per_s=acc.run_n * cfg.data.batch_size * env.world_size / max(elapsed, 1e-9),
            lr=optimizer.param_groups[0]["lr"],
        )
        acc.epoch, acc.epoch_n, acc.run_n = {}, 0, 0
        log.log(kind="epoch", epoch=state.epoch, step=state.step, values=epoch_values)

        every = cfg.run.val_every_epochs
        if every > 0 and (state.epoch % every == 0 or _is_last(cfg, state)):
            validate()
        checkpoint(last_ckpt)
        keep = cfg.run.keep_every_epochs
        if keep > 0 and (state.epoch % keep == 0 or _is_last(cfg, state)):
            checkpoint(run_dir / f"ckpt_epoch{state.epoch:04d}.pt")

    log.close()
    return FitResult(
        state=state,
        run_dir=run_dir,
        last_checkpoint=last_ckpt,
        metrics=metrics,
        is_main=env.is_main,
    )


@dataclasses.dataclass
class _Accumulators:
    """Running sums of the loss terms since the last log line and since the epoch began."""

    window: dict[str, torch.Tensor] = dataclasses.field(default_factory=dict)
    window_n: int = 0
    epoch: dict[str, torch.Tensor] = dataclasses.field(default_factory=dict)
    epoch_n: int = 0
    run_n: int = 0  # steps of this epoch run by this process (for throughput)

    def add(self, terms: dict[str, torch.Tensor]) -> None:
        for k, v in terms.items():
            v = v.detach()
            self.window[k] = self.window[k] + v if k in self.window else v
            self.epoch[k] = self.epoch[k] + v if k in self.epoch else v
        self.window_n += 1
        self.epoch_n += 1
        self.run_n += 1

    def to_saved(self) -> dict[str, Any]:
        return {
            "window": {k: v.cpu() for k, v in self.window.items()},
            "window_n": self.window_n,
            "epoch": {k: v.cpu() for k, v in self.epoch.items()},
            "epoch_n": self.epoch_n,
        }

    @classmethod
    def from_saved(cls, saved: dict[str, Any], device: torch.device) -> _Accumulators:
        return cls(
            window={k: v.to(device) for k, v in saved["window"].items()},
            window_n=saved["window_n"],
            epoch={k: v.to(device) for k, v in saved["epoch"].items()},
            epoch_n=saved["epoch_n"],
        )


def _is_last(cfg: EngineSections, state: TrainState) -> bool:
    last_step = cfg.schedule.max_steps is not None and state.step >= cfg.schedule.max_steps
    return state.epoch >= cfg.schedule.epochs or last_step


def _mean_over_ranks(sums: dict[str, torch.Tensor], n: int, env: DistEnv) -> dict[str, float]:
    values = {k: float(v) for k, v in sums.items()}
    values["_n"] = float(n)
    values = all_reduce_sums(values, env)
    count = max(values.pop("_n"), 1.0)
    return {k: v / count for k, v in values.items()}


def _validate(
    cfg: EngineSections,
    model: nn.Module,
    val_set: Dataset,
    env: DistEnv,
    validator: Validator | None,
    stage_forward: StageForward | None,
    collate_fn: Callable[[list[Any]], Any] | None,
) -> dict[str, float]:
    """Validation under a fixed seed; the training RNG states are put back afterwards."""
    saved = capture_rng()
    seed_everything(cfg.run.seed + 1_000_000 + env.rank)
    try:
        metrics = evaluate_losses(
            model,
            val_set,
            env=env,
            batch_size=cfg.data.val_batch_size,
            num_workers=cfg.data.num_workers,
            forward=stage_forward,
            collate_fn=collate_fn,
        )
        if validator is not None:
            was_training = model.training
            model.eval()
            with torch.no_grad():
                metrics.update(validator(model, env))
            model.train(was_training)
    finally:
        restore_rng(saved)
    return metrics


# -- S2HGrasp: build from a TrainConfig and train ------------------------------------------


def resolve_run(
    *, config: str | Path | None, resume: str | Path | None, overrides: tuple[str, ...] = ()
) -> tuple[TrainConfig, Path | None]:
    """The config and checkpoint of a ``scripts/train.py`` call.

    config: a YAML file (``configs/*.yaml``). resume: None (a new run), ``"auto"`` (continue
    from the run directory's ``ckpt_last.pt`` when there is one, else start) or a checkpoint
    path (the config is then the checkpoint's; ``config`` must be None). A new run refuses a
    run directory that already holds a checkpoint; a resume refuses a model-only export and a
    checkpoint whose model config differs from the run's; the run directory must be writable.
    """
    if resume is not None and resume != "auto":
        if config is not None:
            raise ValueError(
                "give --config or --resume PATH, not both (the checkpoint holds its config)"
            )
        ckpt = read_checkpoint(resume)
        check_resumable(ckpt, path=resume, config=None)  # a model-only export: say so first
        try:
            cfg = config_from_dict(TrainConfig, ckpt.config, overrides)
        except ConfigError as exc:
            raise ConfigError(f"checkpoint {resume}: {exc}") from None
        check_resumable(ckpt, path=resume, config=cfg)
        check_writable_dir(run_dir_of(cfg), what="run directory")
        return cfg, Path(resume)
    if config is None:
        raise ValueError("--config is required (or --resume PATH)")
    cfg = load_config(TrainConfig, config, overrides)
    check_writable_dir(run_dir_of(cfg), what="run directory")
    last = run_dir_of(cfg) / "ckpt_last.pt"
    if resume == "auto":
        if not last.is_file():
            return cfg, None
        check_resumable(read_checkpoint(last), path=last, config=cfg)
        return cfg, last
    if last.is_file():
        raise ValueError(
            f"{run_dir_of(cfg)} already holds a run; pass --resume to continue it or set run.name"
        )
    return cfg, None


def _subset(dataset: Dataset, limit: int | None) -> Dataset:
    """An evenly spaced subset of at most ``limit`` samples (every object keeps some)."""
    n = len(dataset)  # type: ignore[arg-type]
    if limit is None or limit >= n:
        return dataset
    if limit < 1:
        raise ValueError(f"a sample limit must be positive, got {limit}")
    idx = np.unique(np.linspace(0, n - 1, limit).round().astype(np.int64)).tolist()
    sub = Subset(dataset, idx)
    sub.store = dataset.store  # type: ignore[attr-defined]  # the quick metrics read meshes
    return sub


def train(cfg: TrainConfig, *, resume: Path | None = None) -> FitResult:
    """Train S2HGrasp as ``cfg`` says (one process, or one rank of a torchrun job).

    stage "gsp_pretrain": only the completion loss (encoder + GSP head), the paper's
    pre-training; no grasp metrics. stage "full": the whole model; ``init_from`` (a GSP
    checkpoint) copies its encoder and GSP weights before the first step of a new run.
    """
    from s2hgrasp.data.dataset import S2HGDataset, collate_samples
    from s2hgrasp.engine.quick_metrics import QuickGraspMetrics
    from s2hgrasp.models.baselines import build_from_config, init_weights_for
    from s2hgrasp.sampling import is_grasp_generator

    if cfg.stage == "gsp_pretrain" and cfg.arch != "s2hgrasp":
        raise ValueError(f"stage gsp_pretrain is only for arch s2hgrasp, not {cfg.arch}")
    env = setup_distributed(device=cfg.run.device)
    try:
        d = cfg.data
        train_set = _subset(
            S2HGDataset(
                root=d.root,
                split=d.split,
                subset=d.train_part,
                grasps=d.grasps,
                seed=cfg.run.seed,
            ),
            d.max_train_samples,
        )
        val_set = _subset(
            S2HGDataset(root=d.root, split=d.split, subset=d.val_part), d.max_val_samples
        )
        n_cat = (
            train_set.dataset.n_categories
            if isinstance(train_set, Subset)
            else train_set.n_categories
        )  # type: ignore[attr-defined]
        if n_cat > cfg.model.num_categories:
            raise ValueError(
                f"the dataset has {n_cat} categories, model.num_categories is "
                f"{cfg.model.num_categories}"
            )
        seed_everything(cfg.run.seed)  # the same initial weights in every process and run
        model = build_from_config(cfg)
        if cfg.init_from is not None and resume is None:
            src = read_checkpoint(cfg.init_from)
            weights, prefixes = init_weights_for(cfg.arch, src.model)
            names = load_matching_weights(model, weights, prefixes=prefixes)
            if env.is_main:
                copied = f"copied {len(names)} tensors ({', '.join(prefixes)})"
                print(f"init_from {cfg.init_from}: {copied}")
        pretrain = cfg.stage == "gsp_pretrain"
        validator = None
        if not pretrain and cfg.run.val_metric_scenes > 0 and is_grasp_generator(model):
            validator = QuickGraspMetrics(
                val_set,
                num_scenes=cfg.run.val_metric_scenes,
                steps=cfg.run.val_steps,
                seed=cfg.run.seed,
            )
        return fit(
            cfg=cfg,
            model=model,
            train_set=train_set,
            env=env,
            val_set=val_set,
            validator=validator,
            resume=resume,
            stage_forward=_gsp_pretrain_forward if pretrain else None,
            find_unused_parameters=pretrain,
            collate_fn=collate_samples,
        )
    finally:
        teardown_distributed()


def _gsp_pretrain_forward(model: nn.Module, batch: Any) -> Any:
    return model.gsp_pretrain_losses(batch)
