"""Import OakInk-style MANO annotations through the grasp filter into grasp files.

    python scripts/import_grasps.py --annotations grasps.json --objects path/to/meshes \
        --out data/grasps_imported [--units mm] [--frame mesh_file] [--mano-mean]

The accepted layout and units are documented in s2hgrasp/grasps/importer.py.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_config_file, check_writable_dir, fail, main_wrapper


@main_wrapper("import_grasps.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--annotations", required=True, help="JSON / pickle file or folder")
    parser.add_argument("--objects", required=True, help="procedural spec or mesh folder")
    parser.add_argument("--out", required=True)
    parser.add_argument("--config", default="configs/grasps/default.yaml")
    parser.add_argument("--units", choices=("m", "mm"), default=None, help="translation units")
    parser.add_argument("--frame", choices=("object", "mesh_file"), default="object")
    parser.add_argument(
        "--mano-mean", action="store_true", help="poses are relative to MANO's mean pose"
    )
    parser.add_argument("--no-progress", action="store_true")
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args(argv)
    if not Path(args.annotations).exists():
        fail(f"--annotations {args.annotations} does not exist")
    check_config_file(args.config)
    check_writable_dir(args.out)
    from s2hgrasp.config import load_config
    from s2hgrasp.grasps.pipeline import run_import
    from s2hgrasp.grasps.synthesize import SynthConfig
    from s2hgrasp.objects import iter_objects

    cfg = load_config(SynthConfig, args.config, args.overrides)
    summary = run_import(
        annotations=args.annotations,
        objects=list(iter_objects(args.objects)),
        out_dir=args.out,
        cfg=cfg,
        units=args.units,
        flat_hand_mean=not args.mano_mean,
        frame=args.frame,
        progress=not args.no_progress,
    )
    print(summary.line())
    return 0


if __name__ == "__main__":
    sys.exit(main())
