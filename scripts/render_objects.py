"""Contact sheet of every procedural object category (one tile per category and seed).

python scripts/render_objects.py --out outputs/objects.png --seeds 0,1
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_writable_dir, main_wrapper


@main_wrapper("render_objects.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="PNG path to write")
    parser.add_argument("--seeds", default="0", help="seeds, e.g. 0,1 or 0-2 (default 0)")
    parser.add_argument("--columns", type=int, default=6)
    parser.add_argument("--tile-px", type=int, default=256)
    args = parser.parse_args(argv)
    check_writable_dir(Path(args.out).parent, what="--out")
    from s2hgrasp.objects import CATEGORIES, make_object
    from s2hgrasp.objects.spec import parse_seeds
    from s2hgrasp.viz.objects_sheet import render_object_sheet

    seeds = parse_seeds(args.seeds)
    objects = [make_object(c, s) for s in seeds for c in CATEGORIES]
    path = render_object_sheet(
        objects=objects, out=args.out, columns=args.columns, tile_px=args.tile_px
    )
    print(f"wrote {path} ({len(objects)} objects)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
