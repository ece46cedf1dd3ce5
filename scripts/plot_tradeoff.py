"""Plot the penetration-volume vs displacement trade-off of methods from several evaluations.

    python scripts/plot_tradeoff.py outputs/eval/A outputs/eval/B ... --out tradeoff.png \
        [--method NAME --method NAME ...] [--title TEXT]

Each argument is an ``eval.py`` output directory (or its ``grasps.csv``); the methods of all of
them go into one plot (the layout of the ``tradeoff.png`` that ``eval.py`` writes per run: one
large marker per method, small ones per category). A method name that several directories
hold is taken from the first and skipped in the others (a note says so): runs that share a
column, such as GT or a baseline evaluated again beside a new model, score the same scenes.
Compare directories of the same split and scenes only. ``--method`` (repeated) keeps the named
methods, in that order. Bad input exits with status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_eval_csv, check_writable_dir, fail, main_wrapper


@main_wrapper("plot_tradeoff.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("evals", nargs="+", help="eval.py output directories or grasps.csv files")
    parser.add_argument("--out", required=True, help="PNG path")
    parser.add_argument(
        "--method", action="append", help="a method to keep (repeat it; plot order)"
    )
    parser.add_argument("--title", default="Penetration volume vs. simulation displacement")
    args = parser.parse_args(argv)
    paths = [check_eval_csv(a) for a in args.evals]
    out = Path(args.out)
    check_writable_dir(out.parent, what="--out")

    from s2hgrasp.evaluation.records import chosen_methods, methods_in_order, read_records_csv
    from s2hgrasp.evaluation.report import summarize_all, summarize_by_category
    from s2hgrasp.viz.tradeoff import plot_tradeoff

    records, taken = [], set()
    for path in paths:
        mine = read_records_csv(path)
        names = methods_in_order(mine)
        for name in names:
            if name in taken:
                print(f"note: {name!r} of {path} skipped (taken from an earlier directory)")
        records.extend(r for r in mine if r.method not in taken)
        taken.update(names)
    if args.method:
        try:
            wanted = chosen_methods([r.method for r in records], args.method)
        except ValueError as exc:
            fail(str(exc))
        order = {m: i for i, m in enumerate(wanted)}
        records = sorted((r for r in records if r.method in order), key=lambda r: order[r.method])
    summaries = summarize_all(records)
    written = plot_tradeoff(
        summaries=summaries,
        by_category=summarize_by_category(records),
        path=out,
        title=args.title,
    )
    if written is None:
        fail("no method has both a penetration volume and a displacement")
    for name, s in summaries.items():
        print(
            f"{name}: volume {s.penetration_volume_cm3:.2f} cm³, displacement "
            f"{s.displacement_mean_cm:.2f} cm"
        )
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
