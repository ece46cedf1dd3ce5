"""Benchmark the S2HGrasp networks: encoders (vs. a yanx27-style PointNet++), training, sampling.

    python scripts/bench_model.py [--device cpu|cuda|auto] [--batch-size 32] [--repeats 3]
                                  [--no-reference] [--threads N] [--parts solvers]
    python scripts/bench_model.py --device cpu --threads 1 --parts train [--profile 12]

Prints a table (seconds per call and rates). On CPU it times "cpu"; with --device auto it also
times CUDA when present. The train part times full optimizer steps of --train-config's network
at its batch size (default configs/small_cpu.yaml: batch 16, 2000-point clouds), before (the
former neighbour searches and FPS loop, no EMA) and after (the current code with the EMA
update), alternating in one run; --profile N adds the N top operators of one step of each.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from s2hgrasp.config import ConfigError, load_config
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.hand import load_hand
from s2hgrasp.models.bench import format_table, profile_training_step, run_benchmark


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", choices=["cpu", "cuda", "auto"], default="auto")
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--num-points", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-reference", action="store_true", help="skip the slow yanx27-style stack")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--hand", default="open", help='"open" or a MANO-format file')
    ap.add_argument(
        "--parts",
        default="encoders,train,sample,solvers",
        help="comma list of encoders,train,sample,solvers (train: optimizer steps of "
        "--train-config before/after; solvers: the denoiser step with the scene memory shared "
        "vs repeated per grasp, and DDIM 50 vs DPM-Solver++ 10 for 16 grasps)",
    )
    ap.add_argument(
        "--train-config",
        default="configs/small_cpu.yaml",
        help="training config whose network, batch size and run.ema_decay the train part uses",
    )
    ap.add_argument(
        "--profile", type=int, default=0, help="print the N top operators of one train step"
    )
    args = ap.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    if args.device == "cuda" and not torch.cuda.is_available():
        print("error: --device cuda but CUDA is not available", file=sys.stderr)
        return 2
    devices = ["cpu", "cuda"] if args.device == "auto" else [args.device]
    devices = [d for d in devices if d == "cpu" or torch.cuda.is_available()]
    parts = tuple(p.strip() for p in args.parts.split(","))
    try:
        hand = load_hand("open" if args.hand == "open" else Path(args.hand))
        train_cfg = load_config(TrainConfig, args.train_config, ()) if "train" in parts else None
    except (ValueError, OSError, ConfigError) as exc:
        print(f"error: {exc}".splitlines()[0], file=sys.stderr)
        return 2
    rows = []
    for d in devices:
        rows += run_benchmark(
            device=torch.device(d),
            hand=hand,
            batch_size=args.batch_size,
            num_points=args.num_points,
            repeats=args.repeats,
            include_reference=not args.no_reference,
            parts=parts,
            report=lambda r: print(
                f"  measured: {r.name} [{r.device}] {r.seconds:.3f} s", flush=True
            ),
            **(
                {}
                if train_cfg is None
                else {
                    "train_model": train_cfg.model,
                    "train_batch_size": train_cfg.data.batch_size,
                    "ema_decay": train_cfg.run.ema_decay,
                }
            ),
        )
    print(f"torch {torch.__version__}, CPU threads {torch.get_num_threads()}")
    print(format_table(rows))
    for d in devices if train_cfg is not None else ():
        before, after = (r for r in rows if r.name.startswith("train step") and r.device == d)
        cpu = ""
        if before.cpu_seconds and after.cpu_seconds:
            cpu = f", process CPU time {before.cpu_seconds / after.cpu_seconds:.2f}x"
        print(
            f"train [{d}] {args.train_config}: {before.rate:.2f} -> {after.rate:.2f} samples/s, "
            f"{after.rate / before.rate:.2f}x (wall){cpu}"
        )
        if args.profile > 0:
            print(
                profile_training_step(
                    model_cfg=train_cfg.model,
                    hand=hand,
                    device=torch.device(d),
                    batch_size=train_cfg.data.batch_size,
                    num_points=args.num_points,
                    ema_decay=train_cfg.run.ema_decay,
                    top=args.profile,
                )
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
