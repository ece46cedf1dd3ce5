"""Build the open procedural right hand asset (deterministic) and print what it measured.

python scripts/build_open_hand.py [--out s2hgrasp/hand/assets/open_hand_right.npz]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.hand.open_hand import ASSET_PATH, OpenHandBuildError, build_open_hand


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ASSET_PATH, help="output .npz path")
    args = parser.parse_args()
    if args.out.suffix != ".npz":
        print(f"error: --out must end in .npz, got {args.out}", file=sys.stderr)
        return 2
    try:
        build = build_open_hand()
    except OpenHandBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    build.asset.save(args.out)
    m = build.mesh
    print(f"wrote {args.out}")
    print(
        f"vertices {m.num_vertices}  faces {m.num_faces}  volume {m.volume * 1e6:.1f} cm3  "
        f"watertight {m.watertight}  self-intersecting {m.self_intersecting}"
    )
    print(f"regressed joints vs design: max {build.regressor_error * 1e3:.3f} mm")
    print("              hand length (cm)  palm width (cm)")
    for name, d in (
        ("beta0 = -3", build.dimensions_scale_minus3),
        ("beta  =  0", build.dimensions),
        ("beta0 = +3", build.dimensions_scale_plus3),
    ):
        print(f"  {name}   {d.hand_length * 100:14.2f}  {d.palm_width * 100:15.2f}")
    print(f"build time {build.build_seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
