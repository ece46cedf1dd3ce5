"""How an evaluation's grasps depend on the test camera: its scenes binned by camera distance
and by elevation.

    python scripts/diagnose_cameras.py EVAL_DIR [--method NAME ...] [--bins 3]

EVAL_DIR is an ``scripts/eval.py`` output folder of a dataset split (its ``grasps.csv`` and
``summary.json``; the dataset must be on disk). Each scene's camera is placed from what the
view itself holds (``s2hgrasp.scenes.cameras.viewpoint``): its distance from the centroid of
the observed object points and its elevation above the table plane. For each method (every one
in the CSV unless ``--method`` names some), the first grasp of each scene, as in the paper's
tables, is scored per bin of equal scene counts, sorted by each camera quantity: penetration
depth and volume, displacement, contact, table-clear and three-fingertip contact; then the
correlation of depth, of displacement and of contact with each quantity. Rows alike from bin
to bin say that the grasps do not depend on where the camera stood. Bad input exits with
status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse

from s2hgrasp.cli import check_eval_csv, check_eval_dataset, fail, main_wrapper

QUANTITIES = (
    ("distance", "camera distance (m)", "{:.2f}"),
    ("elevation", "elevation (°)", "{:.0f}"),
)


def _column(records, name: str):
    """One metric of the records as a float array, NaN where it was not computed."""
    import numpy as np

    values = (getattr(r.metrics, name) for r in records)
    return np.array([np.nan if v is None else float(v) for v in values])


@main_wrapper("diagnose_cameras.py")
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("eval_dir", help="an eval.py output folder (grasps.csv, summary.json)")
    p.add_argument("--method", action="append", help="a method to report (repeat; default: all)")
    p.add_argument("--bins", type=int, default=3, help="bins of equal scene counts (default 3)")
    args = p.parse_args(argv)
    csv_path = check_eval_csv(args.eval_dir)
    root = csv_path.parent
    if args.bins < 1:
        fail(f"--bins must be >= 1, got {args.bins}")
    scenes = check_eval_dataset(root)

    import numpy as np

    from s2hgrasp.evaluation.records import chosen_methods, read_records_csv
    from s2hgrasp.evaluation.report import correlation, summarize_records
    from s2hgrasp.evaluation.scenes import open_scene_set, records_scenes
    from s2hgrasp.scenes.cameras import viewpoint

    records = [r for r in read_records_csv(csv_path) if r.grasp == 0]
    try:
        methods = chosen_methods([r.method for r in records], args.method)
        loaded = records_scenes(open_scene_set(scenes), records)
    except (ValueError, KeyError, OSError) as exc:
        fail(f"{root}: {exc}")
    cameras: dict[int, dict[str, float]] = {}
    for i, s in loaded.items():
        distance, elevation = viewpoint(
            object_points=s.points[s.point_labels == 1], table_plane=s.table_plane
        )
        cameras[i] = {"distance": distance, "elevation": elevation}

    head = (
        "| scenes | depth (cm) | volume (cm³) | displacement (cm) | contact (%) | "
        "table-clear (%) | ≥ 3 fingertips (%) |"
    )
    for method in methods:
        mine = sorted((r for r in records if r.method == method), key=lambda r: r.scene)
        print(f"\n## {method} ({len(mine)} scenes)")
        depth, disp, touch = (
            _column(mine, name) for name in ("penetration_depth_cm", "displacement_cm", "contact")
        )
        for key, label, fmt in QUANTITIES:
            values = np.array([cameras[r.scene][key] for r in mine])
            order = np.argsort(values, kind="stable")
            print(f"\n| {label} {head}\n|---|---|---|---|---|---|---|---|")
            for part in np.array_split(order, min(args.bins, len(mine))):
                s = summarize_records(method, [mine[j] for j in part])
                lo, hi = (fmt.format(v) for v in (values[part].min(), values[part].max()))
                print(
                    f"| {lo}–{hi} | {len(part)} | {s.penetration_depth_cm:.2f} | "
                    f"{s.penetration_volume_cm3:.2f} | {s.displacement_mean_cm:.2f} | "
                    f"{s.contact_ratio_percent:.1f} | {s.table_clear_percent:.1f} | "
                    f"{s.fingertips3_percent:.1f} |"
                )
            cells = []
            for name, metric in (("depth", depth), ("displacement", disp), ("contact", touch)):
                ok = np.isfinite(metric)
                cells.append(f"{name} {correlation(values[ok], metric[ok]):+.2f}")
            print(f"\ncorrelation with {key}: {', '.join(cells)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
