"""Training engine: the loop, the one checkpoint format, DDP helpers, logs and configs.

``python scripts/train.py --config configs/NAME.yaml [key=value ...]`` calls :func:`train`;
:func:`fit` is the model-agnostic loop behind it; :func:`load_checkpoint` rebuilds a model
from a checkpoint alone (for evaluation and sampling).
"""

from s2hgrasp.engine.checkpoint import (
    Checkpoint,
    LoadedCheckpoint,
    TrainState,
    load_checkpoint,
    read_checkpoint,
    save_checkpoint,
)
from s2hgrasp.engine.config import (
    DataConfig,
    OptimConfig,
    RunConfig,
    ScheduleConfig,
    TrainConfig,
    run_dir_of,
)
from s2hgrasp.engine.distributed import DistEnv, setup_distributed, teardown_distributed
from s2hgrasp.engine.train import FitResult, fit, resolve_run, train

__all__ = [
    "Checkpoint",
    "DataConfig",
    "DistEnv",
    "FitResult",
    "LoadedCheckpoint",
    "OptimConfig",
    "RunConfig",
    "ScheduleConfig",
    "TrainConfig",
    "TrainState",
    "fit",
    "load_checkpoint",
    "read_checkpoint",
    "resolve_run",
    "run_dir_of",
    "save_checkpoint",
    "setup_distributed",
    "teardown_distributed",
    "train",
]
