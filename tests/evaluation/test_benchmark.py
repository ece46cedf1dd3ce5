"""The small CPU benchmark's plan: each column's config is what its name says, prerequisites
train first, the scheduler keeps the lane limit and the dependency order, and the evaluation
command names every column with its target role."""

import subprocess
import sys
from pathlib import Path

import pytest
import torch

from s2hgrasp.config import load_config
from s2hgrasp.engine.checkpoint import CHECKPOINT_FORMAT
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.evaluation.benchmark import (
    SMALL_BENCHMARK,
    Training,
    eval_command,
    plan,
    run_trainings,
    training_done,
)

ROOT = Path(__file__).resolve().parents[2]


def _cfg(path):
    return load_config(TrainConfig, ROOT / path)


def test_view_columns_differ_from_ours_only_where_their_names_say():
    ours, gc, no_gp, no_he = (_cfg(r.config) for r in SMALL_BENCHMARK["view"])
    assert ours.arch == "s2hgrasp" and ours.model.use_global_perception
    assert ours.model.use_hand_encoder and ours.data.split == "view"
    assert gc.arch == "graspcvae"
    assert gc.baseline.graspcvae.loss.penetration == ours.model.loss.penetration
    assert not no_gp.model.use_global_perception and no_gp.model.use_hand_encoder
    assert no_he.model.use_global_perception and not no_he.model.use_hand_encoder
    for other in (gc, no_gp, no_he):  # same data, budget and optimizer as ours
        assert other.data == ours.data and other.schedule == ours.schedule
        assert other.optim == ours.optim and other.init_from is None
        assert other.run.name != ours.run.name
    for other in (no_gp, no_he):
        assert other.model.encoder == ours.model.encoder
        assert other.model.loss == ours.model.loss


def test_object_columns_use_the_object_split_weights_and_one_pcn():
    ours, gc, pcn_gc, pcn_dg = (_cfg(r.config) for r in SMALL_BENCHMARK["object"])
    pcn = _cfg("configs/small/pcn_object.yaml")
    for cfg in (ours, gc, pcn_gc, pcn_dg, pcn):
        assert cfg.data.split == "object" and cfg.schedule == ours.schedule
    assert (ours.model.loss.param, ours.model.loss.penetration) == (250.0, 20.0)
    w = gc.baseline.graspcvae.loss
    assert (w.param, w.penetration) == (250.0, 20.0)
    assert pcn.arch == "pcn" and (pcn_gc.arch, pcn_dg.arch) == ("pcn_gc", "pcn_dg")
    pcn_ckpt = Path(pcn.run.out_dir) / pcn.run.name / "ckpt_last.pt"
    assert pcn_gc.init_from == pcn_ckpt and pcn_dg.init_from == pcn_ckpt
    assert pcn_gc.baseline.pcn == pcn.baseline.pcn == pcn_dg.baseline.pcn
    assert not pcn_dg.model.use_global_perception


def test_plan_puts_prerequisites_first_and_lists_each_run_once():
    trainings = plan("object")
    configs = [t.config for t in trainings]
    assert len(configs) == len(set(configs)) == 5
    assert configs.index("configs/small/pcn_object.yaml") < configs.index(
        "configs/small/pcn_gc_object.yaml"
    )
    assert len({t.run_dir for t in plan("view") + trainings}) == 9
    with pytest.raises(ValueError, match="unknown benchmark split"):
        plan("ho3d")


def test_eval_command_names_every_column_and_role():
    argv = eval_command("view", out=Path("outputs/x"), max_scenes=50)
    names = [argv[i + 1] for i, a in enumerate(argv) if a == "--name"]
    assert names == [r.name for r in SMALL_BENCHMARK["view"]]
    ckpts = [argv[i + 1] for i, a in enumerate(argv) if a == "--checkpoint"]
    assert ckpts[0] == "runs/small_cpu/ckpt_last.pt"
    roles = argv[argv.index("--roles") + 1]
    assert roles == "ours=Ours,gc=GC,no_gp=DG w/o GP"
    assert argv[argv.index("--max-scenes") + 1] == "50"


