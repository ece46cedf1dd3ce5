"""Evaluate grasp generators on the S2HGD test split or on a folder of unseen meshes.

    python scripts/eval.py --checkpoint runs/s2hgrasp_view/ckpt_last.pt --split view
    python scripts/eval.py --checkpoint GC.pt --checkpoint OURS.pt --name GC --name Ours \\
        --split object --samples 5
    python scripts/eval.py --checkpoint OURS.pt --objects data/meshes/ho3d --poses 2 --views 3
    python scripts/eval.py ... --shard 0/4       # one of 4 shards; the last to finish merges
    python scripts/eval.py --merge --out DIR      # merge finished shards by hand
    python scripts/eval.py --checkpoint OURS.pt --checkpoint OURS.pt@refined --split view

--guidance none|guided|refined sets the physics guidance of every method (default none: the
generators as trained); CKPT@MODE sets one method's, so one checkpoint can be scored as "Ours"
and "Ours + guidance + refinement". --sampler ddim|dpmsolver++ and --steps N choose the
solver, --eta E the DDIM η, --repulsion W the weight of
the repulsion between the grasps of one scene in guided / refined sampling (default 0, off).
--config FILE starts every method from a scripts/sample.py settings file's sampling section
(e.g. configs/sample/edm_head.yaml: η, refinement, selection); the flags apply on top of it,
and the guidance mode is always --guidance's (or CKPT@MODE's), not the file's.
The guidance settings go into summary.json.

Per-cloud diversity: every method draws max(K, D) grasps per scene in one sampling call
(--samples K, --diversity-samples D, default 8; guidance and refinement apply to all of them);
the physics metrics score the first K (K = 1 by default, so the simulations do not grow), the
per-cloud rows of the table measure the first D: wrist spread (cm, RMS distance of the wrist
joints from their mean), mean pairwise rotation angle (°), σ²_axis / σ²_angle within the cloud,
the number of distinct grasps (two grasps are one when their wrists are within 2 cm AND their
global orientations within 30°, complete linkage) and the share of clouds with ≥ 3 distinct
grasps. --diversity-samples 0 (or 1) leaves those rows empty.

Writes into --out: grasps.csv (one row per grasp, GT included), summary.json, table.md (the
paper's Table 1 layout), per_category.md, tradeoff.png (Fig. 4), renders/ (best and worst
cases), perception.md and a .s2hgrasp-eval marker. perception.md (printed under the table, also
in summary.json) judges Global Perception alone: GSP Chamfer distance (cm; ½ (acc + comp), the
mean of the two directed mean nearest-neighbour distances) and F-score at 1 cm against 16384
points sampled on the true object mesh, camera frame, beside the input's observed object points
as a do-nothing row; GCP accuracy and macro-F1 over the split's categories
(s2hgrasp.metrics.perception). A non-empty --out is refused unless --overwrite, which
clears what a previous eval.py run wrote there (and refuses a folder eval.py did not write).
Shards share their --out: they accept a folder of unfinished shards, never --overwrite.
key=value arguments override the checkpoints' stored configs. Bad input exits with status 2
and one line on stderr.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from s2hgrasp.cli import (
    check_config_file,
    check_input_file,
    check_writable_dir,
    fail,
    main_wrapper,
)
from s2hgrasp.sharding import Shard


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
    p.add_argument(
        "--samples", type=int, default=1, help="grasps per scene scored by the metrics (K)"
    )
    p.add_argument(
        "--diversity-samples",
        type=int,
        default=8,
        help="grasps drawn per scene for the per-cloud diversity (default 8; 0 or 1: none); "
        "only the first K are simulated",
    )
    p.add_argument(
        "--guidance",
        choices=("none", "guided", "refined"),
        default="none",
        help="physics guidance of every method (default none; a --checkpoint CKPT@MODE "
        "sets one method's)",
    )
    p.add_argument(
        "--config",
        help="a scripts/sample.py settings file (YAML): its sampling section is every method's "
        "solver and guidance settings, under the flags below",
    )
    p.add_argument("--sampler", choices=("ddim", "dpmsolver++"), help="the solver (default: ddim)")
    p.add_argument("--steps", type=int, help="solver steps (default: the model's)")
    p.add_argument("--eta", type=float, help="DDIM eta (default: the model's)")
    p.add_argument(
        "--repulsion",
        type=float,
        help="weight of the repulsion between a scene's grasps in guidance (default 0: off)",
    )
    p.add_argument(
        "--guidance-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a GuidanceConfig setting for every method, e.g. object_estimate=completion "
        "or weights.fingertips=15 (repeatable)",
    )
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
    p.add_argument(
        "--overwrite", action="store_true", help="replace a previous evaluation in --out"
    )
    p.add_argument("overrides", nargs="*", help="key=value overrides of the checkpoint configs")
    return p


def _roles(text: str | None) -> dict[str, str] | None:
    if not text:
        return None
    pairs = [item.split("=", 1) for item in text.split(",") if item.strip()]
    if any(len(p) != 2 or not p[0] or not p[1] for p in pairs):
        raise ValueError(f"--roles must look like ours=COL,gc=COL, got {text!r}")
    return {k.strip(): v.strip() for k, v in pairs}


def _checkpoint_path(spec: str) -> Path:
    """CKPT of ``CKPT`` or ``CKPT@MODE`` (``s2hgrasp.evaluation.run.split_method_spec``)."""
    head, sep, tail = spec.rpartition("@")
    return Path(head) if sep and tail in ("none", "guided", "refined") else Path(spec)


def _default_out(args: argparse.Namespace) -> Path:
    """outputs/eval/<names or run folders>_<test set> (the same rule as run_evaluation_cli)."""
    names = args.name
    stems = (
        "-".join(names)
        if names
        else "-".join(_checkpoint_path(c).parent.name for c in args.checkpoint)
    )
    test = f"objects-{Path(args.objects).name}" if args.objects else str(args.split)
    return Path("outputs") / "eval" / f"{stems}_{test}"


def _check_args(args: argparse.Namespace) -> Path:
    """What can be checked before torch is imported; returns --out (ready for the run)."""
    from s2hgrasp.io import EVAL_OUTPUTS

    if not args.checkpoint:
        fail("give at least one --checkpoint")
    if (args.split is None) == (args.objects is None):
        fail("give exactly one of --split view|object and --objects FOLDER")
    for spec in args.checkpoint:
        check_input_file(_checkpoint_path(spec), what="checkpoint")
    if args.steps is not None and args.steps < 1:
        fail(f"--steps must be at least 1, got {args.steps}")
    if args.samples < 1:
        fail(f"--samples must be at least 1, got {args.samples}")
    if args.diversity_samples < 0:
        fail(f"--diversity-samples must be >= 0, got {args.diversity_samples}")
    if args.eta is not None and args.eta < 0:
        fail(f"--eta must be >= 0, got {args.eta}")
    if args.repulsion is not None and not args.repulsion >= 0:
        fail(f"--repulsion must be >= 0, got {args.repulsion}")
    for item in args.guidance_set:
        if "=" not in item or item.startswith("mode="):
            fail(f"--guidance-set takes KEY=VALUE (not mode: use --guidance), got {item!r}")
    for flag, folder in (("--objects", args.objects), ("--data", args.data)):
        if folder is not None and not Path(folder).is_dir():
            fail(f"{flag} {folder} is not a folder")
    if args.data_config is not None:
        check_config_file(args.data_config, what="--data-config")
    if args.config is not None:
        check_config_file(args.config, what="--config")
    _roles(args.roles)
    out = Path(args.out) if args.out else _default_out(args)
    check_writable_dir(out)
    if Shard.parse(args.shard).count > 1:
        # Shards share the folder: it may hold other shards' results, never a finished report.
        if args.overwrite:
            fail("--overwrite cannot be used with --shard K/N (N > 1): the shards share --out")
        EVAL_OUTPUTS.check(out, overwrite=True)
        if (out / "summary.json").exists():
            fail(f"--out {out} holds a finished evaluation; give the shards a new --out")
    else:
        EVAL_OUTPUTS.check(out, overwrite=args.overwrite)
    return out


def _print_perception(report: object) -> None:
    """The Global Perception block under the table (reports without one print nothing)."""
    path = getattr(report, "perception_md", None)
    if path is not None:
        print(path.read_text(), end="")


def _merge(args: argparse.Namespace) -> int:
    from s2hgrasp.io import EVAL_OUTPUTS

    if not args.out:
        fail("--merge needs --out")
    if not Path(args.out).is_dir():
        fail(f"--out {args.out} is not a folder")
    EVAL_OUTPUTS.check(args.out, overwrite=True)
    from s2hgrasp.evaluation.run import merge_evaluation

    files = merge_evaluation(out_dir=args.out, renders=args.renders)
    EVAL_OUTPUTS.mark(args.out)
    print(files.table_md.read_text(), end="")
    _print_perception(files)
    return 0


def _sampling_config(args: argparse.Namespace):
    """Every method's ``SamplingConfig``: the ``sampling`` section of ``--config`` (a
    ``scripts/sample.py`` settings file) or the defaults, then --sampler / --steps / --eta where
    given, then --guidance, --guidance-set and --repulsion on its guidance."""
    import dataclasses

    from s2hgrasp.capture.pipeline import SampleConfig
    from s2hgrasp.config import load_config

    settings = [f"mode={args.guidance}", *args.guidance_set]
    if args.repulsion is not None:
        settings.append(f"weights.repulsion={args.repulsion}")
    overrides = tuple(f"sampling.guidance.{item}" for item in settings)
    sampling = load_config(SampleConfig, args.config, overrides).sampling
    given = {"sampler": args.sampler, "steps": args.steps, "eta": args.eta}
    sampling = dataclasses.replace(sampling, **{k: v for k, v in given.items() if v is not None})
    sampling.validate()  # the solver settings and the guidance's
    return sampling


@main_wrapper("eval.py", extra=(TypeError, RuntimeError))
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.merge:
        return _merge(args)
    from s2hgrasp.io import EVAL_OUTPUTS

    out = _check_args(args)
    if args.overwrite:
        removed = EVAL_OUTPUTS.clear(out)
        if removed:
            print(f"removed {len(removed)} outputs of a previous evaluation from {out}")
    from s2hgrasp.evaluation.run import EvalOptions, run_evaluation_cli

    shard = Shard.parse(args.shard)
    sampling = _sampling_config(args)
    options = EvalOptions(
        samples=args.samples,
        diversity_samples=args.diversity_samples,
        sampling=sampling,
        batch_size=args.batch_size,
        seed=args.seed,
        metrics=tuple(m.strip() for m in args.metrics.split(",") if m.strip()),
        workers=args.workers,
        shard=(shard.index, shard.count),
        device=args.device,
    )
    run = run_evaluation_cli(
        checkpoints=list(args.checkpoint),
        names=args.name,
        split=args.split,
        data=args.data,
        max_scenes=args.max_scenes,
        objects=args.objects,
        units=args.units,
        poses=args.poses,
        views=args.views,
        data_config=args.data_config,
        out=str(out),
        options=options,
        overrides=tuple(args.overrides),
        renders=args.renders,
        roles=_roles(args.roles),
    )
    EVAL_OUTPUTS.mark(out)
    if run.report is None:
        print(f"shard done: {run.shard_csv} ({len(run.records)} grasps); waiting for the others")
    else:
        print(run.report.table_md.read_text(), end="")
        _print_perception(run.report)
        print(f"outputs in {run.report.table_md.parent}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
