"""Paired difference of two methods' metrics on the same scenes, with bootstrap intervals.

    python scripts/compare_methods.py A_DIR:METHOD_A B_DIR:METHOD_B \
        [--metric penetration_volume_cm3 --metric displacement_cm ...] [--samples 5000] [--seed 0]

Each side is an ``eval.py`` output directory (or its ``grasps.csv``) and a method name in it,
joined by the last ``:``. The first grasp of each scene is scored, as in the paper's tables;
scenes both sides hold are paired by (object, pose, view). For each metric it prints the mean
of A − B and two 95 % percentile-bootstrap intervals of it: resampling scenes, and resampling
whole objects (the scenes of one object are not independent draws, so this interval is the
one to read on a split of unseen objects). Bad input exits with status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from s2hgrasp.cli import check_eval_csv, fail, main_wrapper

METRICS = ("penetration_depth_cm", "penetration_volume_cm3", "displacement_cm")


def _side(text: str) -> tuple[Path, str]:
    path, sep, method = text.rpartition(":")
    if not sep or not path or not method:
        fail(f"{text!r}: expected DIR:METHOD")
    return check_eval_csv(path), method


@main_wrapper("compare_methods.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", help="DIR:METHOD, the first side (A of A − B)")
    parser.add_argument("b", help="DIR:METHOD, the second side")
    parser.add_argument(
        "--metric", action="append", help=f"a metric (default: {', '.join(METRICS)})"
    )
    parser.add_argument("--samples", type=int, default=5000, help="bootstrap resamples")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    sides = [_side(args.a), _side(args.b)]
    if args.samples < 100:
        fail(f"--samples must be >= 100, got {args.samples}")
    metrics = args.metric or list(METRICS)
    import numpy as np

    from s2hgrasp.evaluation.paired import paired_intervals
    from s2hgrasp.evaluation.records import read_records_csv
    from s2hgrasp.metrics import GraspMetrics

    known = {f.name for f in dataclasses.fields(GraspMetrics)}
    unknown = [m for m in metrics if m not in known]
    if unknown:
        fail(f"--metric: unknown {', '.join(unknown)} (one of {', '.join(sorted(known))})")
    by_key = []
    for path, method in sides:
        rows = [r for r in read_records_csv(path) if r.method == method and r.grasp == 0]
        if not rows:
            fail(f"{path}: no method {method!r}")
        by_key.append({(r.object_id, r.pose_id, r.view_id): r for r in rows})
    keys = sorted(set(by_key[0]) & set(by_key[1]))
    if not keys:
        fail("the two sides share no scene")
    objects = {o: i for i, o in enumerate(sorted({k[0] for k in keys}))}
    rng = np.random.default_rng(args.seed)
    print(f"{len(keys)} paired scenes of {len(objects)} objects; A − B, 95% bootstrap intervals")
    for metric in metrics:
        pairs = [
            (getattr(by_key[0][k].metrics, metric), getattr(by_key[1][k].metrics, metric), k[0])
            for k in keys
        ]
        pairs = [(a, b, o) for a, b, o in pairs if a is not None and b is not None]
        if not pairs:
            print(f"{metric}: not computed on both sides")
            continue
        d = np.array([float(a) - float(b) for a, b, _ in pairs])
        obj = np.array([objects[o] for _, _, o in pairs])
        (lo_s, hi_s), (lo_o, hi_o) = paired_intervals(
            d, obj, samples=args.samples, rng=rng, num_groups=len(objects)
        )
        print(
            f"{metric}: {d.mean():+.3f} (scenes {lo_s:+.3f} to {hi_s:+.3f}; "
            f"objects {lo_o:+.3f} to {hi_o:+.3f}; n {len(d)})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
