"""Evaluation: generate grasps for every test scene, score them against the full object meshes,
and collect one record per grasp (the metric protocol of docs/design.md, the paper's Tables 1–4).

Scenes come from a built dataset's test split or from a folder of unseen meshes
(``s2hgrasp.evaluation.scenes``); records and their CSV are ``s2hgrasp.evaluation.records``,
the tables and other report files ``s2hgrasp.evaluation.report``.

For each method (a checkpoint, rebuilt by :func:`load_generator`) and each scene, K grasps are
sampled and scored with ``s2hgrasp.metrics.score_grasps`` against the object mesh placed by the
scene's ``object_pose``, gravity along −(table normal) and the table plane for table
penetration. The "GT" method scores the scene's own annotation with the same code.

Per-cloud diversity (``EvalOptions.diversity_samples``, D = 8 by default; ``--diversity-samples``):
each method draws max(K, D) grasps per scene in ONE batched ``sample_grasps`` call (guidance and
refinement, when on, apply to all of them: they are the grasps a user would get), scores only the
first K with the physics metrics (so the simulations do not grow with D), and measures the first
D with ``s2hgrasp.metrics.cloud_diversity``: the RMS wrist distance from the cloud's mean wrist
(wrist = the wrist joint J0(β) + T), the mean pairwise angle between the global orientations,
σ²_axis / σ²_angle within the cloud, and the number of distinct grasps, where two grasps are
the same when their wrists are within 2 cm AND their orientations within 30° (complete linkage,
so every two members of a cluster meet both thresholds; ``SAME_WRIST``, ``SAME_ANGLE``). The
numbers go into the record of the scene's grasp 0 (``cloud_*`` fields, cm / degrees); the
report averages them over clouds and gives the share of clouds with at least 3 distinct grasps.
The GT column measures each scene's stored pool of table-clear grasps instead (all of them).
D < 2 (or 1): no per-cloud diversity (the fields stay empty, the table prints "–"). Since the
K scored grasps are the first of max(K, D) draws, the random stream differs from a run with
D ≤ K: the scored grasps are other draws from the same distribution, not the same grasps.

Sharding (``--shard K/N``): scenes are cut into consecutive batches of ``batch_size`` in a
fixed order; shard K takes the batches b with b mod N = K, and batch b samples with a generator
seeded by (seed, b), so the union of the shards equals the unsharded run grasp for grasp (for
the same seed and batch size). Every record holds its 61 parameters, so the per-shard CSVs are
all the merge step (:func:`s2hgrasp.evaluation.records.merge_shards`) needs.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from s2hgrasp.config import config_to_dict, load_config
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.devices import resolve_device
from s2hgrasp.engine.checkpoint import load_checkpoint
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.evaluation import report
from s2hgrasp.evaluation.records import (
    GT_METHOD,
    GraspRecord,
    merge_shards,
    shard_csv_path,
    shard_meta_path,
    write_records_csv,
)
from s2hgrasp.evaluation.scenes import (
    DatasetScenes,
    EvalScene,
    SceneBatches,
    SceneSet,
    object_folder_scenes,
    open_scene_set,
    shard_batches,
)
from s2hgrasp.guidance.config import GUIDANCE_MODES, GuidanceConfig
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.params import BETAS, GLOBAL_ORIENT, HAND_DIM, HAND_POSE, TRANSL
from s2hgrasp.hand.zones import fingertip_labels
from s2hgrasp.io import atomic_write_text
from s2hgrasp.metrics import cloud_diversity, perception, score_grasps
from s2hgrasp.models.baselines import build_from_config
from s2hgrasp.sampling import SamplingConfig, generator_refusal, sample_grasps

__all__ = [
    "EvalOptions",
    "EvalRun",
    "evaluate_annotations",
    "evaluate_model",
    "load_generator",
    "merge_evaluation",
    "per_cloud_diversity",
    "run_evaluation",
    "run_evaluation_cli",
    "shard_scenes",
    "split_method_spec",
]


@dataclasses.dataclass
class EvalOptions:
    """How grasps are generated and scored.

    samples: K grasps per scene scored with the physics metrics; diversity_samples: D, grasps
    per scene drawn for the per-cloud diversity (module docstring; < 2: none); each scene gets
    max(K, D) draws in one sampling call. sampling: solver, steps / η of diffusion models
    (None: the model's defaults) and physics guidance (default "none": the generators as
    trained; a method may override the mode, see :func:`split_method_spec`); batch_size:
    scenes per sampling batch (also the sharding unit);
    seed: base seed of the sampling generators; metrics: ``METRIC_NAMES`` entries or "all";
    workers: scoring processes; shard: (K, N) of ``--shard K/N``; device: "auto", "cpu",
    "cuda" or "cuda:N" (sampling runs there; scoring is on the CPU).
    """

    samples: int = 1
    diversity_samples: int = 8
    sampling: SamplingConfig = dataclasses.field(default_factory=lambda: unguided_sampling())
    batch_size: int = 16
    seed: int = 0
    metrics: tuple[str, ...] = ("all",)
    workers: int = 2
    shard: tuple[int, int] = (0, 1)
    device: str = "cpu"
    progress: bool = True

    def validate(self) -> None:
        if self.samples < 1:
            raise ValueError(f"--samples must be at least 1, got {self.samples}")
        if self.diversity_samples < 0:
            raise ValueError(f"--diversity-samples must be >= 0, got {self.diversity_samples}")
        if self.batch_size < 1:
            raise ValueError(f"batch size must be at least 1, got {self.batch_size}")
        k, n = self.shard
        if n < 1 or not 0 <= k < n:
            raise ValueError(f"shard {k}/{n}: need 0 <= K < N")
        self.sampling.validate()

    @property
    def draws(self) -> int:
        """Grasps drawn per scene: max(K, D); the first K are scored, the first D measured."""
        return max(self.samples, self.diversity_samples)


def unguided_sampling() -> SamplingConfig:
    """Evaluation's default sampling: the checkpoint's solver settings, guidance off."""
    return SamplingConfig(guidance=GuidanceConfig(mode="none"))


def split_method_spec(spec: str | Path) -> tuple[Path, str | None]:
    """``CKPT`` or ``CKPT@MODE`` (MODE a guidance mode: none, guided, refined) -> (path, mode
    or None). The suffix lets one checkpoint be scored as several columns ("Ours",
    "Ours + guidance", "Ours + guidance + refinement")."""
    text = str(spec)
    head, sep, tail = text.rpartition("@")
    if sep and tail in GUIDANCE_MODES:
        return Path(head), tail
    return Path(text), None


def method_sampling(options: EvalOptions, mode: str | None) -> SamplingConfig:
    """``options.sampling`` with the guidance mode of one method (None: unchanged)."""
    if mode is None:
        return options.sampling
    guidance = dataclasses.replace(options.sampling.guidance, mode=mode)
    return dataclasses.replace(options.sampling, guidance=guidance)


# ---------------------------------------------------------------------------- models


def load_generator(
    path: str | Path, *, device: str = "cpu", overrides: tuple[str, ...] = ()
) -> tuple[nn.Module, TrainConfig]:
    """A grasp generator rebuilt from its checkpoint alone (any arch but "pcn"), eval mode."""
    loaded = load_checkpoint(
        path,
        device=device,
        overrides=overrides,
        config_cls=TrainConfig,
        build_model=build_from_config,
    )
    model = loaded.model
    refusal = generator_refusal(model, loaded.cfg)
    if refusal is not None:
        hint = (
            " (evaluate the pcn_gc / pcn_dg pipelines built on it)"
            if "completion" in refusal
            else ""
        )
        raise ValueError(f"checkpoint {path} is {refusal}{hint}")
    return model, loaded.cfg


def _batch_seed(seed: int, batch: int) -> int:
    return (seed * 1_000_003 + batch * 7919 + 17) % 2**63


def _hand_vertices(hand: nn.Module, H: np.ndarray, *, chunk: int = 256) -> np.ndarray:
    """H: (G, 61) -> (G, V, 3) float64 posed vertices (same frame as H)."""
    dtype = next((t.dtype for t in hand.buffers() if t.is_floating_point()), torch.float32)
    device = next((t.device for t in hand.buffers()), torch.device("cpu"))
    out = []
    with torch.no_grad():
        for s in range(0, len(H), chunk):
            h = torch.as_tensor(H[s : s + chunk], dtype=dtype, device=device)
            out.append(hand.forward_vector(h).vertices.double().cpu().numpy())
    return np.concatenate(out) if out else np.zeros((0, 0, 3))


def per_cloud_diversity(*, hands: np.ndarray, hand: nn.Module) -> list[Any]:
    """The per-cloud diversity of each scene's grasps (module docstring).

    hands: (S, D, 61) float, camera frame; hand: the hand layer (for the wrist joint J0(β)).
    Returns S ``s2hgrasp.metrics.CloudDiversity``, wrists J0(β) + T in metres.
    """
    S, D = hands.shape[:2]
    if S == 0:
        return []
    flat = np.asarray(hands, dtype=np.float64).reshape(S * D, HAND_DIM)
    dtype = next((t.dtype for t in hand.buffers() if t.is_floating_point()), torch.float32)
    device = next((t.device for t in hand.buffers()), torch.device("cpu"))
    with torch.no_grad():
        betas = torch.as_tensor(flat[:, BETAS], dtype=dtype, device=device)
        j0 = hand.rest_joints(betas)[:, 0].double().cpu().numpy()  # (S·D, 3)
    wrist = (j0 + flat[:, TRANSL]).reshape(S, D, 3)
    orient = flat[:, GLOBAL_ORIENT].reshape(S, D, 3)
    pose = flat[:, HAND_POSE].reshape(S, D, 45)
    return [
        cloud_diversity(wrist=wrist[s], global_orient=orient[s], hand_pose=pose[s])
        for s in range(S)
    ]


class _MeshArrays(NamedTuple):
    vertices: np.ndarray  # (V, 3) float64, object frame
    faces: np.ndarray  # (F, 3) int64


def _score(
    *,
    method: str,
    scenes: list[EvalScene],
    hands: np.ndarray,
    hand: nn.Module,
    scene_set: SceneSet,
    options: EvalOptions,
) -> list[GraspRecord]:
    """Score hands (S, K, 61) of ``scenes`` and make their records."""
    S, K = hands.shape[:2]
    if S == 0:
        return []
    flat = hands.reshape(S * K, HAND_DIM).astype(np.float64)
    if not np.all(np.isfinite(flat)):
        raise FloatingPointError(f"{method}: the model produced non-finite hand parameters")
    # Writable copies: ObjectMesh freezes its arrays, and manifold3d (the exact intersection
    # volume) rejects read-only buffers.
    meshes = {
        oid: _MeshArrays(vertices=np.array(m.vertices), faces=np.array(m.faces))
        for oid, m in scene_set.meshes({s.object_id for s in scenes}).items()
    }
    rep = [s for s in scenes for _ in range(K)]
    results = score_grasps(
        hand_vertices=_hand_vertices(hand, flat),
        hand_faces=hand.faces.cpu().numpy(),
        objects=[meshes[s.object_id] for s in rep],
        plane=np.stack([s.table_plane for s in rep]),
        object_poses=np.stack([s.object_pose for s in rep]),
        metrics=options.metrics,
        workers=options.workers,
        progress=False,
        vertex_finger=fingertip_labels(zones=hand.contact_zones, num_vertices=hand.num_vertices),
    )
    return [
        GraspRecord(
            method=method,
            scene=s.scene,
            grasp=j % K,
            object_id=s.object_id,
            category=s.category,
            pose_id=s.pose_id,
            view_id=s.view_id,
            sample_index=s.sample_index,
            metrics=m,
            hand=flat[j].astype(np.float32),
        )
        for j, (s, m) in enumerate(zip(rep, results, strict=True))
    ]


def shard_scenes(scene_set: SceneSet, options: EvalOptions) -> SceneBatches:
    """(batch number, the batch's scenes that exist) for this shard."""
    out = []
    batches = shard_batches(
        num_scenes=len(scene_set), batch_size=options.batch_size, shard=options.shard
    )
    for r in batches:
        kept = [s for s in (scene_set.scene(i) for i in r) if s is not None]
        out.append((r.start // options.batch_size, kept))
    return out


# Grasps scored per ``score_grasps`` call: large enough that its worker pool and per-object
# caches serve many batches, small enough to bound the memory of the posed hand vertices.
_SCORE_CHUNK = 4096


def _score_all(
    *,
    method: str,
    scenes: list[EvalScene],
    hands: np.ndarray,
    hand: nn.Module,
    scene_set: SceneSet,
    options: EvalOptions,
) -> list[GraspRecord]:
    """``_score`` over (S, K, 61) hands in chunks of about ``_SCORE_CHUNK`` grasps."""
    step = max(1, _SCORE_CHUNK // max(1, hands.shape[1])) if len(hands) else 1
    records: list[GraspRecord] = []
    for s in range(0, len(scenes), step):
        records += _score(
            method=method,
            scenes=scenes[s : s + step],
            hands=hands[s : s + step],
            hand=hand,
            scene_set=scene_set,
            options=options,
        )
    return records


def evaluate_model(
    *,
    method: str,
    model: nn.Module,
    scene_set: SceneSet,
    options: EvalOptions,
    batches: SceneBatches | None = None,
    sampling: SamplingConfig | None = None,
    perception: Any = None,
) -> list[GraspRecord]:
    """Sample K grasps per scene of this shard with ``model`` and score them.

    Sampling is ``s2hgrasp.sampling.sample_grasps`` (the same path as ``scripts/sample.py``),
    given the scenes' clouds and point labels (as every network may use them), never their
    table plane, mesh or annotation: guidance fits its plane to the labelled table points.
    Each scene gets ``options.draws`` grasps in one call; the first ``options.samples`` are
    scored, the first ``options.diversity_samples`` (≥ 2) give the per-cloud diversity stored
    on the scene's grasp-0 record.
    batches: this shard's scenes as ``shard_scenes`` returns them (read once and shared by
    every method); None reads them here. sampling: this method's settings (None:
    ``options.sampling``). perception: a ``s2hgrasp.metrics.perception.PerceptionCollector``
    given each batch's completion and category logits (None: not scored).
    """
    options.validate()
    sampling = options.sampling if sampling is None else sampling
    sampling.validate()
    device = resolve_device(options.device)
    model.to(device).eval()
    batches = shard_scenes(scene_set, options) if batches is None else batches
    all_scenes: list[EvalScene] = []
    all_hands: list[np.ndarray] = []
    clouds: list[Any] = []  # per scene: CloudDiversity of its D draws (D >= 2)
    seconds: list[float] = []  # per grasp, one entry per scene
    K, D = options.samples, options.diversity_samples
    for b, scenes in tqdm(batches, desc=f"sample {method}", disable=not options.progress):
        if not scenes:
            continue
        points = torch.as_tensor(np.stack([s.points for s in scenes]), device=device)
        gen = torch.Generator(device=device).manual_seed(_batch_seed(options.seed, b))
        labels = torch.as_tensor(np.stack([s.point_labels for s in scenes]), device=device)
        start = time.perf_counter()
        samples = sample_grasps(
            model,
            points,
            num_grasps=options.draws,
            config=sampling,
            generator=gen,
            point_labels=labels,
        )
        hands = samples.hand  # (B, max(K, D), 61)
        per_grasp = (time.perf_counter() - start) / (len(scenes) * options.draws)
        drawn = hands.double().cpu().numpy()
        all_hands.append(drawn[:, :K])
        if D >= 2:
            clouds += per_cloud_diversity(hands=drawn[:, :D], hand=model.hand)
        all_scenes += scenes
        seconds += [per_grasp] * len(scenes)
        if perception is not None:  # the heads' outputs of this very forward pass
            perception.add(
                scenes=scenes,
                completion=samples.completion,
                category_logits=samples.category_logits,
            )
    if not all_scenes:
        return []
    records = _score_all(
        method=method,
        scenes=all_scenes,
        hands=np.concatenate(all_hands),
        hand=model.hand,
        scene_set=scene_set,
        options=options,
    )
    by_scene = {s.scene: t for s, t in zip(all_scenes, seconds, strict=True)}
    cloud_of = {s.scene: d for s, d in zip(all_scenes, clouds, strict=True)} if clouds else {}
    for r in records:
        r.sample_seconds = by_scene[r.scene]
        if r.grasp == 0 and r.scene in cloud_of:
            r.set_cloud(cloud_of[r.scene], samples=D)
    return records


def evaluate_annotations(
    *,
    scene_set: SceneSet,
    hand: nn.Module,
    options: EvalOptions,
    batches: SceneBatches | None = None,
) -> list[GraspRecord]:
    """The "GT" column: this shard's annotated grasps scored by the same code (one per scene).

    Its per-cloud diversity (when the scenes carry ``hand_pool`` and D ≥ 2) is that of the
    scene's whole stored pool of table-clear grasps (P of them, "grasps per cloud"): what the
    dataset offers a generator to learn, the reference for the methods' D draws.
    """
    options.validate()
    if not scene_set.has_annotations:
        return []
    batches = shard_scenes(scene_set, options) if batches is None else batches
    scenes = [s for _, part in batches for s in part]
    if not scenes:
        return []
    records = _score_all(
        method=GT_METHOD,
        scenes=scenes,
        hands=np.stack([s.hand for s in scenes])[:, None],  # (S, 1, 61)
        hand=hand,
        scene_set=scene_set,
        options=options,
    )
    if options.diversity_samples >= 2:
        pools = {s.scene: s.hand_pool for s in scenes}
        for r in records:
            pool = pools.get(r.scene)
            if pool is not None and len(pool) >= 2:
                d = per_cloud_diversity(hands=np.asarray(pool)[None], hand=hand)[0]
                r.set_cloud(d, samples=len(pool))
    return records


# ---------------------------------------------------------------------------- the whole run


@dataclasses.dataclass
class EvalRun:
    """What :func:`run_evaluation` did: the records of this shard, and the report files when
    the run (or the shard that completed the set) wrote them."""

    records: list[GraspRecord]
    shard_csv: Path | None
    report: report.ReportFiles | None  # None while shards are missing
    methods: list[str]


_MODE_SUFFIX = {"guided": " + guidance", "refined": " + guidance + refinement"}


def _unique_names(names: list[str]) -> list[str]:
    out: list[str] = []
    for n in names:
        name, i = n, 2
        while name in out or name == GT_METHOD:
            name, i = f"{n}_{i}", i + 1
        out.append(name)
    return out


def _load_hand(name: str) -> nn.Module:
    return load_hand("open" if name == "open" else Path(name))


def run_evaluation(
    *,
    checkpoints: Sequence[str | Path],
    scene_set: SceneSet,
    out_dir: str | Path,
    options: EvalOptions,
    names: Sequence[str] | None = None,
    overrides: tuple[str, ...] = (),
    renders: int = 3,
    title: str = "",
    roles: dict[str, str] | None = None,
) -> EvalRun:
    """Evaluate every checkpoint (plus the annotations as "GT") on this shard of ``scene_set``.

    One shard (N = 1): the report is written to ``out_dir`` (``s2hgrasp.evaluation.report``).
    N > 1: the shard's records go to ``out_dir/shards/``; the shard that finds every shard
    done merges them and writes the report (as the dataset builder does).
    checkpoints: paths, each optionally ``PATH@MODE`` to score it with guidance MODE
    (:func:`split_method_spec`). names: column names (default: each checkpoint's ``run.name``,
    plus " + guidance" / " + guidance + refinement" for a mode suffix). roles: role -> column
    name for the target checks (``s2hgrasp.evaluation.report.check_targets``).
    """
    options.validate()
    if not checkpoints:
        raise ValueError("give at least one --checkpoint")
    if names is not None and len(names) != len(checkpoints):
        raise ValueError(f"{len(names)} names for {len(checkpoints)} checkpoints")
    if len(scene_set) == 0:
        raise ValueError("there are no test scenes")
    models, method_names, paths, samplings = [], [], [], []
    for i, spec in enumerate(checkpoints):
        path, mode = split_method_spec(spec)
        model, cfg = load_generator(path, overrides=overrides)
        models.append(model)
        paths.append(path)
        samplings.append(method_sampling(options, mode))
        default = cfg.run.name + _MODE_SUFFIX.get(mode or "none", "")
        method_names.append(names[i] if names is not None else default)
    method_names = _unique_names(method_names)
    records: list[GraspRecord] = []
    hands: dict[str, nn.Module] = {}
    batches = shard_scenes(scene_set, options)
    if scene_set.has_annotations:
        gt_hand = _load_hand(scene_set.hand_model)
        hands[GT_METHOD] = gt_hand
        records += evaluate_annotations(
            scene_set=scene_set, hand=gt_hand, options=options, batches=batches
        )
    surface = perception.SurfaceSamples(scene_set=scene_set)
    collectors = []
    for name, model, sampling in zip(method_names, models, samplings, strict=True):
        hands[name] = model.hand
        print(f"{name}: guidance {sampling.guidance.mode}, sampler {sampling.sampler}")
        source = perception.completion_source(model)
        collectors.append(
            perception.PerceptionCollector(method=name, surface=surface, source=source)
        )
        records += evaluate_model(
            method=name,
            model=model,
            scene_set=scene_set,
            options=options,
            batches=batches,
            sampling=sampling,
            perception=collectors[-1],
        )
    scene_perception = [r for c in collectors for r in c.records]
    meta = {
        "title": title,
        "methods": ([GT_METHOD] if scene_set.has_annotations else []) + method_names,
        "checkpoints": {n: str(p) for n, p in zip(method_names, paths, strict=True)},
        "guidance": {
            n: config_to_dict(c.guidance) for n, c in zip(method_names, samplings, strict=True)
        },
        "scenes": scene_set.describe(),
        "num_scenes": len(scene_set),
        "options": {
            k: v for k, v in dataclasses.asdict(options).items() if k not in ("shard", "progress")
        },
        "num_shards": options.shard[1],
        "roles": roles or {},
    }
    shard_csv = None
    if options.shard[1] > 1:
        # Before the grasp CSV: the shard that merges must find this shard's perception too.
        perception.write_perception_json(
            perception.perception_shard_path(out_dir, options.shard), scene_perception
        )
        shard_csv = write_records_csv(shard_csv_path(out_dir, options.shard), records)
        atomic_write_text(shard_meta_path(out_dir), json_dumps(meta))
        try:
            merged, meta = merge_shards(out_dir)
        except ValueError:  # other shards still missing: the last one to finish merges
            return EvalRun(
                records=records, shard_csv=shard_csv, report=None, methods=meta["methods"]
            )
        scene_perception = perception.merge_perception_shards(out_dir, options.shard[1])
    else:
        merged = records
    files = report.write_report(
        out_dir=out_dir,
        records=merged,
        meta=meta,
        title=title,
        scene_set=scene_set,
        hands=hands,
        renders=renders,
        roles=roles,
        perception=scene_perception,
    )
    return EvalRun(records=records, shard_csv=shard_csv, report=files, methods=meta["methods"])


def json_dumps(data: Any) -> str:
    return json.dumps(data, indent=2) + "\n"


def merge_evaluation(*, out_dir: str | Path, renders: int = 3) -> Any:
    """The merge step on its own: combine ``out_dir/shards/*.csv`` into the report files.

    Renders load each method's hand model from the checkpoints named in the shards' meta.
    """
    records, meta = merge_shards(out_dir)
    hands: dict[str, nn.Module] = {}
    scene_set = None
    if renders > 0:
        scene_set = open_scene_set(meta["scenes"])
        for name, path in meta.get("checkpoints", {}).items():
            hands[name] = load_generator(path)[0].hand
        if scene_set.has_annotations:
            hands[GT_METHOD] = _load_hand(scene_set.hand_model)
    return report.write_report(
        out_dir=out_dir,
        records=records,
        meta=meta,
        title=meta.get("title", ""),
        scene_set=scene_set,
        hands=hands,
        renders=renders,
        roles=meta.get("roles") or None,
        perception=perception.merge_perception_shards(out_dir, int(meta["num_shards"])),
    )


def run_evaluation_cli(
    *,
    checkpoints: Sequence[Path],
    names: Sequence[str] | None,
    split: str | None,
    data: str | None,
    max_scenes: int | None,
    objects: str | None,
    units: str,
    poses: int,
    views: int,
    data_config: str | None,
    out: str | None,
    options: EvalOptions,
    overrides: tuple[str, ...] = (),
    renders: int = 3,
    roles: dict[str, str] | None = None,
) -> EvalRun:
    """``scripts/eval.py``: pick the scene set (a split of a built dataset, or ``objects``),
    the output folder, and call :func:`run_evaluation`."""
    if not checkpoints:
        raise ValueError("give at least one --checkpoint")
    if (split is None) == (objects is None):
        raise ValueError("give exactly one of --split view|object and --objects FOLDER")
    for spec in checkpoints:
        path = split_method_spec(spec)[0]
        if not path.is_file():
            raise ValueError(f"checkpoint {path} does not exist")
    if objects is not None:
        build = load_config(BuildConfig, data_config) if data_config else BuildConfig()
        scene_set: SceneSet = object_folder_scenes(
            folder=objects, poses=poses, views=views, build=build, units=units
        )
        test_name = f"objects-{Path(objects).name}"
        title = f"Unseen objects: {objects} ({poses} poses × {views} views)"
    else:
        if data is None:
            _, cfg = load_generator(split_method_spec(checkpoints[0])[0], overrides=overrides)
            data = str(cfg.data.root)
        scene_set = DatasetScenes(root=data, split=split, max_scenes=max_scenes)  # type: ignore[arg-type]
        test_name = f"{split}"
        title = f"{'View' if split == 'view' else 'Object'}-S2HGD test ({data})"
    if out is None:
        stems = (
            "-".join(names)
            if names
            else "-".join(split_method_spec(c)[0].parent.name for c in checkpoints)
        )
        out = str(Path("outputs") / "eval" / f"{stems}_{test_name}")
    return run_evaluation(
        checkpoints=checkpoints,
        scene_set=scene_set,
        out_dir=out,
        options=options,
        names=names,
        overrides=overrides,
        renders=renders,
        title=title,
        roles=roles,
    )
