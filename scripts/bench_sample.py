"""Benchmark sample.py's stages end to end: K grasps for one capture, per solver and step count.

    python scripts/bench_sample.py [--input data/examples/duck_on_table.ply] [--num 8]
        [--guidance none|guided|refined] [--threads N] [--cli]

Prints the import time (torch, s2hgrasp, diffusers, pybullet) and the model load once, then for
DDIM 50 / 20 / 10 and DPM-Solver++ 10 / 20 steps: read + preprocess, sampling, writing + PNG
(every file sample.py writes), and their total with the model load (import excluded). Each
setting runs once, after one untimed warm-up run of the whole pipeline; the machine's load
average is printed with the table (the numbers are wall times on a possibly shared machine).
--cli also times ``scripts/sample.py`` itself in a fresh process (import included; --threads
reaches it as OMP_NUM_THREADS).
The model is the shipped checkpoint (``s2hgrasp.pretrained.SHIPPED_CHECKPOINT``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from s2hgrasp.cli import fail, main_wrapper

ROOT = Path(__file__).resolve().parents[1]
SETTINGS = (("ddim", 50), ("ddim", 20), ("ddim", 10), ("dpmsolver++", 10), ("dpmsolver++", 20))


@main_wrapper("bench_sample.py")
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--input", default=str(ROOT / "data" / "examples" / "duck_on_table.ply"))
    ap.add_argument("--num", type=int, default=8, help="grasps (default 8, as sample.py)")
    ap.add_argument("--guidance", choices=("none", "guided", "refined"), default="none")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--cli", action="store_true", help="also time scripts/sample.py end to end")
    args = ap.parse_args(argv)
    if not Path(args.input).is_file():
        fail(f"--input {args.input} does not exist")
    if args.num < 1:
        fail(f"--num must be at least 1, got {args.num}")

    t0 = time.perf_counter()
    import torch

    import s2hgrasp.diffusion.solvers  # noqa: F401  (diffusers)
    from s2hgrasp.capture.io import quiet_native_output, read_capture
    from s2hgrasp.capture.pipeline import load_sampling_model, write_outputs
    from s2hgrasp.capture.preprocess import prepare_scene
    from s2hgrasp.inference import generate_grasps
    from s2hgrasp.pretrained import SHIPPED_CHECKPOINT
    from s2hgrasp.sampling import SamplingConfig

    with quiet_native_output():
        import pybullet  # noqa: F401
    t_import = time.perf_counter() - t0
    if args.threads is not None:
        torch.set_num_threads(args.threads)

    t0 = time.perf_counter()
    model = load_sampling_model(SHIPPED_CHECKPOINT, device="cpu")
    t_load = time.perf_counter() - t0

    def run(kind: str, steps: int) -> tuple[float, float, float]:
        t0 = time.perf_counter()
        capture = read_capture(args.input)
        scene = prepare_scene(capture.points, units=capture.units)
        t1 = time.perf_counter()
        cfg = SamplingConfig(sampler=kind, steps=steps)
        cfg.guidance.mode = args.guidance
        grasps = generate_grasps(
            scene.points,
            model,
            num=args.num,
            config=cfg,
            seed=0,
            point_labels=scene.labels,
            table_plane=scene.table_plane,
            view_rotation=scene.view_rotation,
        )
        t2 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            header = {"input": {"path": str(args.input)}, "config": {}}
            write_outputs(Path(tmp), scene=scene, grasps=grasps, header=header, render_png=True)
        t3 = time.perf_counter()
        return t1 - t0, t2 - t1, t3 - t2

    run("dpmsolver++", 2)  # warm-up: first calls of torch, pybullet, PIL
    rows = [(kind, steps, *run(kind, steps)) for kind, steps in SETTINGS]

    load = os.getloadavg()
    print(
        f"{args.num} grasps of {Path(args.input).name}, shipped model, guidance {args.guidance}; "
        f"torch {torch.__version__}, {torch.get_num_threads()} threads, "
        f"{os.cpu_count()} CPUs, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}"
    )
    print(f"import (torch, s2hgrasp, diffusers, pybullet): {t_import:.2f} s")
    print(f"load model: {t_load:.2f} s")
    head = f"{'solver':<12} {'steps':>5}  {'read+prep':>9}  {'sampling':>8}  {'write+png':>9}"
    print(head + f"  {'total':>6}  (s; total = load + the three)")
    print("-" * (len(head) + 40))
    for kind, steps, prep, sample, write in rows:
        total = t_load + prep + sample + write
        print(f"{kind:<12} {steps:>5}  {prep:>9.2f}  {sample:>8.2f}  {write:>9.2f}  {total:>6.2f}")
    if args.cli:
        for kind, steps in (("ddim", 50), ("dpmsolver++", 10)):
            with tempfile.TemporaryDirectory() as tmp:
                cmd = [
                    sys.executable,
                    str(ROOT / "scripts" / "sample.py"),
                    "--input",
                    args.input,
                    "--out",
                    str(Path(tmp) / "out"),
                    "--num",
                    str(args.num),
                    "--guidance",
                    args.guidance,
                    "--sampler",
                    kind,
                    "--steps",
                    str(steps),
                ]
                env = dict(os.environ)
                if args.threads is not None:  # torch reads it at start
                    env["OMP_NUM_THREADS"] = str(args.threads)
                t0 = time.perf_counter()
                done = subprocess.run(cmd, capture_output=True, text=True, check=False, env=env)
                wall = time.perf_counter() - t0
            status = "ok" if done.returncode == 0 else f"exit {done.returncode}: {done.stderr}"
            print(f"scripts/sample.py {kind} {steps} steps, fresh process: {wall:.2f} s ({status})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
