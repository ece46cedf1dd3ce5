"""The small CPU benchmark of the paper's comparisons: which runs make each table, and running them.

A table (one per split) has columns: the ground truth and one generator per row of
:data:`SMALL_BENCHMARK`. Each row is a training config; rows may need another run first (the
two-stage rows need the PCN of ``configs/small/pcn_object.yaml``). :func:`plan` lists the
trainings a table needs in dependency order, :func:`run_trainings` runs them ``lanes`` at a time
(each on ``threads`` cores, resuming a killed run where it stopped), and :func:`eval_command`
gives the ``scripts/eval.py`` call that scores every column side by side.
"""

from __future__ import annotations

import dataclasses
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from s2hgrasp.config import load_config
from s2hgrasp.engine.checkpoint import read_checkpoint
from s2hgrasp.engine.config import TrainConfig, run_dir_of

__all__ = [
    "Row",
    "Training",
    "SMALL_BENCHMARK",
    "plan",
    "training_done",
    "run_trainings",
    "eval_command",
    "GUIDANCE_COLUMNS",
]

ROOT = Path(__file__).resolve().parents[2]


@dataclasses.dataclass(frozen=True)
class Row:
    """One column of a benchmark table: its name, its training config and its target role
    (``ours``, ``gc``, ``no_gp``, ``pcn_gc``, ``pcn_dg`` or None; see
    ``s2hgrasp.evaluation.report.check_targets``). needs: configs to train before this one."""

    name: str
    config: str
    role: str | None = None
    needs: tuple[str, ...] = ()


SMALL_BENCHMARK: dict[str, tuple[Row, ...]] = {
    "view": (
        Row("Ours", "configs/small_cpu.yaml", "ours"),
        Row("GC", "configs/small/gc_view.yaml", "gc"),
        Row("DG w/o GP", "configs/small/dg_no_gp_view.yaml", "no_gp"),
        Row("Ours w/o hand enc.", "configs/small/dg_no_hand_encoder_view.yaml"),
    ),
    "object": (
        Row("Ours", "configs/small/s2hgrasp_object.yaml", "ours"),
        Row("GC", "configs/small/gc_object.yaml", "gc"),
        Row(
            "PCN+GC",
            "configs/small/pcn_gc_object.yaml",
            "pcn_gc",
            needs=("configs/small/pcn_object.yaml",),
        ),
        Row(
            "PCN+DG",
            "configs/small/pcn_dg_object.yaml",
            "pcn_dg",
            needs=("configs/small/pcn_object.yaml",),
        ),
    ),
}


# Extra columns of ``eval_command(guidance_columns=True)``: role -> (name suffix, guidance mode).
GUIDANCE_COLUMNS: dict[str, tuple[tuple[str, str], ...]] = {
    "ours": ((" + guidance", "guided"), (" + guidance + refinement", "refined")),
    "gc": ((" + refinement", "refined"),),
}


@dataclasses.dataclass(frozen=True)
class Training:
    """A training run of the plan: its config, run directory, epochs and prerequisites."""

    config: str
    run_dir: Path
    epochs: int
    needs: tuple[str, ...]

    @property
    def checkpoint(self) -> Path:
        return self.run_dir / "ckpt_last.pt"


def _training(config: str, needs: tuple[str, ...], root: Path) -> Training:
    path = root / config
    if not path.is_file():
        raise FileNotFoundError(f"benchmark config {config} does not exist")
    cfg = load_config(TrainConfig, path)
    run_dir = run_dir_of(cfg)
    if not run_dir.is_absolute():
        run_dir = root / run_dir
    return Training(config, run_dir, cfg.schedule.epochs, needs)


def plan(split: str, *, root: Path = ROOT) -> list[Training]:
    """The trainings the table of ``split`` needs, prerequisites first, each once."""
    if split not in SMALL_BENCHMARK:
        raise ValueError(f"unknown benchmark split {split!r}; use {', '.join(SMALL_BENCHMARK)}")
    out: dict[str, Training] = {}
    for row in SMALL_BENCHMARK[split]:
        for need in row.needs:
            if need not in out:
                out[need] = _training(need, (), root)
        if row.config not in out:
            out[row.config] = _training(row.config, row.needs, root)
    return list(out.values())


def training_done(training: Training) -> bool:
    """Whether the run directory holds a checkpoint that completed every epoch."""
    if not training.checkpoint.is_file():
        return False
    return read_checkpoint(training.checkpoint).state.epoch >= training.epochs


def _train_argv(training: Training, threads: int, extra: Sequence[str]) -> list[str]:
    return [
        sys.executable,
        str(ROOT / "scripts" / "train.py"),
        "--config",
        training.config,
        "--resume",  # no value: continue from ckpt_last.pt when there is one, else start
        f"run.num_threads={threads}",
        "run.progress=false",
        *extra,
    ]


