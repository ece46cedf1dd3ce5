"""Evaluate grasp generators on the S2HGD test split or on a folder of unseen meshes.

    python scripts/eval.py --checkpoint runs/s2hgrasp_view/ckpt_last.pt --split view
    python scripts/eval.py --checkpoint GC.pt --checkpoint OURS.pt --name GC --name Ours \\
        --split object --samples 5
    python scripts/eval.py --checkpoint OURS.pt --objects data/meshes/ho3d --poses 2 --views 3
    python scripts/eval.py ... --shard 0/4       # one of 4 shards; the last to finish merges
    python scripts/eval.py --merge --out DIR      # merge finished shards by hand

Writes into --out: grasps.csv (one row per grasp, GT included), summary.json, table.md (the
paper's Table 1 layout), per_category.md, tradeoff.png (Fig. 4) and renders/ (best and worst
cases). key=value arguments override the checkpoints' stored configs. Bad input exits with
status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", action="append", default=[], help="a checkpoint (repeatable)")
    p.add_argument("--name", action="append", default=None, help="column name per checkpoint")
    p.add_argument("--split", choices=("view", "object"), help="View- or Object-S2HGD test set")
    p.add_argument("--data", help="built dataset root (default: the first checkpoint's data.root)")
    p.add_argument("--max-scenes", type=int, help="evenly spaced subset of the test scenes")
    p.add_argument("--objects", help="mesh folder of unseen objects (instead of --split)")
    p.add_argument("--units", default="m", help="length unit of the mesh files (m, cm, mm)")
    p.add_argument("--poses", type=int, default=2, help="resting poses per object (--objects)")
    p.add_argument("--views", type=int, default=3, help="camera views per pose (--objects)")
    p.add_argument("--data-config", help="BuildConfig YAML for --objects scenes (cameras, cloud)")
    p.add_argument("--samples", type=int, default=1, help="grasps per scene (K)")
    p.add_argument("--ddim-steps", type=int, help="DDIM steps (default: the model's)")
    p.add_argument("--eta", type=float, help="DDIM eta (default: the model's)")
    p.add_argument("--batch-size", type=int, default=16, help="scenes per sampling batch")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--metrics", default="all", help="comma-separated metric names, or all")
    p.add_argument("--workers", type=int, default=2, help="scoring processes")
    p.add_argument("--device", default="auto", help="auto, cpu, cuda or cuda:N (sampling)")
    p.add_argument("--shard", default="0/1", help="K/N: evaluate one of N shards")
    p.add_argument("--merge", action="store_true", help="only merge the shards in --out")
    p.add_argument("--renders", type=int, default=3, help="best and worst renders per method")
    p.add_argument(
        "--roles",
        help="target checks: ours=COL,gc=COL,no_gp=COL,pcn_gc=COL,pcn_dg=COL (writes targets.md)",
    )
    p.add_argument("--out", help="output folder (default: outputs/eval/<names>_<test set>)")
    p.add_argument("overrides", nargs="*", help="key=value overrides of the checkpoint configs")
    return p


def _roles(text: str | None) -> dict[str, str] | None:
    if not text:
        return None
    pairs = [item.split("=", 1) for item in text.split(",") if item.strip()]
    if any(len(p) != 2 or not p[0] or not p[1] for p in pairs):
        raise ValueError(f"--roles must look like ours=COL,gc=COL, got {text!r}")
    return {k.strip(): v.strip() for k, v in pairs}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        from s2hgrasp.config import ConfigError
        from s2hgrasp.engine.evaluate import EvalOptions, run_evaluation_cli

        try:
            if args.merge:
                from s2hgrasp.engine.evaluate import merge_evaluation

                if not args.out:
                    raise ValueError("--merge needs --out")
                files = merge_evaluation(out_dir=args.out, renders=args.renders)
                print(files.table_md.read_text(), end="")
                return 0
            from s2hgrasp.data.builder import parse_shard

            options = EvalOptions(
                samples=args.samples,
                ddim_steps=args.ddim_steps,
                eta=args.eta,
                batch_size=args.batch_size,
                seed=args.seed,
                metrics=tuple(m.strip() for m in args.metrics.split(",") if m.strip()),
                workers=args.workers,
                shard=parse_shard(args.shard),
                device=args.device,
            )
            run = run_evaluation_cli(
                checkpoints=[Path(c) for c in args.checkpoint],
                names=args.name,
                split=args.split,
                data=args.data,
                max_scenes=args.max_scenes,
                objects=args.objects,
                units=args.units,
                poses=args.poses,
                views=args.views,
                data_config=args.data_config,
                out=args.out,
                options=options,
                overrides=tuple(args.overrides),
                renders=args.renders,
                roles=_roles(args.roles),
            )
        except (ConfigError, ValueError, TypeError, FileNotFoundError, RuntimeError) as exc:
            print(f"eval.py: error: {str(exc).splitlines()[0]}", file=sys.stderr)
            return 2
    except KeyboardInterrupt:
        print("eval.py: interrupted", file=sys.stderr)
        return 130
    if run.report is None:
        print(f"shard done: {run.shard_csv} ({len(run.records)} grasps); waiting for the others")
    else:
        print(run.report.table_md.read_text(), end="")
        print(f"outputs in {run.report.table_md.parent}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
