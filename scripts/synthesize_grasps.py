"""Synthesize ground-truth grasps for an object set: resumable, shardable.

    python scripts/synthesize_grasps.py --objects procedural:all:0-4 --out data/grasps \
        --per-object 16 [--config configs/grasps/default.yaml] [--shard 0/4] [key=value ...]

SPEC is a procedural spec ("procedural:CATS:SEEDS") or a mesh folder. One file per object,
<out>/<object_id>.npz; a rerun skips finished objects. --shard K/N (0 <= K < N) takes the
objects whose index % N == K.

--table-poses DATA_CONFIG synthesizes with the table of each resting pose the dataset builder
will use for that data config (its seed and settle section): --per-pose grasps per pose
(default: --per-object spread over the poses, rounded up), no hand vertex within the config's
table_clearance (or --table-clearance, metres) of the table; files get a pose_index array.
"""

from __future__ import annotations

import argparse
import sys

from s2hgrasp.cli import check_config_file, check_writable_dir, fail, main_wrapper
from s2hgrasp.sharding import Shard


@main_wrapper("synthesize_grasps.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objects", required=True, help="procedural spec or mesh folder")
    parser.add_argument("--out", required=True, help="output folder of grasp files")
    parser.add_argument("--per-object", type=int, default=16, help="grasps to keep per object")
    parser.add_argument("--config", default="configs/grasps/default.yaml")
    parser.add_argument("--shard", default="0/1", help="K/N: objects K, K+N, ... (0-based)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("--table-poses", help="data config: synthesize with its resting poses")
    parser.add_argument("--per-pose", type=int, help="with --table-poses: grasps per pose")
    parser.add_argument("--table-clearance", type=float, help="with --table-poses: metres")
    parser.add_argument("overrides", nargs="*", help="config overrides key=value")
    args = parser.parse_args(argv)
    # Cheap checks first: the imports below take seconds.
    check_config_file(args.config)
    if args.table_poses is not None:
        check_config_file(args.table_poses, what="--table-poses")
    elif args.per_pose is not None or args.table_clearance is not None:
        fail("--per-pose and --table-clearance need --table-poses")
    check_writable_dir(args.out)
    from s2hgrasp.config import load_config
    from s2hgrasp.data.config import BuildConfig
    from s2hgrasp.grasps.pipeline import run_synthesis
    from s2hgrasp.grasps.synthesize import SynthConfig
    from s2hgrasp.grasps.table_poses import TablePoseSettings, default_per_pose
    from s2hgrasp.objects import iter_objects

    cfg = load_config(SynthConfig, args.config, args.overrides)
    shard = Shard.parse(args.shard)
    table = None
    if args.table_poses is not None:
        build = load_config(BuildConfig, args.table_poses)
        per_pose = args.per_pose or default_per_pose(
            per_object=args.per_object, poses=build.settle.poses
        )
        table = TablePoseSettings.from_build(
            build=build, per_pose=per_pose, clearance=args.table_clearance
        )
    objects = list(iter_objects(args.objects))
    summary = run_synthesis(
        objects=objects,
        out_dir=args.out,
        per_object=args.per_object,
        cfg=cfg,
        shard=shard,
        progress=not args.no_progress,
        table_poses=table,
    )
    print(summary.line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