def _write_ckpt(path: Path, epoch: int) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    state = {"epoch": epoch, "step": 0, "samples_in_epoch": 0}
    payload = {"format": CHECKPOINT_FORMAT, "config": {}, "model": {}, "optimizer": None}
    payload.update(scheduler=None, state=state, rng=[], metrics={}, accumulators=[])
    torch.save(payload, path)


def test_training_done_reads_the_epochs_of_the_checkpoint(tmp_path):
    t = Training("c.yaml", tmp_path / "run", epochs=3, needs=())
    assert not training_done(t)
    _write_ckpt(t.checkpoint, 2)  # killed mid-run
    assert not training_done(t)
    _write_ckpt(t.checkpoint, 3)
    assert training_done(t)


def test_scheduler_keeps_lanes_and_dependencies(tmp_path):
    """Fake trainings that log start and end to a file and write a finished checkpoint."""
    events = tmp_path / "events.txt"

    def fake(name, needs=()):
        return Training(name, tmp_path / name, epochs=1, needs=needs)

    trainings = [fake("a"), fake("b"), fake("c", needs=("a",)), fake("d")]
    _write_ckpt(trainings[3].checkpoint, 1)  # d finished before: not run again
    fake_train = tmp_path / "fake_train.py"
    fake_train.write_text(
        "import pathlib, sys, time\n"
        "import torch\n"
        "name, events, ckpt = sys.argv[1:]\n"
        "open(events, 'a').write(f'start {name}\\n')\n"
        "time.sleep(0.3)\n"
        "pathlib.Path(ckpt).parent.mkdir(parents=True, exist_ok=True)\n"
        "state = {'epoch': 1, 'step': 0, 'samples_in_epoch': 0}\n"
        f"torch.save({{'format': {CHECKPOINT_FORMAT!r}, 'config': {{}}, 'model': {{}},\n"
        "  'optimizer': None, 'scheduler': None, 'state': state, 'rng': [], 'metrics': {},\n"
        "  'accumulators': []}, ckpt)\n"
        "open(events, 'a').write(f'end {name}\\n')\n"
    )

    def argv(t):
        return [sys.executable, str(fake_train), t.config, str(events), str(t.checkpoint)]

    walls = run_trainings(
        trainings,
        lanes=2,
        threads=1,
        log_dir=tmp_path / "logs",
        argv=argv,
        poll_s=0.05,
        echo=lambda _: None,
    )
    assert set(walls) == {"a", "b", "c"}
    lines = events.read_text().split()
    log = list(zip(lines[::2], lines[1::2], strict=True))
    assert ("start", "d") not in log
    running, most = set(), 0
    for kind, name in log:
        running = running | {name} if kind == "start" else running - {name}
        most = max(most, len(running))
    assert most <= 2
    assert log.index(("start", "c")) > log.index(("end", "a"))
    assert all(training_done(t) for t in trainings)


def test_scheduler_stops_on_a_failed_training(tmp_path):
    trainings = [Training("a", tmp_path / "a", 1, ()), Training("b", tmp_path / "b", 1, ("a",))]
    with pytest.raises(RuntimeError, match="trainings failed: a"):
        run_trainings(
            trainings,
            lanes=1,
            threads=1,
            log_dir=tmp_path,
            poll_s=0.05,
            echo=lambda _: None,
            argv=lambda t: [sys.executable, "-c", "raise SystemExit(3)"],
        )
    assert not (tmp_path / "b").exists()


def test_run_benchmark_dry_run_prints_the_plan():
    out = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "run_benchmark.py"),
            "--split",
            "object",
            "--dry-run",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=True,
    ).stdout
    assert "configs/small/pcn_object.yaml" in out and "scripts/eval.py --split object" in out
