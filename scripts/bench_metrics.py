"""Benchmark the metric protocol: seconds per grasp for each metric and all together.

    python scripts/bench_metrics.py [--grasps 100] [--objects 10] [--workers 2] [--reference 5]

Prints a table (wall clock amortized over the grasps; see s2hgrasp.metrics.benchmark).
"""

from __future__ import annotations

import argparse

from s2hgrasp.metrics.benchmark import format_table, make_case, run_benchmark


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=100)
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--reference", type=int, default=5, help="grasps for the per-sample run")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    case = make_case(num_grasps=args.grasps, num_objects=args.objects, seed=args.seed)
    print(f"{args.grasps} grasps on {args.objects} objects, {args.workers} workers")
    print(f"hand: {case.hand_source} ({len(case.hand_faces)} triangles)")
    print(f"objects: {case.object_source}")
    rows = run_benchmark(case, workers=args.workers, reference_grasps=args.reference)
    print(format_table(rows, workers=args.workers))


if __name__ == "__main__":
    main()
