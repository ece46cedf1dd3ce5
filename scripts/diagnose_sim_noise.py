"""How much one grasp's simulation displacement depends on sub-millimetre detail: an
evaluation's grasps simulated again with the hand shifted rigidly.

    python scripts/diagnose_sim_noise.py EVAL_DIR [--method NAME ...] [--shifts 0.5,1,3]
        [--every 1] [--seed 0] [--workers 2] [--out shifts.csv] [--plot shifts.png]

EVAL_DIR is an ``scripts/eval.py`` output folder of a dataset split (its ``grasps.csv`` and
``summary.json``; the dataset must be on disk). For each method (every one in the CSV unless
``--method`` names some), the first grasp of each scene, as in the paper's tables, is simulated
with the protocol of ``s2hgrasp.metrics`` (hand fixed, the object under gravity along the
table normal) once as recorded, to check that the CSV's displacement is reproduced, then once
per ``--shifts`` entry with every hand vertex moved by that many millimetres along a random
direction (uniform on the sphere, one per grasp and shift, from ``--seed``). The hands are
rebuilt from the CSV's 61-vectors by the hand layer in float32 batches of 256, in CSV order, as
``eval.py`` builds them in batches: the simulation can turn on float rounding (a grasp whose
vertices moved by 0.1 µm between a batched and a single forward pass moved its object 12.5 cm
instead of 3.0), so the first line says how far the re-simulation is from the CSV. Per method and
shift it prints the mean displacement, the share of grasps that keep the object within 2 cm,
the rank correlation of each grasp's displacement with its unshifted one, the share of grasps
whose verdict (kept or not) is unchanged, and the share of the kept ones still kept
(``s2hgrasp.evaluation.holding.shift_agreement``). ``--out`` writes every simulated grasp
(method, scene, shift, direction, displacement) to a CSV; ``--plot`` draws each grasp's
displacement before against after, one panel per method (``s2hgrasp.viz.sim_noise``).

A shift of a millimetre is well inside what a generator that sees one view can know of the
object's surface; where it changes whether a grasp holds, no ranking of grasps by an estimate
of the object can tell the holding ones apart. It reads the true meshes: an analysis of results,
never an input of a generator. Bad input exits with status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import csv
import io
from pathlib import Path

from s2hgrasp.cli import (
    check_eval_csv,
    check_eval_dataset,
    check_writable_dir,
    fail,
    main_wrapper,
)

OUT_COLUMNS = ("method", "scene", "object_id", "shift_mm", "dx", "dy", "dz", "displacement_cm")


def _shifts(text: str) -> list[float]:
    try:
        values = [float(t) for t in text.split(",") if t.strip()]
    except ValueError:
        fail(f"--shifts must be comma-separated millimetres, got {text!r}")
    if not values or any(not 0 < v <= 20 for v in values):
        fail(f"--shifts must be millimetres in (0, 20], got {text!r}")
    return values


@main_wrapper("diagnose_sim_noise.py")
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("eval_dir", help="an eval.py output folder (grasps.csv, summary.json)")
    p.add_argument("--method", action="append", help="a method to report (repeat; default: all)")
    p.add_argument("--shifts", default="0.5,1,3", help="shift lengths in mm (default 0.5,1,3)")
    p.add_argument("--every", type=int, default=1, help="use every N-th scene (speed)")
    p.add_argument("--seed", type=int, default=0, help="seed of the shift directions")
    p.add_argument("--workers", type=int, default=2, help="simulation processes (default 2)")
    p.add_argument("--out", help="CSV of every simulated grasp (optional)")
    p.add_argument("--plot", help="PNG of each grasp's displacement before and after (optional)")
    args = p.parse_args(argv)
    csv_path = check_eval_csv(args.eval_dir)
    root = csv_path.parent
    shifts = _shifts(args.shifts)
    if args.every < 1:
        fail(f"--every must be >= 1, got {args.every}")
    if args.workers < 0:
        fail(f"--workers must be >= 0, got {args.workers}")
    for name, value in (("--out", args.out), ("--plot", args.plot)):
        if value:
            check_writable_dir(Path(value).parent, what=name)
    scenes = check_eval_dataset(root)

    import numpy as np
    import torch

    from s2hgrasp.evaluation.holding import HELD_CM, random_directions, shift_agreement
    from s2hgrasp.evaluation.records import chosen_methods, read_records_csv
    from s2hgrasp.evaluation.scenes import open_scene_set, records_scenes
    from s2hgrasp.hand import load_hand
    from s2hgrasp.io import atomic_write_text
    from s2hgrasp.metrics import score_grasps

    records = [r for r in read_records_csv(csv_path) if r.grasp == 0 and r.scene % args.every == 0]
    try:
        methods = chosen_methods([r.method for r in records], args.method)
    except ValueError as exc:
        fail(f"{csv_path}: {exc}")
    records = [r for r in records if r.method in methods]
    if not records:
        fail(f"{csv_path} has no grasps")
    no_sim = [r for r in records if r.metrics.displacement_cm is None]
    if no_sim:
        fail(f"{csv_path}: {no_sim[0].method!r} has no simulation displacement")
    try:
        ss = open_scene_set(scenes)
        loaded = records_scenes(ss, records)
    except (ValueError, KeyError, OSError) as exc:
        fail(f"{root}: {exc}")
    meshes = ss.meshes({s.object_id for s in loaded.values()})
    hand = load_hand(ss.hand_model)
    faces = hand.faces.cpu().numpy()
    with torch.no_grad():
        H = torch.from_numpy(np.stack([r.hand for r in records]).astype(np.float32))
        vertices = np.concatenate(
            [hand.forward_vector(h).vertices.double().numpy() for h in H.split(256)]
        )
    rep = [loaded[r.scene] for r in records]
    common = {
        "hand_faces": faces,
        "objects": [meshes[s.object_id] for s in rep],
        "plane": np.stack([s.table_plane for s in rep]),
        "object_poses": np.stack([s.object_pose for s in rep]),
        "metrics": ("displacement",),
        "workers": args.workers,
    }

    def simulate(v: np.ndarray) -> np.ndarray:
        return np.array(
            [m.displacement_cm for m in score_grasps(hand_vertices=v, **common)], dtype=np.float64
        )

    recorded = np.array([r.metrics.displacement_cm for r in records], dtype=np.float64)
    base = simulate(vertices)
    rng = np.random.default_rng(args.seed)
    directions, shifted = {0.0: np.zeros((len(records), 3))}, {0.0: base}
    for mm in shifts:
        directions[mm] = random_directions(len(records), rng)
        shifted[mm] = simulate(vertices + directions[mm][:, None, :] * (mm * 1e-3))

    print(f"{root}: first grasps of {len(loaded)} scenes")
    print(
        f"re-simulated as recorded: largest |Δ| against the CSV "
        f"{float(np.abs(base - recorded).max()):.4f} cm"
    )
    print(
        f"\n| method | shift (mm) | grasps | displacement (cm) | kept < {HELD_CM:g} cm (%) | "
        "rank correlation with unshifted | same verdict (%) | kept ones still kept (%) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    methods_of = np.array([r.method for r in records])
    for method in methods:
        k = methods_of == method
        print(
            f"| {method} | 0 | {int(k.sum())} | {base[k].mean():.2f} | "
            f"{100 * np.mean(base[k] < HELD_CM):.1f} | – | – | – |"
        )
        for mm in shifts:
            a = shift_agreement(base[k], shifted[mm][k])
            still = "–" if np.isnan(a.still_held) else f"{100 * a.still_held:.1f}"
            print(
                f"| {method} | {mm:g} | {int(k.sum())} | {shifted[mm][k].mean():.2f} | "
                f"{100 * a.held_after:.1f} | {a.rank_correlation:+.2f} | "
                f"{100 * a.agreement:.1f} | {still} |"
            )
    if args.plot:
        from s2hgrasp.viz.sim_noise import plot_shift_scatter

        plot_shift_scatter(
            before={m: base[methods_of == m] for m in methods},
            after={m: {mm: shifted[mm][methods_of == m] for mm in shifts} for m in methods},
            path=args.plot,
        )
        print(f"\nwrote {args.plot}")
    if args.out:
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(OUT_COLUMNS)
        for mm, d in directions.items():
            for r, dk, x in zip(records, d, shifted[mm], strict=True):
                writer.writerow(
                    [r.method, r.scene, r.object_id, f"{mm:g}", *(repr(float(c)) for c in dk),
                     repr(float(x))]
                )  # fmt: skip
        atomic_write_text(args.out, buf.getvalue())
        print(f"\nwrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
