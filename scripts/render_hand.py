"""Render the open hand (flat, fist, pinch, a few shapes) to PNGs, headless on the CPU.

python scripts/render_hand.py [--out outputs/hand]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from s2hgrasp.cli import fail, main_wrapper


@main_wrapper("render_hand.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("outputs/hand"), help="output folder")
    parser.add_argument("--size", type=int, default=480, help="pixels per view (square)")
    args = parser.parse_args(argv)
    if args.size < 64 or args.size > 2048:
        fail(f"--size must be in 64..2048, got {args.size}")
    if args.out.exists() and not args.out.is_dir():
        fail(f"--out {args.out} exists and is not a folder")
    from s2hgrasp.viz.render import render_open_hand_gallery

    start = time.perf_counter()
    gallery = render_open_hand_gallery(out_dir=args.out, size=args.size)
    for path in gallery.images:
        print(path)
    print(f"{gallery.contact_sheet}  ({time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
