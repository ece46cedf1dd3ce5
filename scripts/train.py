"""Train S2HGrasp (or pre-train its GSP module) from a YAML config.

    python scripts/train.py --config configs/small_cpu.yaml [key=value ...]
    python scripts/train.py --config configs/small_cpu.yaml --resume        # continue the run
    python scripts/train.py --resume runs/NAME/ckpt_last.pt [key=value ...]  # from a checkpoint
    torchrun --nproc_per_node 4 scripts/train.py --config configs/s2hgrasp_view.yaml

``--resume`` without a path continues from ``<run dir>/ckpt_last.pt`` when it exists (the same
command can be re-queued after a kill); with a path, the run's config is the checkpoint's,
plus the overrides. Bad input exits with status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import sys

from s2hgrasp.cli import check_config_file, check_input_file, main_wrapper


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", help="YAML config (configs/*.yaml)")
    parser.add_argument(
        "--resume",
        nargs="?",
        const="auto",
        default=None,
        help="continue: from PATH, or (no value) from the run directory's ckpt_last.pt",
    )
    parser.add_argument("overrides", nargs="*", help="key=value overrides, e.g. run.seed=3")
    return parser


@main_wrapper("train.py", extra=(FloatingPointError,))
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.resume not in (None, "auto") and "=" in args.resume:
        # "--resume key=value": argparse took the first override for the optional path.
        args.overrides.insert(0, args.resume)
        args.resume = "auto"
    # Cheap checks first: torch takes seconds to import.
    if args.config is not None:
        check_config_file(args.config)
    if args.resume not in (None, "auto"):
        check_input_file(args.resume, what="checkpoint")
    from s2hgrasp.engine.train import resolve_run, train

    cfg, resume = resolve_run(
        config=args.config, resume=args.resume, overrides=tuple(args.overrides)
    )
    result = train(cfg, resume=resume)
    if result.is_main:
        print(
            f"done: epoch {result.state.epoch}, step {result.state.step}, {result.last_checkpoint}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
