"""Synthesize ground-truth grasps for an object set (issue 4): resumable, shardable.

    python scripts/synthesize_grasps.py --objects procedural:all:0-4 --out data/grasps \
        --per-object 16 [--config configs/grasps/default.yaml] [--shard 0/4] [key=value ...]

SPEC is a procedural spec ("procedural:CATS:SEEDS") or a mesh folder. One file per object,
<out>/<object_id>.npz; a rerun skips finished objects. --shard K/N (0 <= K < N) takes the
objects whose index % N == K.
"""

from __future__ import annotations

import argparse
import sys

from s2hgrasp.config import ConfigError, load_config
from s2hgrasp.grasps.pipeline import parse_shard, run_synthesis
from s2hgrasp.grasps.synthesize import SynthConfig
from s2hgrasp.objects import iter_objects


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--objects", required=True, help="procedural spec or mesh folder")
    parser.add_argument("--out", required=True, help="output folder of grasp files")
    parser.add_argument("--per-object", type=int, default=16, help="grasps to keep per object")
    parser.add_argument("--config", default="configs/grasps/default.yaml")
    parser.add_argument("--shard", default="0/1", help="K/N: objects K, K+N, ... (0-based)")
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*", help="config overrides key=value")
    args = parser.parse_args(argv)
    try:
        cfg = load_config(SynthConfig, args.config, args.overrides)
        shard = parse_shard(args.shard)
        objects = list(iter_objects(args.objects))
        summary = run_synthesis(
            objects=objects,
            out_dir=args.out,
            per_object=args.per_object,
            cfg=cfg,
            shard=shard,
            progress=not args.no_progress,
        )
    except (ConfigError, ValueError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(summary.line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