def run_trainings(
    trainings: Sequence[Training],
    *,
    lanes: int,
    threads: int,
    log_dir: Path,
    extra: Sequence[str] = (),
    root: Path = ROOT,
    echo: Callable[[str], None] = print,
    poll_s: float = 5.0,
    argv: Callable[[Training], list[str]] | None = None,
) -> dict[str, float]:
    """Run the unfinished trainings, ``lanes`` at a time, a training only once its
    prerequisites finished. Each writes ``log_dir/<run name>.log``. Returns the wall seconds of
    each training run here (finished ones are skipped). Raises RuntimeError when one fails (the
    others already started are left to finish). argv: the command of a training (default
    ``scripts/train.py --config CONFIG --resume`` with ``threads`` and ``extra``)."""
    if lanes < 1 or threads < 1:
        raise ValueError(f"lanes and threads must be >= 1, got {lanes} and {threads}")
    log_dir.mkdir(parents=True, exist_ok=True)
    pending = [t for t in trainings if not training_done(t)]
    finished = {t.config for t in trainings if t not in pending}
    for t in trainings:
        if t.config in finished:
            echo(f"done already: {t.config} ({t.checkpoint})")
    running: dict[str, tuple[subprocess.Popen, float, Training]] = {}
    walls: dict[str, float] = {}
    failed: list[str] = []
    while pending or running:
        for config, (proc, start, t) in list(running.items()):
            if proc.poll() is None:
                continue
            del running[config]
            wall = time.monotonic() - start
            if proc.returncode == 0:
                finished.add(config)
                walls[config] = wall
                echo(f"finished {config} in {wall / 60:.1f} min")
            else:
                failed.append(config)
                echo(
                    f"FAILED {config} (exit {proc.returncode}); see {log_dir / t.run_dir.name}.log"
                )
        ready = [t for t in pending if all(n in finished for n in t.needs)]
        if failed:
            ready = []
            pending = []
        while ready and len(running) < lanes:
            t = ready.pop(0)
            pending.remove(t)
            log = log_dir / f"{t.run_dir.name}.log"
            echo(f"training {t.config} on {threads} thread(s), log {log}")
            with log.open("a") as fh:
                command = argv(t) if argv is not None else _train_argv(t, threads, extra)
                proc = subprocess.Popen(command, cwd=root, stdout=fh, stderr=subprocess.STDOUT)
            running[t.config] = (proc, time.monotonic(), t)
        if pending and not running and not ready:
            missing = sorted({n for t in pending for n in t.needs} - finished)
            raise RuntimeError(f"prerequisites not in the plan: {', '.join(missing)}")
        if running:
            time.sleep(poll_s)
    if failed:
        raise RuntimeError(f"trainings failed: {', '.join(failed)}")
    return walls


def eval_command(
    split: str,
    *,
    out: Path,
    max_scenes: int | None = None,
    workers: int = 2,
    root: Path = ROOT,
    guidance_columns: bool = False,
) -> list[str]:
    """The ``scripts/eval.py`` call (run from ``root``) that scores every row of ``split`` side
    by side (GT first), with the target checks of each row's role.

    guidance_columns: also score the "ours" row with guided sampling ("Ours + guidance") and
    with guided sampling + refinement ("Ours + guidance + refinement"), and the "gc" row with
    refinement ("GC + refinement"): the same checkpoints, passed as ``CKPT@MODE``
    (:data:`GUIDANCE_COLUMNS`)."""
    rows = SMALL_BENCHMARK[split]
    trainings = {t.config: t for t in plan(split, root=root)}
    argv = [sys.executable, "scripts/eval.py", "--split", split]
    extra: list[str] = []
    for row in rows:
        ckpt = trainings[row.config].checkpoint
        shown = ckpt.relative_to(root) if ckpt.is_relative_to(root) else ckpt
        argv += ["--checkpoint", str(shown), "--name", row.name]
        if guidance_columns:
            for suffix, mode in GUIDANCE_COLUMNS.get(row.role or "", ()):
                extra += ["--checkpoint", f"{shown}@{mode}", "--name", f"{row.name}{suffix}"]
    argv += extra
    roles = ",".join(f"{r.role}={r.name}" for r in rows if r.role)
    argv += ["--roles", roles, "--workers", str(workers), "--out", str(out)]
    argv += ["--overwrite"]  # the benchmark owns its folder: a rerun replaces the last table
    if max_scenes is not None:
        argv += ["--max-scenes", str(max_scenes)]
    return argv
