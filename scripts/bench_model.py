"""Benchmark the S2HGrasp networks: encoders (vs. a yanx27-style PointNet++), training, sampling.

    python scripts/bench_model.py [--device cpu|cuda|auto] [--batch-size 32] [--repeats 3]
                                  [--no-reference] [--threads N] [--parts solvers]
    python scripts/bench_model.py --device cpu --threads 1 --parts train [--profile 12]

Prints a table (seconds per call and rates). On CPU it times "cpu"; with --device auto it also
times CUDA when present. The train part times full optimizer steps of --train-config's network
at its batch size (default configs/small_cpu.yaml: batch 16, 2000-point clouds), before (the
former neighbour searches and FPS loop, no EMA) and after (the current code with the EMA
update), alternating in one run; --profile N adds the N top operators of one step of each.
The guidance part (``--parts guidance``) samples 16 grasps of the example capture
(``data/examples/duck_on_table.ply``) with the shipped model and ``scripts/sample.py``'s
sampling defaults, unguided, guided and guided + refined, alternating, and prints what guidance
adds per call (encode, solver loop, energy set-up, guidance and refinement; no files).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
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
        help="comma list of encoders,train,sample,solvers,guidance (train: optimizer steps of "
        "--train-config before/after; solvers: the denoiser step with the scene memory shared "
        "vs repeated per grasp, and DDIM 50 vs DPM-Solver++ 10 for 16 grasps; guidance: 16 "
        "grasps of the example capture, unguided / guided / refined)",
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
    if "guidance" in parts:
        for d in devices:
            rows += guidance_rows(device=torch.device(d), repeats=args.repeats)
        parts = tuple(p for p in parts if p != "guidance")
    for d in devices if parts else ():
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
    for d in devices:
        by_mode = {r.name.rsplit(" ", 1)[-1]: r for r in rows if r.name.startswith("guidance,")}
        if "none" in by_mode and d == by_mode["none"].device:
            base = by_mode["none"].seconds
            extra = ", ".join(
                f"{m} +{by_mode[m].seconds - base:.2f} s" for m in ("guided", "refined")
            )
            print(f"guidance [{d}], 16 grasps: unguided {base:.2f} s; {extra}")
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


def guidance_rows(*, device: torch.device, repeats: int, num_grasps: int = 16) -> list:
    """Seconds per call of ``generate_grasps`` for ``num_grasps`` grasps of the example capture
    with the shipped model, per guidance mode (the other settings: ``SamplingConfig()``), the
    modes alternating ``repeats`` times after one warm-up round; the median is reported."""
    import dataclasses

    from s2hgrasp.capture.io import read_capture
    from s2hgrasp.capture.pipeline import load_sampling_model
    from s2hgrasp.capture.preprocess import PreprocessConfig, prepare_scene
    from s2hgrasp.inference import generate_grasps
    from s2hgrasp.models.bench import BenchRow
    from s2hgrasp.pretrained import SHIPPED_CHECKPOINT
    from s2hgrasp.sampling import SamplingConfig

    root = Path(__file__).resolve().parents[1]
    capture = read_capture(root / "data" / "examples" / "duck_on_table.ply")
    scene = prepare_scene(capture.points, units="m", config=PreprocessConfig())
    model = load_sampling_model(SHIPPED_CHECKPOINT, device=str(device))
    base = SamplingConfig()
    times: dict[str, list[float]] = {m: [] for m in ("none", "guided", "refined")}
    for round_ in range(repeats + 1):
        for mode in times:
            config = dataclasses.replace(
                base, guidance=dataclasses.replace(base.guidance, mode=mode)
            )
            if device.type == "cuda":
                torch.cuda.synchronize()
            start = time.perf_counter()
            generate_grasps(
                scene.points,
                model,
                num=num_grasps,
                config=config,
                seed=round_,
                point_labels=scene.labels,
                table_plane=scene.table_plane,
            )
            if device.type == "cuda":
                torch.cuda.synchronize()
            if round_ > 0:
                times[mode].append(time.perf_counter() - start)
    steps = base.steps if base.steps is not None else "model's"
    return [
        BenchRow(
            f"guidance, {num_grasps} grasps, {base.sampler} {steps} steps, shipped model: {mode}",
            str(device),
            statistics.median(ts),
            num_grasps / statistics.median(ts),
            "grasps/s",
            None,
        )
        for mode, ts in times.items()
    ]


if __name__ == "__main__":
    raise SystemExit(main())
