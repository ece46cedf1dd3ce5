"""Print the grasp-synthesis target table (per category and overall) for a grasp folder.

python scripts/grasp_report.py --grasps data/grasps [--min-kept 8]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import fail, main_wrapper


@main_wrapper("grasp_report.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--grasps", required=True, help="folder of grasp files")
    parser.add_argument("--min-kept", type=int, default=8, help="yield threshold per object")
    args = parser.parse_args(argv)
    if not Path(args.grasps).is_dir():
        fail(f"--grasps {args.grasps} is not a folder")
    from s2hgrasp.grasps.report import format_table, target_table

    rows = target_table(grasp_dir=args.grasps, min_kept=args.min_kept)
    print(format_table(rows, min_kept=args.min_kept))
    return 0


if __name__ == "__main__":
    sys.exit(main())
