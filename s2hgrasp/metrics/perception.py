"""Global Perception judged on its own: GSP completion quality and GCP classification.

The S2HGrasp paper (sec. 3.2) trains GSP (completion of the object from the single view) and
GCP (object category) as auxiliary tasks and reports GCP's F1 (0.96 on S2HGD); this module
scores both heads on a test split, beside a do-nothing reference.

Protocol (what ``scripts/eval.py`` prints below its grasp table and stores in summary.json):

- Target: ``SURFACE_POINTS`` (16384) area-uniform points on the complete true object mesh,
  drawn once per object (seeded by the object id), moved into each scene's camera frame by its
  ``object_pose``. Only evaluation sees the mesh; the generator never does.
- Completion: the head's output points as the generator returns them (camera frame, metres):
  S2HGrasp's GSP output alone (not merged with the input), or a two-stage pipeline's PCN.
- Do-nothing reference: the input's observed object points (``point_labels == 1``) against
  the same target; and, per completing method, the observed points ∪ its completion (a plain
  union, no θ filter): together they show what completion adds to what was seen.
- Chamfer distance (cm): the MEAN of the two directed mean nearest-neighbour Euclidean
  distances (not squared, not their sum): CD = ½ (acc + comp), acc = mean over predicted points
  of the distance to the nearest target point, comp = mean over target points of the distance
  to the nearest predicted point. Both directed terms are reported too.
- F-score at ``FSCORE_THRESHOLD`` (1 cm): precision = share of predicted points with a target
  point closer than 1 cm, recall = share of target points with a predicted point closer than
  1 cm, F = 2PR / (P + R) (0 when both are 0). Means over scenes.
- GCP: the argmax of the category logits against the dataset's category id; accuracy and
  macro-F1 = unweighted mean of per-class F1 = 2TP / (2TP + FP + FN) over the categories
  present in the test split's labels (a prediction of an absent category is an error that
  lowers its true class's recall; scikit-learn's ``f1_score(labels=present, average="macro")``).
  Scenes without a category id in the model's label space (mesh-folder scenes) are left out.

Nearest neighbours: scipy's ``cKDTree`` in float64, one scene at a time (on the CPU it is
about 30 times faster than the brute-force ``s2hgrasp.geometry.knn`` at 1024 × 16384 points,
and the tests use that module as the independent reference).
"""

from __future__ import annotations

import dataclasses
import json
import math
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from scipy.spatial import cKDTree

__all__ = [
    "FSCORE_THRESHOLD",
    "OBSERVED_ROW",
    "SURFACE_POINTS",
    "ClassificationScores",
    "CompletionScores",
    "PerceptionCollector",
    "PerceptionOutputs",
    "PerceptionSummary",
    "ScenePerception",
    "SurfaceSamples",
    "classification_scores",
    "completion_scores",
    "completion_source",
    "confusion_matrix",
    "merge_perception_shards",
    "perception_markdown",
    "perception_outputs",
    "perception_shard_path",
    "read_perception_json",
    "sample_surface",
    "summarize_perception",
    "write_perception_json",
]

SURFACE_POINTS = 16384
"""Target points sampled on each true object surface."""

FSCORE_THRESHOLD = 0.01
"""Distance threshold of the F-score, metres (1 cm)."""

OBSERVED_ROW = "Observed points (no completion)"
"""Row name of the do-nothing reference in the perception table."""


# ---------------------------------------------------------------------------- completion


@dataclasses.dataclass
class CompletionScores:
    """Completion quality of B clouds, each a (B,) float64 array; distances in metres.

    chamfer: ½ (accuracy + completeness). accuracy: mean distance of each predicted point to
    its nearest target point. completeness: mean distance of each target point to its nearest
    predicted point. precision / recall: shares (0–1) within the threshold; fscore: their
    harmonic mean (0 when both are 0).
    """

    chamfer: np.ndarray
    accuracy: np.ndarray
    completeness: np.ndarray
    precision: np.ndarray
    recall: np.ndarray
    fscore: np.ndarray


def _numpy(x: Any) -> np.ndarray:
    if isinstance(x, torch.Tensor):
        x = x.detach().cpu().numpy()
    return np.asarray(x)


