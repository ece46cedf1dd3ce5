"""Benchmark the hand layer's forward pass (hands/s) for B = 1, 64, 1024, CPU and CUDA.

python scripts/bench_hand.py [--mano PATH] [--hand open|PATH] [--batch-sizes 1 64 1024]
    [--threads N] [--cpu-only]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_input_file, fail, main_wrapper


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
    from s2hgrasp.hand.bench import benchmark_forward, format_table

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
