"""Training configuration: the dataclass tree behind ``scripts/train.py``.

Defaults are the paper's implementation details (S2HGrasp, CVPR 2024, Sec. 5 "Implementation
Details"): Adam, learning rate 1e-4 halved after epochs 100, 160 and 180, 200 epochs, batch 60,
and a GSP pre-training stage of 200 epochs before the whole model is trained. YAML files in
``configs/`` hold only what differs.

The training loop itself (``s2hgrasp.engine.train.fit``) needs only the sections ``data``,
``optim``, ``schedule`` and ``run``; it is typed against :class:`EngineSections` so that a test
can drive it with a tiny model and its own config dataclass carrying the same sections.
``TrainConfig`` adds the S2HGrasp model config, the stage and the GSP initialisation.

Saved configs (a run's ``config.yaml``, the config inside every checkpoint) carry
``config_version``. Version 1, the configs saved before the field existed, weighed the
penetration loss L_penetr in m², so the small configs stated λ_pe = 15 × 10⁴ = 1.5e5 (20 × 10⁴
on Object-S2HGD) to give it the paper's effect; version 2 measures L_penetr in cm², where the
paper's λ_pe = 15 / 20 is that same weight. :func:`upgrade_train_config` reads a version-1
dict as version 2 with the same effective weights, so old checkpoints train, resume and
validate as before; ``configs/s2hgrasp_view.yaml``, the base of every training config, states
version 2.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any, Literal, Protocol

from s2hgrasp.config import ConfigError
from s2hgrasp.models.baselines import Arch, BaselineConfig
from s2hgrasp.models.losses import M2_TO_CM2
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig

Stage = Literal["gsp_pretrain", "full"]


@dataclasses.dataclass
class DataConfig:
    """Where the built dataset lies and how it is batched.

    ``root`` is a directory written by the dataset builder (``scripts/build_dataset.py``);
    ``split`` picks its split file (View-S2HGD: "view", Object-S2HGD: "object").
    ``batch_size`` is per process: under DDP the effective batch is ``batch_size * world_size``.
    ``grasps``: the training target of a scene — "closest", the paper's one grasp per scene
    (the table-clear grasp closest to the object), or "all", a fresh draw from every
    table-clear grasp of the scene each epoch (many grasps per cloud). Validation always uses
    the closest one, so validation losses compare across the two.
    """

    root: Path = Path("data/built/s2hgd")
    split: Literal["view", "object"] = "view"
    train_part: Literal["train", "test"] = "train"
    val_part: Literal["train", "test"] = "test"
    batch_size: int = 60
    val_batch_size: int = 60
    num_workers: int = 0
    grasps: Literal["closest", "all"] = "closest"
    # Subsets for quick runs and tests; None keeps every sample.
    max_train_samples: int | None = None
    max_val_samples: int | None = None


@dataclasses.dataclass
class OptimConfig:
    """Optimizer (the paper: Adam, lr 1e-4)."""

    name: Literal["adam", "adamw"] = "adam"
    lr: float = 1e-4
    betas: tuple[float, float] = (0.9, 0.999)
    weight_decay: float = 0.0
    # Clip the global gradient norm to this value; None leaves gradients alone (the paper).
    grad_clip_norm: float | None = None


@dataclasses.dataclass
class ScheduleConfig:
    """Epoch budget and the step learning-rate schedule (lr × gamma after each milestone)."""

    epochs: int = 200
    milestones: tuple[int, ...] = (100, 160, 180)
    gamma: float = 0.5
    # Stop after this many optimizer steps in total (quick runs, tests); None runs all epochs.
    max_steps: int | None = None


@dataclasses.dataclass
class RunConfig:
    """Run directory, device, seeding, logging, checkpointing and validation cadence.

    The run directory is ``out_dir / name``; it holds ``config.yaml``, ``metrics.jsonl``,
    ``ckpt_last.pt`` and every ``keep_every_epochs``-th ``ckpt_epochNNNN.pt``.
    ``device: auto`` picks CUDA when available, else the CPU. ``num_threads: 0`` keeps torch's
    default intra-op thread count (one per core; under ``torchrun`` with several processes
    torchrun sets ``OMP_NUM_THREADS=1`` unless the caller sets it); ``num_threads: N`` uses N.

    ``ema_decay``: an exponential moving average of the weights (and buffers: BatchNorm
    statistics) is updated after every optimizer step, saved in each checkpoint and used for
    validation, export and sampling; 0 turns it off. Update n (from 0) uses the decay
    ``min(ema_decay, (1 + n) / (10 + n))`` (the ``num_updates`` warm-up of TensorFlow's
    ``ExponentialMovingAverage``), so a short run's average is not dominated by its
    initial weights. It never changes the trained weights themselves.

    ``lr_schedule``: ``constant`` keeps the learning rate of ``optim.lr`` between the epoch
    milestones of ``schedule`` (the paper's step schedule, stepped once per epoch);
    ``warmup_cosine`` sets it per optimizer step instead: a linear warm-up over
    ``warmup_steps`` steps to ``optim.lr``, then a half cosine to 0 at the end of
    ``schedule.epochs`` epochs (``schedule.max_steps`` stops a run early without resizing it);
    milestones are then unused.
    """

    name: str = "s2hgrasp"
    out_dir: Path = Path("runs")
    seed: int = 0
    device: str = "auto"
    num_threads: int = 0
    deterministic: bool = False
    log_every_steps: int = 20
    progress: bool = True
    tensorboard: bool = False
    ckpt_every_steps: int = 0  # 0: only at the end of each epoch
    keep_every_epochs: int = 50  # also keep ckpt_epochNNNN.pt every this many epochs; 0: never
    val_every_epochs: int = 10  # 0: no validation
    # Also validate every this many optimizer steps (0: only at epoch ends): the points of a
    # validation curve for runs of only a few long epochs.
    val_every_steps: int = 0
    # The quick metric subset: sample one grasp for this many validation scenes and score
    # contact and penetration depth against the object mesh (0: losses only).
    val_metric_scenes: int = 32
    val_steps: int = 20  # solver steps of that sampling (the model's solver, no guidance)
    ema_decay: float = 0.999
    lr_schedule: Literal["constant", "warmup_cosine"] = "constant"
    warmup_steps: int = 0


class EngineSections(Protocol):
    """What the training loop reads from a config: any dataclass with these sections."""

    data: DataConfig
    optim: OptimConfig
    schedule: ScheduleConfig
    run: RunConfig


@dataclasses.dataclass
class TrainConfig:
    """The whole training run of S2HGrasp.

    ``stage: gsp_pretrain`` trains only the Global Shape Perception (completion) loss, the
    paper's pre-training; ``stage: full`` trains the whole model and may start from a
    pre-trained GSP checkpoint (``init_from``), whose encoder and GSP weights are copied.
    """

    config_version: int = 2  # CONFIG_VERSION (module docstring)
    stage: Stage = "full"
    init_from: Path | None = None
    # arch: which network (S2HGrasp or a baseline of s2hgrasp.models.baselines); baseline: sizes.
    arch: Arch = "s2hgrasp"
    baseline: BaselineConfig = dataclasses.field(default_factory=BaselineConfig)
    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    model: S2HGraspConfig = dataclasses.field(default_factory=S2HGraspConfig)
    optim: OptimConfig = dataclasses.field(default_factory=OptimConfig)
    schedule: ScheduleConfig = dataclasses.field(default_factory=ScheduleConfig)
    run: RunConfig = dataclasses.field(default_factory=RunConfig)

    @classmethod
    def upgrade_dict(cls, data: dict[str, Any]) -> dict[str, Any]:
        """A saved config dict of any version as this version (``upgrade_train_config``)."""
        return upgrade_train_config(data)


CONFIG_VERSION = 2

# arch -> the λ_pe sections its training uses (``s2hgrasp.models.baselines.build_arch``).
_PENETRATION_WEIGHTS: dict[str, tuple[tuple[str, ...], ...]] = {
    "s2hgrasp": (("model", "loss"),),
    "pcn_dg": (("model", "loss"),),
    "graspcvae": (("baseline", "graspcvae", "loss"),),
    "pcn_gc": (("baseline", "graspcvae", "loss"),),
    "pcn": (),
}
_ALL_PENETRATION_WEIGHTS = (("model", "loss"), ("baseline", "graspcvae", "loss"))
_OLD_DEFAULT_PENETRATION = 15.0  # LossWeights / GraspCVAELossWeights, version 1 and 2


def upgrade_train_config(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` (a TrainConfig as a nested dict, as saved) as version ``CONFIG_VERSION``.

    No ``config_version``: version 1, λ_pe per m² of L_penetr and ``run.val_ddim_steps`` for
    ``run.val_steps``. The λ_pe that the run's arch
    trains with is divided by 10⁴ (the same effective weight per cm²). A λ_pe of a section the
    arch does not use had no effect; it is divided too, except the default 15 that every
    config carried there without stating it, which stays the default (so that a run resumes
    with the config it was started from). A version newer than this code, or not an integer,
    is a ConfigError. Returns a new dict; ``data`` is unchanged.
    """
    version = data.get("config_version", 1)
    if isinstance(version, bool) or not isinstance(version, int):
        raise ConfigError(f"config_version: expected an integer, got {version!r}")
    if not 1 <= version <= CONFIG_VERSION:
        raise ConfigError(
            f"config_version {version}: this s2hgrasp reads versions 1 to {CONFIG_VERSION}"
        )
    if version == CONFIG_VERSION:
        return data
    out = _deep_copy(data)
    used = _PENETRATION_WEIGHTS.get(str(out.get("arch", "s2hgrasp")), ())
    for path in _ALL_PENETRATION_WEIGHTS:
        node: Any = out
        for key in path:
            node = node.get(key) if isinstance(node, dict) else None
        if not isinstance(node, dict) or "penetration" not in node:
            continue
        old = float(node["penetration"])
        if path in used or old != _OLD_DEFAULT_PENETRATION:
            node["penetration"] = old / M2_TO_CM2
    run = out.get("run")
    if isinstance(run, dict) and "val_ddim_steps" in run:  # version 1's name of run.val_steps
        run["val_steps"] = run.pop("val_ddim_steps")
    out["config_version"] = CONFIG_VERSION
    return out


def run_dir_of(cfg: EngineSections) -> Path:
    """The run directory ``cfg.run.out_dir / cfg.run.name``."""
    return Path(cfg.run.out_dir) / cfg.run.name


def config_from_dict(cls: type[Any], data: dict[str, Any], overrides: tuple[str, ...] = ()) -> Any:
    """Rebuild a config dataclass from a plain dict (a checkpoint's), strictly, plus overrides.

    A class with an ``upgrade_dict`` classmethod (``TrainConfig``) first brings a dict saved by
    an older version up to date; the overrides then apply to the current version."""
    from s2hgrasp.config.core import apply_overrides, from_dict

    upgrade = getattr(cls, "upgrade_dict", None)
    if upgrade is not None:
        data = upgrade(data)
    data = apply_overrides(_deep_copy(data), overrides)
    return from_dict(cls, data)


def _deep_copy(data: Any) -> Any:
    if isinstance(data, dict):
        return {k: _deep_copy(v) for k, v in data.items()}
    if isinstance(data, list):
        return [_deep_copy(v) for v in data]
    return data
