"""Paired difference of two score_example.py runs on the same scenes, with bootstrap intervals.

    python scripts/compare_scores.py A.csv B.csv [--mode refined] [--metric depth_cm ...]
        [--samples 5000] [--seed 0]

Each side is a ``scripts/score_example.py --csv`` file. Rows are paired by (mode, camera,
scene); ``--mode`` keeps one guidance mode. For each metric (a column of the CSV) it prints
both means, the mean of A − B and two 95 % percentile-bootstrap intervals of it: resampling
the paired rows, and resampling whole objects (the rows of one object seen from several
cameras are not independent draws, so that interval is the one to read with ``--cameras``).
Metrics that are not numbers in every paired row (displacement without ``--sim``) are skipped
with a note. Bad input exits with status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from s2hgrasp.cli import check_input_file, fail, main_wrapper

KEY = ("mode", "camera", "scene")
METRICS = ("depth_cm", "volume_cm3", "contact_pct", "three_tips_pct", "displacement_cm")


def read_scores(path: Path, *, mode: str | None) -> dict[tuple[str, str, str], dict[str, str]]:
    """The rows of one ``--csv`` file keyed by (mode, camera, scene), of ``mode`` if given."""
    with open(path, newline="") as fh:
        reader = csv.DictReader(fh)
        missing = [k for k in KEY if k not in (reader.fieldnames or ())]
        if missing:
            fail(f"{path}: not a score_example.py --csv file (no column {', '.join(missing)})")
        rows = list(reader)
    out: dict[tuple[str, str, str], dict[str, str]] = {}
    for row in rows:
        key = tuple(row[k] for k in KEY)
        if key in out:
            fail(f"{path}: the row {key} appears twice")
        if mode is None or row["mode"] == mode:
            out[key] = row
    return out


@main_wrapper("compare_scores.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("a", help="score_example.py --csv file, the first side (A of A − B)")
    parser.add_argument("b", help="the second side")
    parser.add_argument("--mode", help="keep one guidance mode (default: pair every mode)")
    parser.add_argument(
        "--metric", action="append", help=f"a column (default: {', '.join(METRICS)})"
    )
    parser.add_argument("--samples", type=int, default=5000, help="bootstrap resamples")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.samples < 100:
        fail(f"--samples must be >= 100, got {args.samples}")
    a = read_scores(check_input_file(args.a, what="A"), mode=args.mode)
    b = read_scores(check_input_file(args.b, what="B"), mode=args.mode)
    keys = sorted(set(a) & set(b))
    if not keys:
        fail(f"no (mode, camera, scene) row is in both {args.a} and {args.b}")
    metrics = args.metric or list(METRICS)
    columns = set(next(iter(a.values()))) & set(next(iter(b.values())))
    unknown = [m for m in metrics if m not in columns]
    if unknown:
        fail(f"--metric: no column {', '.join(unknown)} in both files")
    import numpy as np

    from s2hgrasp.evaluation.paired import paired_intervals

    objects_of = np.unique([k[2] for k in keys], return_inverse=True)[1]
    print(
        f"{len(keys)} paired rows ({len(set(a) - set(b))} only in A, {len(set(b) - set(a))} only "
        f"in B), {len({k[2] for k in keys})} objects"
    )
    print(
        f"{'metric':16s} {'A':>9s} {'B':>9s} {'A - B':>9s} {'95% CI, rows':>20s} "
        f"{'95% CI, objects':>20s}"
    )
    for name in metrics:
        try:
            va = np.array([float(a[k][name]) for k in keys])
            vb = np.array([float(b[k][name]) for k in keys])
        except (TypeError, ValueError):  # TypeError: a short row (DictReader fills in None)
            fail(f"column {name}: a value that is not a number, or a row that is cut short")
        if not (np.isfinite(va).all() and np.isfinite(vb).all()):
            print(f"{name:16s} skipped: not a number in every paired row")
            continue
        rows, objects = paired_intervals(
            va - vb, objects_of, samples=args.samples, rng=np.random.default_rng(args.seed)
        )
        by_rows = f"{rows[0]:.3f} to {rows[1]:.3f}"
        by_objects = f"{objects[0]:.3f} to {objects[1]:.3f}"
        print(
            f"{name:16s} {va.mean():9.3f} {vb.mean():9.3f} {(va - vb).mean():9.3f} "
            f"{by_rows:>20s} {by_objects:>20s}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
