"""Train and evaluate every column of a small-CPU-benchmark table, one command per split.

    python scripts/run_benchmark.py --split view                # train what is missing, then eval
    python scripts/run_benchmark.py --split object --lanes 2    # two trainings at once, 1 core each
    python scripts/run_benchmark.py --split view --dry-run      # print the plan and commands only
    python scripts/run_benchmark.py --split view --eval-only --max-scenes 600

Columns (s2hgrasp/evaluation/benchmark.py): View — Ours (configs/small_cpu.yaml), GC, DiffuGrasp
without Global Perception, Ours without the hand encoder; Object — Ours, GC, PCN + GC, PCN + DG
(after the PCN of configs/small/pcn_object.yaml). A killed run resumes where it stopped; finished
runs are not trained again. The evaluation writes outputs/eval/small_<split>_benchmark/ (table.md,
targets.md, summary.json, per-category table, trade-off plot, renders). --guidance, --sampler,
--steps, --eta, --diversity-samples and --repulsion are passed on to scripts/eval.py.
"""

from __future__ import annotations

import argparse
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

from s2hgrasp.cli import check_writable_dir, main_wrapper

ROOT = Path(__file__).resolve().parents[1]


@main_wrapper("run_benchmark.py", extra=(RuntimeError,))
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--split", required=True, choices=("view", "object"))
    p.add_argument("--lanes", type=int, default=2, help="trainings at a time")
    p.add_argument("--threads", type=int, help="torch threads per training (default: cores/lanes)")
    p.add_argument("--max-scenes", type=int, help="evaluate on an evenly spaced subset")
    p.add_argument("--workers", type=int, default=2, help="scoring processes of the evaluation")
    p.add_argument("--out", help="evaluation folder (default outputs/eval/small_<split>_benchmark)")
    p.add_argument(
        "--guidance-columns",
        action="store_true",
        help='add "Ours + guidance", "Ours + guidance + refinement" and "GC + refinement"',
    )
    p.add_argument(
        "--guidance",
        choices=("none", "guided", "refined"),
        help="guidance of every column of the eval step (default: eval.py's, none)",
    )
    p.add_argument("--sampler", choices=("ddim", "dpmsolver++"), help="solver of the eval step")
    p.add_argument("--steps", type=int, help="solver steps of the eval step")
    p.add_argument("--eta", type=float, help="DDIM eta of the eval step (default: the model's)")
    p.add_argument(
        "--diversity-samples",
        type=int,
        help="grasps drawn per scene for the per-cloud diversity (default: eval.py's, 8)",
    )
    p.add_argument(
        "--repulsion", type=float, help="repulsion weight of the eval step's guidance (default 0)"
    )
    p.add_argument("--log-dir", default="logs", help="one training log per run")
    p.add_argument("--train-only", action="store_true")
    p.add_argument("--eval-only", action="store_true")
    p.add_argument("--dry-run", action="store_true", help="print the plan, run nothing")
    args = p.parse_args(argv)
    os.chdir(ROOT)
    out = Path(args.out or f"outputs/eval/small_{args.split}_benchmark")
    if not args.dry_run:
        check_writable_dir(out)
        if not args.eval_only:
            check_writable_dir(args.log_dir, what="--log-dir")
    from s2hgrasp.evaluation.benchmark import eval_command, plan, run_trainings, training_done

    trainings = plan(args.split)
    threads = args.threads or max(1, (os.cpu_count() or 1) // max(1, args.lanes))
    command = eval_command(
        args.split,
        out=out,
        max_scenes=args.max_scenes,
        workers=args.workers,
        guidance_columns=args.guidance_columns,
    )
    for flag in ("guidance", "sampler", "steps", "eta", "diversity_samples", "repulsion"):
        if getattr(args, flag) is not None:
            command += [f"--{flag.replace('_', '-')}", str(getattr(args, flag))]
    if args.dry_run:
        for t in trainings:
            state = "done" if training_done(t) else "to train"
            needs = f" (after {', '.join(t.needs)})" if t.needs else ""
            print(f"{state:8s}  {t.config} -> {t.checkpoint}{needs}")
        print(shlex.join(command))
        return 0
    if not args.eval_only:
        start = time.monotonic()
        try:
            walls = run_trainings(
                trainings, lanes=args.lanes, threads=threads, log_dir=Path(args.log_dir)
            )
        except KeyboardInterrupt:
            print("run_benchmark.py: interrupted (rerun to resume)", file=sys.stderr)
            return 130
        for config, wall in walls.items():
            print(f"  {config}: {wall / 60:.1f} min")
        print(f"trainings: {(time.monotonic() - start) / 60:.1f} min wall")
    if args.train_only:
        return 0
    missing = [str(t.checkpoint) for t in trainings if not training_done(t)]
    if missing:
        raise FileNotFoundError(f"unfinished runs: {', '.join(missing)}")
    print(shlex.join(command), flush=True)
    return subprocess.run(command, cwd=ROOT, check=False).returncode


if __name__ == "__main__":
    sys.exit(main())
