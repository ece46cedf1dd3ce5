"""Process groups, devices and samplers for single-process and ``torchrun`` / DDP training.

Launch several processes with ``torchrun --nproc_per_node K scripts/train.py ...`` (add
``--nnodes``/``--rdzv_endpoint`` for several nodes). torchrun sets ``RANK``, ``LOCAL_RANK`` and
``WORLD_SIZE``; :func:`setup_distributed` reads them and joins the group with the NCCL backend
on GPUs and gloo on the CPU. Without those variables everything runs as one process.

Only rank 0 writes files (config, log, checkpoints); every rank draws its own random numbers
(seed + rank) and sees its own shard of every epoch through :class:`ResumableDistributedSampler`,
which is torch's ``DistributedSampler`` (same permutation from ``seed + epoch``, same split) that
can also start part-way into an epoch, so that a mid-epoch checkpoint resumes exactly.
"""

from __future__ import annotations

import dataclasses
import os
import random
from collections.abc import Iterator, Sized
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch.utils.data import Sampler
from torch.utils.data.distributed import DistributedSampler

from s2hgrasp.devices import resolve_device


@dataclasses.dataclass
class DistEnv:
    """This process's place in the job."""

    rank: int = 0
    local_rank: int = 0
    world_size: int = 1
    device: torch.device = dataclasses.field(default_factory=lambda: torch.device("cpu"))

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def is_distributed(self) -> bool:
        return self.world_size > 1


def setup_distributed(*, device: str = "auto") -> DistEnv:
    """Join the process group when launched by torchrun; a single-process env otherwise."""
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    dev = resolve_device(device, local_rank=local_rank)
    if world_size > 1 and not dist.is_initialized():
        if dev.type == "cuda":
            torch.cuda.set_device(dev)
        backend = "nccl" if dev.type == "cuda" else "gloo"
        dist.init_process_group(backend=backend, rank=rank, world_size=world_size)
    return DistEnv(rank=rank, local_rank=local_rank, world_size=world_size, device=dev)


def teardown_distributed() -> None:
    if dist.is_initialized():
        dist.destroy_process_group()


def barrier(env: DistEnv) -> None:
    if env.is_distributed:
        dist.barrier()


def all_reduce_sums(values: dict[str, float], env: DistEnv) -> dict[str, float]:
    """Sum each named number over all ranks (every rank must pass the same keys)."""
    if not env.is_distributed or not values:
        return dict(values)
    keys = sorted(values)
    buf = torch.tensor([float(values[k]) for k in keys], dtype=torch.float64, device=env.device)
    dist.all_reduce(buf, op=dist.ReduceOp.SUM)
    return dict(zip(keys, buf.tolist(), strict=True))


def gather_objects(obj: Any, env: DistEnv) -> list[Any]:
    """Every rank's ``obj`` (picklable), in rank order, on every rank."""
    if not env.is_distributed:
        return [obj]
    out: list[Any] = [None] * env.world_size
    dist.all_gather_object(out, obj)
    return out


def broadcast_object(obj: Any, env: DistEnv) -> Any:
    """Rank 0's ``obj`` on every rank."""
    if not env.is_distributed:
        return obj
    box = [obj]
    dist.broadcast_object_list(box, src=0)
    return box[0]


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch (CPU and every GPU)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


class ResumableDistributedSampler(DistributedSampler):
    """``DistributedSampler`` that can skip the first samples of this rank's share of an epoch.

    ``set_epoch(e)`` chooses the permutation (from ``seed + e``, as torch does);
    ``set_start(k)`` skips this rank's first ``k`` indices of that epoch, for resuming a
    checkpoint taken after ``k / batch_size`` batches. ``set_epoch`` resets the skip to 0.
    Works with ``num_replicas=1`` for single-process runs.
    """

    def __init__(
        self,
        dataset: Sized,
        *,
        num_replicas: int,
        rank: int,
        shuffle: bool = True,
        seed: int = 0,
        drop_last: bool = True,
    ) -> None:
        super().__init__(
            dataset,  # type: ignore[arg-type]
            num_replicas=num_replicas,
            rank=rank,
            shuffle=shuffle,
            seed=seed,
            drop_last=drop_last,
        )
        self.start = 0

    def set_epoch(self, epoch: int) -> None:
        super().set_epoch(epoch)
        self.start = 0

    def set_start(self, start: int) -> None:
        if not 0 <= start <= self.num_samples:
            raise ValueError(f"sampler start {start} outside [0, {self.num_samples}]")
        self.start = start

    def __iter__(self) -> Iterator[int]:
        indices = list(super().__iter__())
        return iter(indices[self.start :])

    def __len__(self) -> int:
        return self.num_samples - self.start


class ShardSampler(Sampler[int]):
    """Indices ``rank, rank + world, ...`` in order: an evaluation shard with no padding."""

    def __init__(self, length: int, *, num_replicas: int, rank: int) -> None:
        self.indices = list(range(rank, length, num_replicas))

    def __iter__(self) -> Iterator[int]:
        return iter(self.indices)

    def __len__(self) -> int:
        return len(self.indices)
