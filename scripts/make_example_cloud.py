"""Write the example capture in data/examples/ (pybullet's duck on a table; deterministic).

    python scripts/make_example_cloud.py [--out data/examples]

Writes duck_on_table.ply (camera-frame metres), duck_on_table_depth.png (16-bit millimetres)
and duck_on_table_intrinsics.json; see ``s2hgrasp.capture.example``.
"""

from __future__ import annotations

import argparse
import sys

from s2hgrasp.cli import check_writable_dir, main_wrapper


@main_wrapper("make_example_cloud.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="data/examples", help="output folder")
    args = parser.parse_args(argv)
    check_writable_dir(args.out)
    from s2hgrasp.capture.example import make_example_capture

    made = make_example_capture(out_dir=args.out)
    for path in (made.cloud, made.depth, made.intrinsics_file):
        print(f"wrote {path} ({path.stat().st_size / 1024:.0f} KiB)")
    print(f"object pixels: {made.object_pixels}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