def completion_scores(
    *,
    pred: Any,
    target: Any,
    pred_mask: Any = None,
    target_mask: Any = None,
    threshold: float = FSCORE_THRESHOLD,
) -> CompletionScores:
    """Chamfer distance and F-score of predicted clouds against target clouds.

    pred: (B, N, 3) float (numpy or torch), metres; target: (B, M, 3) float, the same frame.
    pred_mask: (B, N) bool valid predicted points (None: all); target_mask: (B, M) likewise.
    Every cloud must keep at least one valid point. threshold: F-score distance, metres.
    """
    pred = _numpy(pred).astype(np.float64)
    target = _numpy(target).astype(np.float64)
    if pred.ndim != 3 or target.ndim != 3 or pred.shape[-1] != 3 or target.shape[-1] != 3:
        raise ValueError(f"pred and target must be (B, N, 3), got {pred.shape}, {target.shape}")
    B, N, M = pred.shape[0], pred.shape[1], target.shape[1]
    if target.shape[0] != B:
        raise ValueError(f"batch sizes differ: {B} vs {target.shape[0]}")
    if threshold <= 0:
        raise ValueError(f"threshold must be positive, got {threshold}")
    pm = np.ones((B, N), bool) if pred_mask is None else _numpy(pred_mask).astype(bool)
    tm = np.ones((B, M), bool) if target_mask is None else _numpy(target_mask).astype(bool)
    if pm.shape != (B, N) or tm.shape != (B, M):
        raise ValueError(f"masks must be {(B, N)} and {(B, M)}, got {pm.shape}, {tm.shape}")
    if not (pm.any(-1).all() and tm.any(-1).all()):
        raise ValueError("every cloud needs at least one valid point")
    out = {f.name: np.zeros(B) for f in dataclasses.fields(CompletionScores)}
    for b in range(B):
        p, t = pred[b][pm[b]], target[b][tm[b]]
        d_pt = cKDTree(t).query(p, k=1)[0]  # (n,) each predicted point to the target
        d_tp = cKDTree(p).query(t, k=1)[0]  # (m,) each target point to the prediction
        acc, comp = float(d_pt.mean()), float(d_tp.mean())
        prec, rec = float(np.mean(d_pt < threshold)), float(np.mean(d_tp < threshold))
        out["chamfer"][b] = 0.5 * (acc + comp)
        out["accuracy"][b], out["completeness"][b] = acc, comp
        out["precision"][b], out["recall"][b] = prec, rec
        out["fscore"][b] = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    return CompletionScores(**out)


def sample_surface(
    *, vertices: np.ndarray, faces: np.ndarray, count: int, rng: np.random.Generator
) -> np.ndarray:
    """Area-uniform points on a triangle mesh.

    vertices: (V, 3) float, metres; faces: (F, 3) int; count: points to draw.
    Returns (count, 3) float64 in the mesh's frame.
    """
    v = np.asarray(vertices, dtype=np.float64)
    tri = v[np.asarray(faces, dtype=np.int64)]  # (F, 3, 3)
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    total = float(area.sum())
    if count < 1 or not total > 0:
        raise ValueError(f"need count >= 1 and a mesh of positive area (got {count}, {total})")
    face = rng.choice(len(tri), size=count, p=area / total)
    # Uniform on a triangle: fold the unit square onto the lower-left half.
    u, w = rng.random(count), rng.random(count)
    flip = u + w > 1.0
    u[flip], w[flip] = 1.0 - u[flip], 1.0 - w[flip]
    a, b, c = tri[face, 0], tri[face, 1], tri[face, 2]
    return a + u[:, None] * (b - a) + w[:, None] * (c - a)


