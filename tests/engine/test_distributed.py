"""DDP: 2 CPU processes on gloo through torchrun, samplers, devices."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from tiny_task import TinyDataset, build_tiny, tiny_config
from torch.utils.data.distributed import DistributedSampler

from s2hgrasp.engine.checkpoint import read_checkpoint
from s2hgrasp.engine.distributed import ResumableDistributedSampler, ShardSampler
from s2hgrasp.engine.logging import read_log
from s2hgrasp.engine.train import fit

HERE = Path(__file__).parent
DETERMINISTIC = ["model.noise=0.0", "model.dropout=0.0"]


def _torchrun(out_dir: Path, name: str, *args: str) -> None:
    cmd = [
        sys.executable,
        "-m",
        "torch.distributed.run",
        "--standalone",
        "--nproc_per_node",
        "2",
        str(HERE / "ddp_worker.py"),
        str(out_dir),
        name,
        *args,
    ]
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run(cmd, cwd=HERE, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]


def test_ddp_two_processes_equal_one_process_with_twice_the_batch(
    tmp_path, tiny_train_set, tiny_val_set
):
    """2 ranks × batch 4 average their gradients: the same steps as 1 process × batch 8.

    The DistributedSampler gives rank r the indices perm[r::2], so the union of the ranks'
    k-th batches is the single process's k-th batch; a deterministic model must then reach the
    same parameters (to float rounding). Crossing an epoch boundary and a validation checks
    set_epoch and the sharded validation reduce as well.
    """
    _torchrun(tmp_path, "ddp", "data.batch_size=4", "schedule.max_steps=7", *DETERMINISTIC)
    single = tiny_config(
        tmp_path, "single", schedule={"max_steps": 7}, model={"noise": 0.0, "dropout": 0.0}
    )
    res = fit(cfg=single, model=build_tiny(single), train_set=tiny_train_set, val_set=tiny_val_set)
    ddp = read_checkpoint(tmp_path / "ddp" / "ckpt_last.pt")
    one = read_checkpoint(res.last_checkpoint)
    assert (ddp.state.epoch, ddp.state.step) == (one.state.epoch, one.state.step) == (1, 7)
    assert ddp.state.samples_in_epoch * 2 == one.state.samples_in_epoch  # per process
    assert len(ddp.rng) == 2  # both ranks' RNG states were gathered
    assert not torch.equal(ddp.rng[0]["torch"], ddp.rng[1]["torch"])  # seeded per rank
    for k, v in one.model.items():
        torch.testing.assert_close(ddp.model[k], v, rtol=0, atol=1e-6)
    # The validation means over the 12 samples sharded 6 + 6 equal the single-process means.
    assert ddp.metrics.keys() == one.metrics.keys()
    for k in one.metrics:
        assert ddp.metrics[k] == pytest.approx(one.metrics[k], abs=1e-6)
    # One log, written by rank 0 only: every record once.
    steps = [(r["kind"], r["step"]) for r in read_log(tmp_path / "ddp" / "metrics.jsonl")]
    assert steps == [(r["kind"], r["step"]) for r in read_log(res.run_dir / "metrics.jsonl")]
    assert (tmp_path / "ddp" / "config.yaml").is_file()


@pytest.mark.slow
def test_ddp_resume_equals_straight_ddp_run(tmp_path):
    """Mid-epoch DDP checkpoint + resume == uninterrupted DDP run (per-rank RNG restored)."""
    _torchrun(tmp_path, "straight", "schedule.max_steps=8")
    _torchrun(tmp_path, "split", "schedule.max_steps=3")
    _torchrun(
        tmp_path,
        "split",
        "schedule.max_steps=8",
        "--resume",
        str(tmp_path / "split" / "ckpt_last.pt"),
    )
    a = read_checkpoint(tmp_path / "straight" / "ckpt_last.pt")
    c = read_checkpoint(tmp_path / "split" / "ckpt_last.pt")
    assert a.state == c.state
    for k in a.model:
        assert torch.equal(a.model[k], c.model[k]), k


def test_resumable_sampler_matches_torch_and_skips(tiny_train_set):
    n = len(tiny_train_set)
    for world in (1, 2, 3):
        seen = []
        for rank in range(world):
            ours = ResumableDistributedSampler(
                tiny_train_set, num_replicas=world, rank=rank, seed=5
            )
            ref = DistributedSampler(
                tiny_train_set, num_replicas=world, rank=rank, seed=5, drop_last=True
            )
            ours.set_epoch(3)
            ref.set_epoch(3)
            full = list(ours)
            assert full == list(ref)
            ours.set_start(4)
            assert list(ours) == full[4:] and len(ours) == len(full) - 4
            ours.set_epoch(4)  # a new epoch starts from its beginning, in a new order
            assert len(list(ours)) == len(full) and list(ours) != full
            seen += full
        assert len(seen) == len(set(seen)) == (n // world) * world
    with pytest.raises(ValueError, match="sampler start"):
        ours.set_start(10_000)


def test_shard_sampler_covers_each_index_once():
    shards = [list(ShardSampler(11, num_replicas=3, rank=r)) for r in range(3)]
    assert sorted(i for s in shards for i in s) == list(range(11))


def test_tiny_dataset_is_deterministic():
    assert torch.equal(TinyDataset(4, seed=0)[2]["points"], TinyDataset(4, seed=0)[2]["points"])
