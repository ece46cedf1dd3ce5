"""Why an evaluation's grasps hold or not: contact geometry against the true objects.

    python scripts/diagnose_holding.py EVAL_DIR [--raw METHOD --refined METHOD] [--every 1]

EVAL_DIR is an ``scripts/eval.py`` output folder of a dataset split (its ``grasps.csv`` and
``summary.json``; the dataset must be on disk). Per method, over the scored grasps:

- the share of fingertips within 3 cm of the object whose nearest surface point the camera did
  not see (``s2hgrasp.evaluation.holding.unseen_fingertips``);
- the contact balance ‖Σ nᵢ‖ / count of each hand's contacts (0: all round, 1: one side;
  ``contact_balance``) with the true normals, and with the normals of guidance's own estimate
  (observed points ∪ mirror, ``s2hgrasp.guidance``): its correlation with the simulation
  displacement, and the share of hands that keep the object within 2 cm per balance band;
- the share of hands that touch the object where its surface faces down, so that gravity
  presses it onto the hand (``supports_from_below``), of hands whose thumb touches it from the
  side opposite to the other digits and the palm (``thumb_opposes``), and of hands within 6 mm of
  the table, with the share of each kind that keeps the object within 2 cm;
- with ``--raw`` and ``--refined`` (two methods drawn for the same scenes): how far refinement
  moved the wrist toward the camera and sideways;
- over the scenes: how far the mirror's centre (``view_centre``) and the silhouette centre lie
  behind the true centre of mass along the mirror direction, and how far the mirrored points
  lie outside the true object.

It reads the true meshes: an analysis of results, never an input of a generator.
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

from s2hgrasp.cli import check_eval_dataset, check_input_file, fail, main_wrapper


@main_wrapper("diagnose_holding.py")
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("eval_dir", help="an eval.py output folder (grasps.csv, summary.json)")
    p.add_argument("--raw", help="the method before guidance (for the wrist shift)")
    p.add_argument("--refined", help="the method after guidance (for the wrist shift)")
    p.add_argument("--every", type=int, default=1, help="use every N-th scene (speed)")
    args = p.parse_args(argv)
    root = Path(args.eval_dir)
    check_input_file(root / "grasps.csv", what="grasps.csv")
    if args.every < 1:
        fail(f"--every must be >= 1, got {args.every}")
    if (args.raw is None) != (args.refined is None):
        fail("--raw and --refined go together")
    scenes = check_eval_dataset(root)
    with open(root / "grasps.csv", newline="") as f:
        rows = [r for r in csv.DictReader(f) if int(r["scene"]) % args.every == 0]
    if not rows:
        fail(f"{root}/grasps.csv has no grasps")
    for name in (args.raw, args.refined):
        if name is not None and not any(r["method"] == name for r in rows):
            fail(f"no method {name!r} in {root}/grasps.csv")

    import numpy as np
    import torch
    import trimesh
    from scipy.spatial import cKDTree

    from s2hgrasp.evaluation.holding import (
        SurfaceSample,
        contact_balance,
        supports_from_below,
        thumb_opposes,
        unseen_fingertips,
    )
    from s2hgrasp.evaluation.report import correlation
    from s2hgrasp.evaluation.scenes import open_scene_set
    from s2hgrasp.guidance.config import GuidanceConfig
    from s2hgrasp.guidance.guided import guidance_problem
    from s2hgrasp.guidance.symmetry import (
        mirror_direction,
        mirror_points,
        silhouette_centre,
        view_centre,
    )
    from s2hgrasp.hand import load_hand
    from s2hgrasp.hand.zones import fingertip_labels, zone_labels

    torch.set_num_threads(1)
    ss = open_scene_set(scenes)
    hand = load_hand(ss.hand_model)
    tips = fingertip_labels(zones=hand.contact_zones, num_vertices=hand.num_vertices)
    sides = zone_labels(  # 1 thumb, 0 other digits and palm
        zones=hand.contact_zones,
        num_vertices=hand.num_vertices,
        label_of_zone={z: int(z.startswith("thumb")) for z in hand.contact_zones},
    )
    guidance = GuidanceConfig()
    cache: dict[int, tuple] = {}
    mirror_rows = []

    def scene_data(i: int) -> tuple:
        if i in cache:
            return cache[i]
        s = ss.scene(i)
        m = ss.meshes({s.object_id})[s.object_id]
        v = np.asarray(m.vertices) @ s.object_pose[:3, :3].T + s.object_pose[:3, 3]
        mesh = trimesh.Trimesh(v, np.asarray(m.faces), process=False)
        pts, face = trimesh.sample.sample_surface_even(mesh, 6000, seed=0)
        obs = s.points[s.point_labels == 1].astype(np.float64)
        hidden = cKDTree(obs).query(pts)[0] > 0.005
        true = SurfaceSample(pts, mesh.face_normals[face], hidden)
        plane = torch.from_numpy(s.table_plane).float()
        problem = guidance_problem(
            points=torch.from_numpy(s.points)[None].float(),
            point_labels=torch.from_numpy(s.point_labels.astype(np.int64))[None],
            completion=None,
            table_plane=plane[None],
            model_plane=None,
            hand=hand,
            config=guidance,
        )
        est = SurfaceSample(problem.surface.points[0].numpy(), problem.surface.normals[0].numpy())
        com = torch.as_tensor(mesh.center_mass if mesh.is_volume else mesh.centroid).float()
        o = torch.from_numpy(obs).float()
        try:
            u = mirror_direction(com, plane)
            errs = [
                float((c - com) @ u) * 100
                for c in (view_centre(o, plane), silhouette_centre(o, plane))
            ]
            mir = mirror_points(o, plane=plane).numpy()[::10]
            outside = -trimesh.proximity.signed_distance(mesh, mir) * 100
            mirror_rows.append((*errs, float(np.median(outside))))
        except ValueError:  # a camera straight above: no mirror
            pass
        centre = obs.mean(0)
        n_up = np.asarray(s.table_plane[:3], dtype=np.float64)
        table = (n_up / np.linalg.norm(n_up), float(s.table_plane[3]) / np.linalg.norm(n_up))
        cache[i] = (true, est, -centre / np.linalg.norm(centre), table)
        return cache[i]

    per: dict[str, list] = {}
    hands = {}
    for r in rows:
        true, est, ray, (up, offset) = scene_data(int(r["scene"]))
        H = np.array([float(r[f"hand_{k:02d}"]) for k in range(61)], dtype=np.float32)
        with torch.no_grad():
            v = hand.forward_vector(torch.from_numpy(H)[None]).vertices[0].double().numpy()
        unseen, near = unseen_fingertips(v, true, tips)
        per.setdefault(r["method"], []).append(
            (
                float(r["displacement_cm"]),
                contact_balance(v, true),
                contact_balance(v, est),
                unseen,
                near,
                supports_from_below(v, true, up),
                thumb_opposes(v, true, sides),
                float((v @ up + offset).min()) < 0.006,
            )
        )
        hands[(r["method"], r["scene"], r["grasp"])] = (H, ray)

    print(f"{root}: {len(rows)} grasps of {len({r['scene'] for r in rows})} scenes")
    print(
        f"{'method':48s} {'disp cm':>7s} {'unseen tips %':>13s} {'corr true':>9s} "
        f"{'corr est':>8s}  held < 2 cm by true balance: < 0.5 / 0.5-0.7 / > 0.7"
    )
    for name, vals in per.items():
        a = np.array(vals, dtype=np.float64)
        disp, bt, be = a[:, 0], a[:, 1], a[:, 2]
        share = 100 * a[:, 3].sum() / max(a[:, 4].sum(), 1)

        bands = []
        for lo, hi in ((0.0, 0.5), (0.5, 0.7), (0.7, 1.01)):
            k = (bt >= lo) & (bt < hi)
            bands.append(f"{100 * np.mean(disp[k] < 2):.0f}% of {k.sum()}" if k.any() else "–")
        print(
            f"{name[:48]:48s} {disp.mean():7.2f} {share:13.1f} {correlation(bt, disp):9.2f} "
            f"{correlation(be, disp):8.2f}  {' / '.join(bands)}"
        )
        kinds = []
        for j, label in (
            (5, "support from below"),
            (6, "thumb opposed"),
            (7, "within 6 mm of the table"),
        ):
            k = a[:, j] > 0
            held = [f"{100 * np.mean(disp[m] < 2):.0f}%" if m.any() else "–" for m in (k, ~k)]
            kinds.append(f"{label} {100 * k.mean():.1f}% (held < 2 cm {held[0]}, others {held[1]})")
        print(f"{'':48s} " + "; ".join(kinds))
    if args.raw:
        toward, side = [], []
        for (name, scene, grasp), (H, ray) in hands.items():
            if name != args.raw or (args.refined, scene, grasp) not in hands:
                continue
            d = hands[(args.refined, scene, grasp)][0][58:61] - H[58:61]
            toward.append(100 * float(d @ ray))
            side.append(100 * float(np.linalg.norm(d - (d @ ray) * ray)))
        if not toward:
            fail(f"{args.raw!r} and {args.refined!r} share no scene and grasp")
        print(
            f"wrist, {args.refined!r} − {args.raw!r}: toward the camera {np.mean(toward):.2f} cm "
            f"(median {np.median(toward):.2f}), sideways {np.mean(side):.2f} cm, "
            f"{len(toward)} grasps"
        )
    if mirror_rows:
        m = np.array(mirror_rows)
        print(
            f"mirror, {len(m)} scenes: centre behind the true centre of mass by view_centre "
            f"{m[:, 0].mean():.1f} cm (|·| {np.abs(m[:, 0]).mean():.1f}), silhouette "
            f"{m[:, 1].mean():.1f} cm (|·| {np.abs(m[:, 1]).mean():.1f}); mirrored points outside "
            f"the object by {np.median(m[:, 2]):.1f} cm (median of the scenes' medians)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
