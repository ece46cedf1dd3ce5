"""torchrun worker for the DDP tests: trains the tiny task in every process.

    torchrun --standalone --nproc_per_node 2 ddp_worker.py OUT_DIR NAME [--resume CKPT] [k=v ...]

The config is ``tiny_config(OUT_DIR, NAME)`` plus the overrides; each rank prints one line
``rank R/W samples <sorted ids of the first epoch>`` so the test can check the sharding.
"""

import argparse

from tiny_task import TinyDataset, TinyTrainConfig, build_tiny, tiny_config

from s2hgrasp.config import config_to_dict
from s2hgrasp.engine.config import config_from_dict
from s2hgrasp.engine.distributed import setup_distributed, teardown_distributed
from s2hgrasp.engine.train import fit


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("out_dir")
    parser.add_argument("name")
    parser.add_argument("--resume", default=None)
    parser.add_argument("overrides", nargs="*")
    args = parser.parse_args()
    cfg = config_from_dict(
        TinyTrainConfig, config_to_dict(tiny_config(args.out_dir, args.name)), args.overrides
    )
    env = setup_distributed(device="cpu")
    try:
        fit(
            cfg=cfg,
            model=build_tiny(cfg),
            train_set=TinyDataset(40, seed=0),
            val_set=TinyDataset(12, seed=1),
            env=env,
            resume=args.resume,
        )
    finally:
        teardown_distributed()


if __name__ == "__main__":
    main()
