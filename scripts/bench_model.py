"""Benchmark the S2HGrasp networks: encoders (vs. a yanx27-style PointNet++), training, sampling.

    python scripts/bench_model.py [--device cpu|cuda|auto] [--batch-size 32] [--repeats 3]
                                  [--no-reference] [--threads N] [--parts solvers]

Prints a table (seconds per call and rates). On CPU it times "cpu"; with --device auto it also
times CUDA when present.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from s2hgrasp.hand import load_hand
from s2hgrasp.models.bench import format_table, run_benchmark


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", choices=["cpu", "cuda", "auto"], default="auto")
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--num-points", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-reference", action="store_true", help="skip the slow yanx27-style stack")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--hand", default="open", help='"open" or a MANO-format file')
    ap.add_argument(
        "--parts",
        default="encoders,train,sample,solvers",
        help="comma list of encoders,train,sample,solvers (solvers: the denoiser step with the "
        "scene memory shared vs repeated per grasp, and DDIM 50 vs DPM-Solver++ 10 for 16 grasps)",
    )
    args = ap.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    if args.device == "cuda" and not torch.cuda.is_available():
        print("error: --device cuda but CUDA is not available", file=sys.stderr)
        return 2
    devices = ["cpu", "cuda"] if args.device == "auto" else [args.device]
    devices = [d for d in devices if d == "cpu" or torch.cuda.is_available()]
    try:
        hand = load_hand("open" if args.hand == "open" else Path(args.hand))
    except (ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rows = []
    for d in devices:
        rows += run_benchmark(
            device=torch.device(d),
            hand=hand,
            batch_size=args.batch_size,
            num_points=args.num_points,
            repeats=args.repeats,
            include_reference=not args.no_reference,
            parts=tuple(p.strip() for p in args.parts.split(",")),
            report=lambda r: print(
                f"  measured: {r.name} [{r.device}] {r.seconds:.3f} s", flush=True
            ),
        )
    print(f"torch {torch.__version__}, CPU threads {torch.get_num_threads()}")
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