class SurfaceSamples:
    """The completion targets of a scene set: ``count`` points per object, drawn once.

    scene_set: anything with ``meshes(object_ids) -> {id: mesh with vertices, faces}``;
    seed: with the object id, seeds each object's draw (the same points in every run).
    """

    def __init__(self, *, scene_set: Any, count: int = SURFACE_POINTS, seed: int = 0) -> None:
        self.scene_set = scene_set
        self.count = count
        self.seed = seed
        self._object_frame: dict[str, np.ndarray] = {}

    def camera_points(self, *, scenes: Sequence[Any]) -> np.ndarray:
        """scenes: ``EvalScene``-like (object_id, object_pose (4, 4)) -> (S, count, 3) float32
        target points in each scene's camera frame."""
        missing = {s.object_id for s in scenes} - set(self._object_frame)
        if missing:
            for oid, mesh in self.scene_set.meshes(missing).items():
                rng = np.random.default_rng([self.seed, zlib.crc32(oid.encode())])
                self._object_frame[oid] = sample_surface(
                    vertices=mesh.vertices, faces=mesh.faces, count=self.count, rng=rng
                )
        out = []
        for s in scenes:
            pose = np.asarray(s.object_pose, dtype=np.float64)
            out.append(self._object_frame[s.object_id] @ pose[:3, :3].T + pose[:3, 3])
        return np.stack(out).astype(np.float32)


# ---------------------------------------------------------------------------- classification


def confusion_matrix(*, pred: np.ndarray, target: np.ndarray, num_classes: int) -> np.ndarray:
    """pred, target: (N,) int class ids in [0, num_classes) -> (C, C) int64 counts,
    rows the true class, columns the predicted one."""
    pred = np.asarray(pred, dtype=np.int64).reshape(-1)
    target = np.asarray(target, dtype=np.int64).reshape(-1)
    if pred.shape != target.shape:
        raise ValueError(f"pred {pred.shape} and target {target.shape} differ")
    if pred.size and (
        min(pred.min(), target.min()) < 0 or max(pred.max(), target.max()) >= num_classes
    ):
        raise ValueError(f"class ids must lie in [0, {num_classes})")
    flat = np.bincount(target * num_classes + pred, minlength=num_classes * num_classes)
    return flat.reshape(num_classes, num_classes)


@dataclasses.dataclass
class ClassificationScores:
    """accuracy: share (0–1) of correct predictions; macro_f1: mean of ``per_class_f1`` over
    ``labels`` (the classes present in the targets); confusion: (C, C), rows true."""

    accuracy: float
    macro_f1: float
    labels: list[int]
    per_class_f1: dict[int, float]
    confusion: np.ndarray


def classification_scores(
    *, pred: np.ndarray, target: np.ndarray, num_classes: int | None = None
) -> ClassificationScores:
    """pred, target: (N,) int class ids, N >= 1; num_classes: C (None: 1 + the largest id)."""
    pred = np.asarray(pred, dtype=np.int64).reshape(-1)
    target = np.asarray(target, dtype=np.int64).reshape(-1)
    if target.size == 0:
        raise ValueError("classification scores need at least one sample")
    C = int(max(pred.max(), target.max())) + 1 if num_classes is None else num_classes
    cm = confusion_matrix(pred=pred, target=target, num_classes=C)
    tp = np.diag(cm).astype(np.float64)
    fp = cm.sum(0) - tp
    fn = cm.sum(1) - tp
    labels = [int(c) for c in np.unique(target)]
    f1 = {c: float(2 * tp[c] / (2 * tp[c] + fp[c] + fn[c])) for c in labels}
    return ClassificationScores(
        accuracy=float(tp.sum() / target.size),
        macro_f1=float(np.mean(list(f1.values()))),
        labels=labels,
        per_class_f1=f1,
        confusion=cm,
    )


# ---------------------------------------------------------------------------- per scene


@dataclasses.dataclass
class ScenePerception:
    """Perception scores of one scene for one method (distances in cm; None: not available).

    completion: "GSP", "PCN" or "" (the method returns none). category_id: the true class
    (−1: not in the model's label space); predicted_category_id: argmax of the GCP logits.
    observed_*: the do-nothing reference, the input's object points against the surface.
    union_*: the input's object points together with the completion (a plain union, without
    the training's θ filter), what the completion adds to what was seen.
    """

    method: str
    scene: int
    object_id: str
    category: str
    category_id: int
    completion: str
    chamfer_cm: float | None
    accuracy_cm: float | None
    completeness_cm: float | None
    fscore: float | None
    observed_points: int
    observed_chamfer_cm: float | None
    observed_accuracy_cm: float | None
    observed_completeness_cm: float | None
    observed_fscore: float | None
    predicted_category_id: int | None
    union_chamfer_cm: float | None = None
    union_accuracy_cm: float | None = None
    union_completeness_cm: float | None = None
    union_fscore: float | None = None


