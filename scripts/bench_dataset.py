"""Dataset load speed: samples/s through the torch DataLoader.

    python scripts/bench_dataset.py [--root data/built/small] [--samples 10000] [--workers 0 2]
        [--grasps closest all]

Without --root, a synthetic dataset of --samples rows in the real on-disk format is written to a
temporary folder first (``s2hgrasp.data.synthetic``). Each configuration is timed over
--epochs full shuffled passes through a DataLoader with ``collate_samples``, after one
uncounted warm-up batch (page cache, worker start-up). Goal: ≥ 2,000 samples/s on 2 cores,
10k samples.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

from s2hgrasp.cli import fail, main_wrapper


@dataclasses.dataclass(frozen=True)
class LoadSpeed:
    """One timed configuration: samples per second over ``epochs`` shuffled passes."""

    workers: int
    grasps: str
    batch_size: int
    samples: int
    seconds: float

    @property
    def samples_per_second(self) -> float:
        return self.samples / self.seconds


def bench_loader(
    *,
    root: str | Path,
    batch_size: int = 60,
    workers: int = 0,
    epochs: int = 1,
    seed: int = 0,
    grasps: str = "closest",
) -> LoadSpeed:
    """Time ``epochs`` shuffled passes through the whole dataset at ``root``."""
    import torch
    from torch.utils.data import DataLoader

    from s2hgrasp.data.dataset import S2HGDataset, collate_samples

    ds = S2HGDataset(root=root, grasps=grasps)  # type: ignore[arg-type]
    g = torch.Generator().manual_seed(seed)
    loader = DataLoader(
        ds,
        batch_size=batch_size,
        shuffle=True,
        num_workers=workers,
        collate_fn=collate_samples,
        generator=g,
        persistent_workers=workers > 0,
    )
    # One warm-up batch (page cache, worker start-up) is not counted.
    it = iter(loader)
    next(it)
    start = time.perf_counter()
    n = 0
    for _ in range(epochs):
        for batch in loader:
            n += len(batch)
    return LoadSpeed(
        workers=workers,
        grasps=grasps,
        batch_size=batch_size,
        samples=n,
        seconds=time.perf_counter() - start,
    )


@main_wrapper("bench_dataset.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--root", help="a built dataset (default: a synthetic one)")
    parser.add_argument("--samples", type=int, default=10_000, help="rows of the synthetic dataset")
    parser.add_argument("--batch-size", type=int, default=60)
    parser.add_argument("--workers", type=int, nargs="+", default=[0, 2])
    parser.add_argument("--epochs", type=int, default=1)
    parser.add_argument(
        "--grasps",
        nargs="+",
        choices=("closest", "all"),
        default=["closest", "all"],
        help="which grasp each sample carries (the paper's closest one, or a draw from all)",
    )
    args = parser.parse_args(argv)
    if args.root is not None and not Path(args.root).is_dir():
        fail(f"--root {args.root} is not a folder")
    from s2hgrasp.data.synthetic import synthetic_dataset

    with tempfile.TemporaryDirectory() as tmp:
        root = args.root
        if root is None:
            root = synthetic_dataset(root=tmp, n_samples=args.samples)
        print(
            f"{'grasps':>7} {'workers':>7} {'batch':>5} {'samples':>8} {'seconds':>8} "
            f"{'samples/s':>10}"
        )
        for grasps in args.grasps:
            for w in args.workers:
                r = bench_loader(
                    root=root,
                    batch_size=args.batch_size,
                    workers=w,
                    epochs=args.epochs,
                    grasps=grasps,
                )
                print(
                    f"{r.grasps:>7} {r.workers:>7} {r.batch_size:>5} {r.samples:>8} "
                    f"{r.seconds:>8.2f} {r.samples_per_second:>10.0f}"
                )
    return 0


if __name__ == "__main__":
    sys.exit(main())
