"""Benchmark the hand layer's forward pass (hands/s) for B = 1, 64, 1024, CPU and CUDA.

python scripts/bench_hand.py [--mano PATH] [--hand open|PATH] [--batch-sizes 1 64 1024]
    [--threads N] [--cpu-only]

Timing protocol: random β ~ N(0, 1), θ ~ 0.3 N(0, 1), R ~ N(0, 1), T ~ 0.1 N(0, 1); one
warm-up call, then repeated calls under ``torch.inference_mode`` until at least
``min_seconds`` have passed; the median call time gives hands/s = B / median (the fastest
call is reported too, as a bound less sensitive to other load, and the process CPU time
per call, which excludes time spent waiting for a core on a busy machine). On CUDA every
call is synchronised.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from s2hgrasp.cli import check_input_file, fail, main_wrapper

if TYPE_CHECKING:
    from s2hgrasp.hand.layer import HandLayer


@dataclass
class BenchRow:
    """One timing: a model, a device and a batch size."""

    model: str
    device: str
    batch_size: int
    num_vertices: int
    ms_per_call: float  # median
    hands_per_s: float  # from the median
    best_ms_per_call: float  # fastest call: less sensitive to other load on the machine
    cpu_ms_per_call: float  # median process CPU time (all threads): excludes waiting for a core


def benchmark_forward(
    hand: HandLayer,
    *,
    batch_sizes: tuple[int, ...] = (1, 64, 1024),
    min_seconds: float = 1.0,
    min_calls: int = 5,
    seed: int = 0,
) -> list[BenchRow]:
    """Time ``hand(...)`` on the layer's device for each batch size."""
    import torch

    device = hand.device
    g = torch.Generator().manual_seed(seed)
    rows = []
    for B in batch_sizes:
        if B < 1:
            raise ValueError(f"batch sizes must be >= 1, got {B}")
        inputs = {
            "betas": torch.randn(B, 10, generator=g),
            "hand_pose": 0.3 * torch.randn(B, 45, generator=g),
            "global_orient": torch.randn(B, 3, generator=g),
            "transl": 0.1 * torch.randn(B, 3, generator=g),
        }
        inputs = {k: v.to(device=device, dtype=hand.dtype) for k, v in inputs.items()}
        times, cpu_times = [], []
        with torch.inference_mode():
            hand(**inputs)
            start = time.perf_counter()
            while len(times) < min_calls or time.perf_counter() - start < min_seconds:
                t0, c0 = time.perf_counter(), time.process_time()
                hand(**inputs)
                if device.type == "cuda":
                    torch.cuda.synchronize(device)
                times.append(time.perf_counter() - t0)
                cpu_times.append(time.process_time() - c0)
        median = statistics.median(times)
        rows.append(
            BenchRow(
                model=hand.name,
                device=str(device),
                batch_size=B,
                num_vertices=hand.num_vertices,
                ms_per_call=1e3 * median,
                hands_per_s=B / median,
                best_ms_per_call=1e3 * min(times),
                cpu_ms_per_call=1e3 * statistics.median(cpu_times),
            )
        )
    return rows


def format_table(rows: list[BenchRow]) -> str:
    """A fixed-width text table of benchmark rows."""
    header = (
        f"{'model':<14} {'device':<8} {'V':>6} {'B':>6} {'ms/call':>10} {'hands/s':>12} "
        f"{'best ms':>10} {'best hands/s':>13} {'cpu ms':>10}"
    )
    lines = [header, "-" * len(header)]
    for r in rows:
        lines.append(
            f"{r.model:<14} {r.device:<8} {r.num_vertices:>6} {r.batch_size:>6} "
            f"{r.ms_per_call:>10.3f} {r.hands_per_s:>12,.0f} "
            f"{r.best_ms_per_call:>10.3f} {r.batch_size / r.best_ms_per_call * 1e3:>13,.0f} "
            f"{r.cpu_ms_per_call:>10.3f}"
        )
    return "\n".join(lines)


@main_wrapper("bench_hand.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hand", default="open", help="'open' or a MANO-format .pkl/.npz")
    parser.add_argument("--mano", type=Path, default=None, help="also time this MANO file")
    parser.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 64, 1024])
    parser.add_argument("--min-seconds", type=float, default=1.0)
    parser.add_argument("--cpu-only", action="store_true", help="skip CUDA even if present")
    parser.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    args = parser.parse_args(argv)
    if args.threads is not None and args.threads < 1:
        fail(f"--threads must be >= 1, got {args.threads}")
    if args.hand != "open":
        check_input_file(args.hand, what="hand model file")
    if args.mano is not None:
        check_input_file(args.mano, what="hand model file")
    import torch

    from s2hgrasp.hand import load_hand

    if args.threads is not None:
        torch.set_num_threads(args.threads)
    models = [args.hand] + ([args.mano] if args.mano is not None else [])
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() and not args.cpu_only else [])
    print(f"torch {torch.__version__}, {torch.get_num_threads()} CPU threads")
    rows = []
    for model in models:  # HandModelError is a ValueError: one line, status 2
        for device in devices:
            hand = load_hand(model, device=device)
            rows += benchmark_forward(
                hand, batch_sizes=tuple(args.batch_sizes), min_seconds=args.min_seconds
            )
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