def completion_source(model: Any) -> str:
    """What a generator's ``GraspSamples.completion`` is: "PCN" for a two-stage pipeline,
    "GSP" otherwise (S2HGrasp's head)."""
    return "PCN" if hasattr(model, "completed_cloud") and hasattr(model, "pcn") else "GSP"


class PerceptionCollector:
    """Scores each sampling batch's completion and category logits as they come.

    method: the column name; surface: the shared targets (``SurfaceSamples``); source: what the
    completion is (``completion_source``); threshold: F-score distance, metres.
    """

    def __init__(
        self,
        *,
        method: str,
        surface: SurfaceSamples,
        source: str = "GSP",
        threshold: float = FSCORE_THRESHOLD,
    ) -> None:
        self.method = method
        self.surface = surface
        self.source = source
        self.threshold = threshold
        self.records: list[ScenePerception] = []

    def add(
        self,
        *,
        scenes: Sequence[Any],
        completion: torch.Tensor | None,
        category_logits: torch.Tensor | None,
    ) -> None:
        """scenes: B ``EvalScene`` (points (N, 3), point_labels (N,), object_pose, object_id,
        category, category_id); completion: (B, Nf, 3) camera frame or None; category_logits:
        (B, C) or None."""
        B = len(scenes)
        if B == 0:
            return
        target = self.surface.camera_points(scenes=scenes)  # (B, M, 3)
        pts = np.stack([s.points for s in scenes]).astype(np.float64)
        labels = np.stack([s.point_labels for s in scenes]) == 1
        seen = np.flatnonzero(labels.any(-1))  # a scene may show no object point
        obs = None
        rank = np.full(B, -1)
        if len(seen):
            obs = completion_scores(
                pred=pts[seen],
                target=target[seen],
                pred_mask=labels[seen],
                threshold=self.threshold,
            )
            rank[seen] = np.arange(len(seen))
        comp = union = None
        if completion is not None:
            fill = _numpy(completion).astype(np.float64)
            comp = completion_scores(pred=fill, target=target, threshold=self.threshold)
            union = completion_scores(
                pred=np.concatenate([pts, fill], axis=1),
                pred_mask=np.concatenate([labels, np.ones(fill.shape[:2], bool)], axis=1),
                target=target,
                threshold=self.threshold,
            )
        pred_ids = None
        if category_logits is not None:
            pred_ids = category_logits.argmax(-1).cpu().tolist()

        def cm(x: CompletionScores | None, name: str, i: int) -> float | None:
            return None if x is None or i < 0 else 100.0 * float(getattr(x, name)[i])

        def frac(x: CompletionScores | None, i: int) -> float | None:
            return None if x is None or i < 0 else float(x.fscore[i])

        for i, s in enumerate(scenes):
            j = int(rank[i])
            self.records.append(
                ScenePerception(
                    method=self.method,
                    scene=int(s.scene),
                    object_id=s.object_id,
                    category=s.category,
                    category_id=int(getattr(s, "category_id", -1)),
                    completion=self.source if comp is not None else "",
                    chamfer_cm=cm(comp, "chamfer", i),
                    accuracy_cm=cm(comp, "accuracy", i),
                    completeness_cm=cm(comp, "completeness", i),
                    fscore=frac(comp, i),
                    observed_points=int(labels[i].sum()),
                    observed_chamfer_cm=cm(obs, "chamfer", j),
                    observed_accuracy_cm=cm(obs, "accuracy", j),
                    observed_completeness_cm=cm(obs, "completeness", j),
                    observed_fscore=frac(obs, j),
                    predicted_category_id=None if pred_ids is None else int(pred_ids[i]),
                    union_chamfer_cm=cm(union, "chamfer", i),
                    union_accuracy_cm=cm(union, "accuracy", i),
                    union_completeness_cm=cm(union, "completeness", i),
                    union_fscore=frac(union, i),
                )
            )


