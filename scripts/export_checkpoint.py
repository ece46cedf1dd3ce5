"""Write a model-only copy of a training checkpoint (no optimizer/RNG state), e.g. to ship it.

python scripts/export_checkpoint.py runs/small_cpu/ckpt_last.pt checkpoints/s2hgrasp_small.pt
"""

from __future__ import annotations

import argparse
import sys

from s2hgrasp.engine.checkpoint import export_checkpoint


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("src")
    parser.add_argument("dst")
    parser.add_argument("--half", action="store_true", help="store weights as float16")
    args = parser.parse_args(argv)
    try:
        out = export_checkpoint(args.src, args.dst, half=args.half)
    except (FileNotFoundError, ValueError) as exc:
        print(f"export_checkpoint.py: error: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
