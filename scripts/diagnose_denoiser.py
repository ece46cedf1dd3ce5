"""Print a diffusion checkpoint's Ĥ_0 error per timestep on test scenes (does it read H_t?).

    python scripts/diagnose_denoiser.py CKPT [--data ROOT] [--split view] [--scenes 64]
        [--out table.md]

Evenly spaced scenes of the split's test side, their annotated grasps; the columns are those
of ``s2hgrasp.evaluation.denoiser``. A denoiser whose error is the same at t = 0 as at
t = T − 1 predicts one grasp per cloud, whatever the noise. Bad input exits with status 2
and one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import check_input_file, check_writable_dir, main_wrapper


@main_wrapper("diagnose_denoiser.py")
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("checkpoint", help="a diffusion model's checkpoint (.pt)")
    p.add_argument("--data", help="built dataset root (default: the checkpoint's data.root)")
    p.add_argument("--split", choices=("view", "object"), default="view")
    p.add_argument("--scenes", type=int, default=64, help="evenly spaced test scenes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", help="also write the table to this Markdown file")
    args = p.parse_args(argv)
    check_input_file(Path(args.checkpoint), what="checkpoint")
    if args.scenes < 1:
        raise ValueError(f"--scenes must be >= 1, got {args.scenes}")
    if args.out:
        check_writable_dir(Path(args.out).parent, what="--out")
    import numpy as np
    import torch

    from s2hgrasp.data.dataset import S2HGDataset, collate_samples
    from s2hgrasp.engine.checkpoint import load_checkpoint
    from s2hgrasp.evaluation.denoiser import denoiser_error_by_timestep, format_timestep_errors
    from s2hgrasp.io import atomic_write_text

    loaded = load_checkpoint(args.checkpoint)
    root = Path(args.data) if args.data else Path(loaded.cfg.data.root)
    ds = S2HGDataset(root=root, split=args.split, subset="test")
    if len(ds) == 0:
        raise ValueError(f"{root}: the {args.split} split has no test scene")
    idx = np.unique(np.linspace(0, len(ds) - 1, min(args.scenes, len(ds))).astype(int))
    batch = collate_samples([ds[int(i)] for i in idx])
    with torch.no_grad():
        rows = denoiser_error_by_timestep(
            loaded.model, batch.points.float(), batch.hand.float(), seed=args.seed
        )
    table = format_timestep_errors(rows)
    head = f"{args.checkpoint}: {len(idx)} {args.split}-test scenes of {root}"
    print(head)
    print(table)
    if args.out:
        atomic_write_text(Path(args.out), head + "\n\n" + table + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
