"""Train the holding critic: refined grasps on a dataset's training scenes, simulated, learned.

    python scripts/train_critic.py --data data/built/small_table [--checkpoint CKPT]
        [--split view] [--scenes 1000] [--grasps 8] [--epochs 8] [--workers 2]
        [--out runs/critic_small] [--export s2hgrasp/pretrained/holding_critic.pt]
        [--max-depth CM] [--guidance-set KEY=VALUE ...]

1. Candidates: for ``--scenes`` evenly spaced scenes of the split's *training* side, the
   generator (default: the shipped model) draws ``--grasps`` grasps each with guidance and
   refinement (DPM-Solver++, 10 steps, the default ``GuidanceConfig`` with ``--guidance-set``
   on top), exactly as ``scripts/eval.py CKPT@refined`` would, and every grasp is simulated
   against the scene's true mesh (``s2hgrasp.metrics``: displacement, depth, contact). They are
   written to ``OUT/candidates/`` in chunks of 128 scenes, each under a temporary name first;
   a killed run resumes at the first missing chunk (and refuses candidates drawn with other
   settings: data, split, scenes, grasps, checkpoint, seed, guidance).
2. Fit: ``s2hgrasp.guidance.critic.HoldingCritic`` learns "the object moved less than 2 cm"
   (with ``--max-depth``: and the hand penetrated the true object less than CM) from the hand
   and the observed object points only (never the mesh). A sixth of the objects
   (seeded) are held out as validation; the table printed per 5 epochs gives the loss and the
   ROC AUC on training and held-out objects, and the last line what choosing the best-scored
   of each held-out scene's grasps would have given (first drawn / critic / oracle).
   Writes ``OUT/critic.pt`` (and ``--export``), ``OUT/critic.json`` (the settings, history and
   selection) and ``OUT/critic_training.png``.

The true meshes are read to make the labels, as a generator's training reads annotated grasps;
the critic itself never sees them. Bad input exits with status 2 and one line on stderr.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from s2hgrasp.cli import check_input_file, fail, main_wrapper

CHUNK_SCENES = 128


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", required=True, help="built dataset root")
    p.add_argument("--checkpoint", help="grasp generator (default: the shipped model)")
    p.add_argument("--split", choices=("view", "object"), default="view")
    p.add_argument("--scenes", type=int, default=1000, help="training scenes (evenly spaced)")
    p.add_argument("--grasps", type=int, default=8, help="refined grasps per scene")
    p.add_argument("--epochs", type=int, default=8)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=2, help="simulation processes")
    p.add_argument("--threads", type=int, default=2, help="torch threads")
    p.add_argument("--out", default="runs/critic", help="output folder (resumes there)")
    p.add_argument("--export", help="also write the critic here")
    p.add_argument(
        "--max-depth",
        type=float,
        metavar="CM",
        help="label a grasp held only if it also penetrates the true object less than this "
        "(cm; default: any depth)",
    )
    p.add_argument(
        "--guidance-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a GuidanceConfig setting of the candidates' sampling (repeatable)",
    )
    return p


@main_wrapper("train_critic.py")
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.scenes < 2 or args.grasps < 1 or args.epochs < 1:
        fail("--scenes must be >= 2, --grasps and --epochs >= 1")
    if args.max_depth is not None and not args.max_depth > 0:
        fail(f"--max-depth must be > 0 cm, got {args.max_depth}")
    check_input_file(Path(args.data) / "index.json", what="--data (a built dataset)")
    if args.checkpoint is not None:
        check_input_file(args.checkpoint, what="--checkpoint")

    import numpy as np
    import torch
    from tqdm import tqdm

    from s2hgrasp.config.core import apply_overrides, config_to_dict, from_dict
    from s2hgrasp.evaluation.run import EvalOptions, evaluate_model, load_generator
    from s2hgrasp.evaluation.scenes import DatasetScenes
    from s2hgrasp.guidance.config import GuidanceConfig
    from s2hgrasp.guidance.critic import (
        HELD_CM,
        HoldingCritic,
        candidate_features,
        critic_hand_ids,
        fit_critic,
        save_critic,
        selection_stats,
    )
    from s2hgrasp.pretrained import SHIPPED_CHECKPOINT
    from s2hgrasp.sampling import SamplingConfig

    torch.set_num_threads(args.threads)
    out = Path(args.out)
    cand = out / "candidates"
    cand.mkdir(parents=True, exist_ok=True)
    ckpt = Path(args.checkpoint) if args.checkpoint else SHIPPED_CHECKPOINT
    try:
        guidance = from_dict(
            GuidanceConfig,
            apply_overrides(config_to_dict(GuidanceConfig(mode="refined")), args.guidance_set),
        )
        guidance = dataclasses.replace(guidance, mode="refined")
        guidance.validate()
    except (TypeError, ValueError, KeyError) as err:
        fail(f"--guidance-set: {err}")
    settings = {
        "data": str(Path(args.data).resolve()),
        "split": args.split,
        "scenes": args.scenes,
        "grasps": args.grasps,
        "checkpoint": str(ckpt.resolve()),
        "seed": args.seed,
        "guidance": config_to_dict(guidance),
    }
    stamp = cand / "settings.json"
    if stamp.is_file():
        if json.loads(stamp.read_text()) != json.loads(json.dumps(settings)):
            fail(f"{cand} holds candidates drawn with other settings; use another --out")
    else:
        tmp = stamp.with_name(stamp.name + ".tmp")
        tmp.write_text(json.dumps(settings, indent=2))
        tmp.replace(stamp)
    model, _ = load_generator(ckpt)
    scene_set = DatasetScenes(
        root=args.data, split=args.split, subset="train", max_scenes=args.scenes
    )
    options = EvalOptions(
        samples=args.grasps,
        diversity_samples=0,
        sampling=SamplingConfig(sampler="dpmsolver++", steps=10, guidance=guidance),
        metrics=("displacement", "penetration_depth", "contact"),
        workers=args.workers,
        seed=args.seed,
        progress=False,
    )
    per_chunk = max(1, CHUNK_SCENES // options.batch_size)
    batch_ids = list(range((len(scene_set) + options.batch_size - 1) // options.batch_size))
    chunks = [batch_ids[i : i + per_chunk] for i in range(0, len(batch_ids), per_chunk)]
    for c, ids in enumerate(tqdm(chunks, desc="candidates", unit="chunk")):
        path = cand / f"chunk_{c:04d}.npz"
        if path.is_file():
            continue
        size = options.batch_size
        batches = [
            (b, [scene_set.scene(i) for i in range(b * size, min(len(scene_set), (b + 1) * size))])
            for b in ids
        ]
        records = evaluate_model(
            method="candidates", model=model, scene_set=scene_set, options=options, batches=batches
        )
        scenes = {s.scene: s for _, group in batches for s in group}
        order = sorted(scenes)
        tmp = path.with_name(path.stem + ".tmp.npz")
        np.savez(
            tmp,
            scene=np.array([r.scene for r in records]),
            grasp=np.array([r.grasp for r in records]),
            object_id=np.array([r.object_id for r in records]),
            hand=np.stack([r.hand for r in records]).astype(np.float32),
            displacement=np.array([r.metrics.displacement_cm for r in records], dtype=float),
            depth=np.array([r.metrics.penetration_depth_cm for r in records], dtype=float),
            contact=np.array([bool(r.metrics.contact) for r in records]),
            scenes=np.array(order),
            points=np.stack([scenes[i].points for i in order]),
            labels=np.stack([scenes[i].point_labels for i in order]),
            planes=np.stack([scenes[i].table_plane for i in order]),
        )
        tmp.replace(path)

    data = _load_chunks(sorted(cand.glob("chunk_[0-9][0-9][0-9][0-9].npz")))
    if not np.all(np.isfinite(data["displacement"])):
        fail(f"{cand}: candidates without a displacement (a simulation failed)")
    hand_ids = critic_hand_ids(model.hand)
    gen = torch.Generator().manual_seed(args.seed)
    hf, of = candidate_features(
        hand=model.hand,
        hand_ids=hand_ids,
        hands=torch.as_tensor(data["hand"]),
        rows=torch.as_tensor(data["row"]),
        points=torch.as_tensor(data["points"]),
        labels=torch.as_tensor(data["labels"]),
        planes=torch.as_tensor(data["planes"]),
        generator=gen,
    )
    held = torch.as_tensor(data["displacement"] < HELD_CM)
    label = f"< {HELD_CM:g} cm"
    if args.max_depth is not None:
        held &= torch.as_tensor(data["depth"] < args.max_depth)
        label += f", depth < {args.max_depth:g} cm"
    objects = sorted(set(data["object_id"].tolist()))
    rng = np.random.default_rng(args.seed)
    held_out = set(rng.choice(objects, size=max(1, len(objects) // 6), replace=False).tolist())
    train = torch.as_tensor([o not in held_out for o in data["object_id"].tolist()])
    print(
        f"{len(held)} grasps of {len(data['points'])} scenes ({len(objects)} objects, "
        f"{len(held_out)} held out); held ({label}): {float(held.float().mean()):.1%}"
    )
    torch.manual_seed(args.seed)
    critic = HoldingCritic(hand_ids)
    print("| epoch | loss | AUC train | AUC held-out objects |\n|---|---|---|---|")

    def show(e: dict[str, float]) -> None:
        if int(e["epoch"]) % 5 == 0 or int(e["epoch"]) == args.epochs:
            print(
                f"| {int(e['epoch'])} | {e['loss']:.3f} | {e['train_auc']:.3f} | "
                f"{e['val_auc']:.3f} |",
                flush=True,
            )

    history = fit_critic(
        critic,
        hand_features=hf,
        object_features=of,
        held=held,
        train=train,
        epochs=args.epochs,
        lr=args.lr,
        seed=args.seed,
        progress=show,
    )
    val = ~train
    selection = None
    if bool(val.any()):
        with torch.no_grad():
            score = critic(hf[val], of[val])
        selection = selection_stats(
            score=score,
            displacement=torch.as_tensor(data["displacement"])[val],
            depth=torch.as_tensor(data["depth"])[val],
            scene=torch.as_tensor(data["scene"])[val],
            grasp=torch.as_tensor(data["grasp"])[val],
        )
        print(
            f"held-out objects, {selection.scenes} scenes, best-scored of {args.grasps}: "
            f"displacement {selection.first_displacement:.2f} cm (first drawn) -> "
            f"{selection.critic_displacement:.2f} (critic; oracle "
            f"{selection.oracle_displacement:.2f}), depth {selection.first_depth:.3f} -> "
            f"{selection.critic_depth:.3f} cm"
        )
    info = {
        "data": str(args.data),
        "split": args.split,
        "checkpoint": args.checkpoint or f"s2hgrasp/pretrained/{SHIPPED_CHECKPOINT.name}",
        "scenes": int(len(data["points"])),
        "grasps": int(len(held)),
        "held_fraction": float(held.float().mean()),
        "max_depth_cm": args.max_depth,
        "held_out_objects": sorted(held_out),
        "guidance": config_to_dict(guidance),
        "epochs": args.epochs,
        "lr": args.lr,
        "seed": args.seed,
        "history": history,
        "selection": None if selection is None else dataclasses.asdict(selection),
    }
    save_critic(critic, out / "critic.pt", info=info)
    if args.export:
        save_critic(critic, args.export, info=info)
    tmp = out / "critic.json.tmp"
    tmp.write_text(json.dumps(info, indent=2))
    tmp.replace(out / "critic.json")
    _plot(history, out / "critic_training.png")
    print(f"wrote {out / 'critic.pt'}" + (f" and {args.export}" if args.export else ""))
    return 0


def _load_chunks(paths: list[Path]) -> dict:
    import numpy as np

    if not paths:
        fail("no candidates were written")
    parts = [dict(np.load(p)) for p in paths]
    out = {
        k: np.concatenate([p[k] for p in parts])
        for k in ("scene", "grasp", "object_id", "hand", "displacement", "depth", "contact")
    }
    scenes = np.concatenate([p["scenes"] for p in parts])
    where = {int(s): i for i, s in enumerate(scenes)}
    out["row"] = np.array([where[int(s)] for s in out["scene"]])
    for k in ("points", "labels", "planes"):
        out[k] = np.concatenate([p[k] for p in parts])
    return out


def _plot(history: list[dict[str, float]], path: Path) -> None:
    import matplotlib.pyplot as plt

    from s2hgrasp.viz import save_figure

    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.4))
    ep = [h["epoch"] for h in history]
    a.plot(ep, [h["loss"] for h in history])
    a.set_xlabel("epoch")
    a.set_ylabel("binary cross-entropy")
    a.set_title("training loss")
    b.plot(ep, [h["train_auc"] for h in history], label="training objects")
    b.plot(ep, [h["val_auc"] for h in history], label="held-out objects")
    b.axhline(0.5, color="grey", lw=0.8, ls=":")
    b.set_xlabel("epoch")
    b.set_ylabel("ROC AUC of 'held'")
    b.legend()
    b.set_title("does the critic tell holding grasps apart?")
    fig.tight_layout()
    save_figure(fig, path)


if __name__ == "__main__":
    raise SystemExit(main())
