"""Write a model-only copy of a training checkpoint (no optimizer/RNG state), e.g. to ship it.

python scripts/export_checkpoint.py runs/small_cpu/ckpt_last.pt checkpoints/s2hgrasp_small.pt

The copy holds the run's moving average of the weights (run.ema_decay) when the checkpoint has
one, else its weights; --raw-weights ships the trained weights themselves.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_input_file, check_writable_dir, main_wrapper


@main_wrapper("export_checkpoint.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src")
    parser.add_argument("dst")
    parser.add_argument("--half", action="store_true", help="store weights as float16")
    parser.add_argument(
        "--raw-weights",
        action="store_true",
        help="export the trained weights, not their moving average (EMA)",
    )
    args = parser.parse_args(argv)
    check_input_file(args.src, what="checkpoint")
    check_writable_dir(Path(args.dst).parent, what="dst")
    from s2hgrasp.engine.checkpoint import export_checkpoint

    which = "raw" if args.raw_weights else "ema"
    out = export_checkpoint(args.src, args.dst, half=args.half, weights=which)
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