# ---------------------------------------------------------------------------- summaries


@dataclasses.dataclass
class PerceptionSummary:
    """One row of the perception table (NaN: not available).

    completion: "GSP", "PCN", "input" (the do-nothing row) or "" (none). Distances in cm,
    means over the scenes; fscore 0–1. gcp_*: over the scenes with a true category id and
    logits; gcp_categories: categories present in their labels; gcp_per_category_f1: name ->
    F1.
    """

    method: str
    num_scenes: int
    completion: str
    chamfer_cm: float = math.nan
    accuracy_cm: float = math.nan
    completeness_cm: float = math.nan
    fscore: float = math.nan
    gcp_scenes: int = 0
    gcp_categories: int = 0
    gcp_accuracy_percent: float = math.nan
    gcp_macro_f1: float = math.nan
    gcp_per_category_f1: dict[str, float] = dataclasses.field(default_factory=dict)


def _mean(values: list[float | None]) -> float:
    kept = [v for v in values if v is not None]
    return float(np.mean(kept)) if kept else math.nan


def summarize_perception(records: Sequence[ScenePerception]) -> dict[str, PerceptionSummary]:
    """The do-nothing row (``OBSERVED_ROW``, over the distinct scenes) first, then one row per
    method in first-seen order, each followed by "METHOD (input ∪ SOURCE)" when the method
    completes. Empty when there are no records."""
    if not records:
        return {}
    out: dict[str, PerceptionSummary] = {}
    by_scene = {r.scene: r for r in records}
    scenes = [by_scene[k] for k in sorted(by_scene)]
    out[OBSERVED_ROW] = PerceptionSummary(
        method=OBSERVED_ROW,
        num_scenes=len(scenes),
        completion="input",
        chamfer_cm=_mean([r.observed_chamfer_cm for r in scenes]),
        accuracy_cm=_mean([r.observed_accuracy_cm for r in scenes]),
        completeness_cm=_mean([r.observed_completeness_cm for r in scenes]),
        fscore=_mean([r.observed_fscore for r in scenes]),
    )
    for method in dict.fromkeys(r.method for r in records):
        mine = [r for r in records if r.method == method]
        row = PerceptionSummary(
            method=method,
            num_scenes=len(mine),
            completion=next((r.completion for r in mine if r.completion), ""),
            chamfer_cm=_mean([r.chamfer_cm for r in mine]),
            accuracy_cm=_mean([r.accuracy_cm for r in mine]),
            completeness_cm=_mean([r.completeness_cm for r in mine]),
            fscore=_mean([r.fscore for r in mine]),
        )
        cls = [r for r in mine if r.category_id >= 0 and r.predicted_category_id is not None]
        if cls:
            sc = classification_scores(
                pred=np.array([r.predicted_category_id for r in cls]),
                target=np.array([r.category_id for r in cls]),
            )
            names = {r.category_id: r.category or str(r.category_id) for r in cls}
            row.gcp_scenes = len(cls)
            row.gcp_categories = len(sc.labels)
            row.gcp_accuracy_percent = 100.0 * sc.accuracy
            row.gcp_macro_f1 = sc.macro_f1
            row.gcp_per_category_f1 = {names[c]: f for c, f in sc.per_class_f1.items()}
        out[method] = row
        if any(r.union_chamfer_cm is not None for r in mine):
            name = f"{method} (input ∪ {row.completion})"
            out[name] = PerceptionSummary(
                method=name,
                num_scenes=len(mine),
                completion=f"input ∪ {row.completion}",
                chamfer_cm=_mean([r.union_chamfer_cm for r in mine]),
                accuracy_cm=_mean([r.union_accuracy_cm for r in mine]),
                completeness_cm=_mean([r.union_completeness_cm for r in mine]),
                fscore=_mean([r.union_fscore for r in mine]),
            )
    return out


def _num(value: float, fmt: str) -> str:
    return fmt.format(value) if math.isfinite(value) else "–"


