"""Contact sheet (PNG) of synthesized grasps, several per category, rendered headless.

    python scripts/render_grasps.py --grasps outputs/grasps/x --objects procedural:all:0-1 \
        --out outputs/grasps/x_sheet.png [--per-category 3]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_writable_dir, fail, main_wrapper


@main_wrapper("render_grasps.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--grasps", required=True, help="folder of grasp files")
    parser.add_argument("--objects", required=True, help="the spec the grasps were made on")
    parser.add_argument("--out", required=True, help="PNG path")
    parser.add_argument("--per-category", type=int, default=3)
    parser.add_argument("--hand", default="open", help='"open" or a MANO file')
    parser.add_argument("--size", type=int, default=256, help="tile size in pixels")
    args = parser.parse_args(argv)
    if not Path(args.grasps).is_dir():
        fail(f"--grasps {args.grasps} is not a folder")
    check_writable_dir(Path(args.out).parent, what="--out")
    from s2hgrasp.grasps.sheet import render_grasp_sheet
    from s2hgrasp.hand import load_hand
    from s2hgrasp.objects import iter_objects

    path = render_grasp_sheet(
        grasp_dir=args.grasps,
        objects=iter_objects(args.objects),
        hand=load_hand(args.hand),
        out=args.out,
        per_category=args.per_category,
        size_px=args.size,
    )
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
