"""Plot a run's training curves (loss terms, learning rate, validation metrics) to a PNG.

    python scripts/plot_training.py runs/NAME [--out runs/NAME/training.png]

The argument is a run directory or its ``metrics.jsonl``. Bad input exits with status 2 and
one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_input_file, check_writable_dir, main_wrapper


@main_wrapper("plot_training.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", help="run directory or metrics.jsonl")
    parser.add_argument("--out", help="PNG path (default: beside the log, training.png)")
    args = parser.parse_args(argv)
    log = Path(args.run)
    if log.is_dir():
        log = log / "metrics.jsonl"
    out = Path(args.out) if args.out else log.parent / "training.png"
    check_input_file(log, what="metrics log")
    check_writable_dir(out.parent, what="--out")
    from s2hgrasp.engine.curves import plot_training_curves
    from s2hgrasp.engine.logging import read_log

    panels = plot_training_curves(read_log(log), out_path=out, title=log.parent.name)
    print(f"wrote {out} ({len(panels)} panels)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