def perception_markdown(
    summaries: dict[str, PerceptionSummary],
    *,
    surface_points: int = SURFACE_POINTS,
    threshold: float = FSCORE_THRESHOLD,
) -> str:
    """The Global Perception block: one row per method plus the do-nothing row."""
    if not summaries:
        return ""
    t_cm = 100.0 * threshold
    lines = [
        "### Global Perception (GSP completion, GCP category)",
        "",
        f"| | completion | Chamfer (cm) ↓ | acc (cm) ↓ | comp (cm) ↓ | F@{t_cm:g}cm ↑ | "
        "GCP acc (%) ↑ | GCP macro-F1 ↑ | scenes |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, s in summaries.items():
        cells = [
            s.completion or "–",
            _num(s.chamfer_cm, "{:.3f}"),
            _num(s.accuracy_cm, "{:.3f}"),
            _num(s.completeness_cm, "{:.3f}"),
            _num(s.fscore, "{:.3f}"),
            _num(s.gcp_accuracy_percent, "{:.1f}"),
            _num(s.gcp_macro_f1, "{:.3f}"),
            str(s.num_scenes),
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"Chamfer = ½ (acc + comp): acc = mean distance of output points to the nearest of "
        f"{surface_points} points on the true object surface, comp = the reverse; camera "
        f"frame. F@{t_cm:g}cm = 2PR/(P+R) with P, R the shares within {t_cm:g} cm. GCP macro-F1 "
        "over the categories present in the split. METHOD (input ∪ X): the input's object points "
        "plus the completion.",
        "",
    ]
    return "\n".join(lines)


@dataclasses.dataclass
class PerceptionOutputs:
    """What the evaluation report writes: the Markdown block (perception.md, printed under the
    grasp table) and summary.json's "perception" entry (protocol, rows, per-scene records)."""

    markdown: str
    summary: dict[str, Any]


def perception_outputs(records: Sequence[ScenePerception]) -> PerceptionOutputs:
    """The report outputs of per-scene records (all methods of one evaluation)."""
    rows = summarize_perception(records)
    protocol = {
        "surface_points": SURFACE_POINTS,
        "frame": "camera, metres (distances printed in cm)",
        "chamfer": "0.5 * (accuracy + completeness), Euclidean nearest-neighbour means",
        "fscore_threshold_cm": 100.0 * FSCORE_THRESHOLD,
        "gcp_macro_f1": "unweighted mean of per-class F1 over the categories in the labels",
        "observed_row": OBSERVED_ROW,
    }
    return PerceptionOutputs(
        markdown=perception_markdown(rows),
        summary={
            "protocol": protocol,
            "rows": {name: dataclasses.asdict(row) for name, row in rows.items()},
            "scenes": [dataclasses.asdict(r) for r in records],
        },
    )


# ---------------------------------------------------------------------------- files


def write_perception_json(path: str | Path, records: Sequence[ScenePerception]) -> Path:
    """Per-scene records as JSON, written atomically."""
    from s2hgrasp.io import atomic_write_text

    data = [dataclasses.asdict(r) for r in records]
    atomic_write_text(path, json.dumps(data) + "\n")
    return Path(path)


def read_perception_json(path: str | Path) -> list[ScenePerception]:
    """Records written by :func:`write_perception_json` (one-line ValueError if not)."""
    try:
        data = json.loads(Path(path).read_text())
        return [ScenePerception(**row) for row in data]
    except (OSError, TypeError, ValueError) as exc:
        raise ValueError(f"{path} is not a perception record file: {exc}") from None


def perception_shard_path(out_dir: str | Path, shard: tuple[int, int]) -> Path:
    k, n = shard
    return Path(out_dir) / "shards" / f"perception_{k:03d}_of_{n:03d}.json"


def merge_perception_shards(out_dir: str | Path, num_shards: int) -> list[ScenePerception]:
    """The records of every shard that wrote some, in the unsharded order (methods as first
    seen, then scenes)."""
    out: list[ScenePerception] = []
    for k in range(num_shards):
        path = perception_shard_path(out_dir, (k, num_shards))
        if path.is_file():
            out += read_perception_json(path)
    order = {m: i for i, m in enumerate(dict.fromkeys(r.method for r in out))}
    return sorted(out, key=lambda r: (order[r.method], r.scene))
