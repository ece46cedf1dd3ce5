"""``--shard K/N``: the one convention for splitting long jobs over a cluster array.

Shards are numbered from 0, like SLURM array task ids and torchrun ranks: ``0/4`` … ``3/4``.
Shard K takes the work items whose position in the job's deterministic order is ≡ K (mod N),
so the union of all N shards is exactly the unsharded job.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import TypeVar

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Shard:
    index: int = 0
    count: int = 1

    def __post_init__(self) -> None:
        if self.count < 1 or not 0 <= self.index < self.count:
            raise ValueError(
                f"--shard {self.index}/{self.count}: need 0 <= K < N (shards are numbered from 0)"
            )

    @classmethod
    def parse(cls, text: str | None) -> Shard:
        """ "K/N" -> Shard; None or "" -> the whole job. One-line ValueError otherwise."""
        if not text:
            return cls()
        try:
            k_str, n_str = text.split("/")
            k, n = int(k_str), int(n_str)
        except ValueError:
            raise ValueError(f"--shard must look like K/N (e.g. 0/4), got {text!r}") from None
        return cls(k, n)

    def take(self, items: Sequence[T]) -> list[T]:
        """The items of this shard, in their original order."""
        return [x for i, x in enumerate(items) if i % self.count == self.index]

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"
