"""Run grasp synthesis (or annotation import) over an object set: resumable and shardable.

Issue 4, item 3. One grasp file per object, ``<out>/<object_id>.npz``, written atomically, so
a killed run leaves only complete files and a rerun skips the objects already done (an object
with no kept grasp still gets a file, with K = 0, so it is not retried forever). The resolved
config is written to ``<out>/synth_config.yaml``; a rerun with a different config into the
same folder is refused, so one folder never mixes settings. Sharding: ``--shard K/N`` (0 <= K < N,
the project's one convention, s2hgrasp.sharding) takes the objects whose index in the object
list's fixed order satisfies index % N == K.
The summary counts only the work of this run.
With ``table_poses`` (``table_poses.py``), each object is synthesized with the table of each of
the dataset builder's resting poses, and its file also holds a ``pose_index`` per grasp; those
settings are recorded in ``<out>/table_poses.yaml`` and checked on resume like the config.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml
from tqdm import tqdm

from s2hgrasp.config import config_to_dict, save_config
from s2hgrasp.grasps.io import grasp_path, save_grasps
from s2hgrasp.grasps.synthesize import GraspScorer, GraspSynthesizer, SynthConfig
from s2hgrasp.sharding import Shard

if TYPE_CHECKING:
    from s2hgrasp.grasps.table_poses import TablePoseSettings

CONFIG_NAME = "synth_config.yaml"


@dataclass
class RunSummary:
    """What one run did (finished objects found on disk are counted as skipped only)."""

    objects: int  # objects in this shard
    done: int  # objects processed by this run
    skipped: int  # objects whose file already existed
    attempted: int  # candidates optimized (or annotations read)
    kept: int
    seconds: float

    @property
    def kept_per_second(self) -> float:
        return self.kept / self.seconds if self.seconds > 0 else 0.0

    def line(self) -> str:
        return (
            f"objects {self.done} done, {self.skipped} skipped (of {self.objects}); "
            f"attempted {self.attempted}, kept {self.kept}, "
            f"{self.kept_per_second:.2f} kept/s ({60 * self.kept_per_second:.1f} kept/min)"
        )


def _check_config(out_dir: Path, cfg: Any) -> None:
    """Write the resolved config, or refuse when the folder holds a different one."""
    path = out_dir / CONFIG_NAME
    if path.is_file():
        existing = yaml.safe_load(path.read_text())
        if existing != config_to_dict(cfg):
            raise ValueError(
                f"{path} holds a different config; resume with the same settings or use a new --out"
            )
        return
    save_config(cfg, path)


def run_synthesis(
    *,
    objects: Iterable[Any],
    out_dir: str | Path,
    per_object: int,
    cfg: SynthConfig,
    shard: Shard | None = None,
    progress: bool = True,
    table_poses: TablePoseSettings | None = None,
) -> RunSummary:
    """Synthesize ``per_object`` grasps for each object of the shard that has no file yet.

    objects: ObjectMesh instances in a stable order (``iter_objects`` sorts them).
    shard: this run's part of the objects (``Shard.parse("K/N")``); None: all of them.
    table_poses: when given, synthesize ``table_poses.per_pose`` grasps with the table of each
    of the builder's resting poses instead (``table_poses.py``; ``per_object`` is then unused),
    and write each file with its ``pose_index``. The settings are recorded in the folder.
    """
    from s2hgrasp.grasps.table_poses import (
        check_table_settings,
        object_table_poses,
        save_table_grasps,
        synthesize_table_grasps,
    )
    from s2hgrasp.hand import hand_model_name, load_hand

    if per_object < 1:
        raise ValueError(f"--per-object must be at least 1, got {per_object}")
    if table_poses is not None:
        table_poses.validate()
        if cfg.table != "none":
            raise ValueError(
                f"table={cfg.table!r} with table poses: each pose brings its own table, "
                "use table=none"
            )
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _check_config(out_dir, cfg)
    if table_poses is not None:
        check_table_settings(out_dir, table_poses)
    objs = (shard or Shard()).take(list(objects))
    todo = [o for o in objs if not grasp_path(out_dir, o.object_id).is_file()]
    start = time.perf_counter()
    summary = RunSummary(
        objects=len(objs), done=0, skipped=len(objs) - len(todo), attempted=0, kept=0, seconds=0.0
    )
    if todo:
        hand = load_hand(cfg.hand)
        hand_model = hand_model_name(cfg.hand)
        synth = GraspSynthesizer(hand=hand, cfg=cfg, hand_model=hand_model)
        scorer = GraspScorer(
            hand_faces=hand.faces.cpu().numpy(),
            vertex_finger=synth.finger_labels,
            gravity=cfg.filter.gravity,
            workers=cfg.metric_workers,
        )
        bar = tqdm(todo, desc="synthesizing", unit="object", disable=not progress, file=sys.stderr)
        for obj in bar:
            path = grasp_path(out_dir, obj.object_id)
            if table_poses is None:
                result = synth.synthesize_object(obj=obj, per_object=per_object, scorer=scorer)
                save_grasps(path, result.grasps)
            else:
                result = synthesize_table_grasps(
                    synth=synth,
                    obj=obj,
                    poses=object_table_poses(obj=obj, settings=table_poses),
                    per_pose=table_poses.per_pose,
                    clearance=table_poses.clearance + table_poses.margin,
                )
                save_table_grasps(path, result.grasps, result.pose_index)
            summary.done += 1
            summary.attempted += result.attempted
            summary.kept += len(result.grasps)
            bar.set_postfix(kept=summary.kept, last=f"{obj.object_id}:{len(result.grasps)}")
    summary.seconds = time.perf_counter() - start
    return summary


def run_import(
    *,
    annotations: str | Path,
    objects: Iterable[Any],
    out_dir: str | Path,
    cfg: SynthConfig,
    units: str | None = None,
    flat_hand_mean: bool = True,
    frame: str = "object",
    progress: bool = True,
) -> RunSummary:
    """Filter OakInk-style annotations (``importer.py``) and write them as grasp files.

    Objects without annotations are skipped; annotations naming no known object are an error.
    """
    from s2hgrasp.grasps.importer import AnnotationError, import_object_grasps, read_annotations
    from s2hgrasp.grasps.synthesize import table_plane
    from s2hgrasp.hand import hand_model_name, load_hand

    if frame not in ("object", "mesh_file"):
        raise ValueError(f"frame must be object or mesh_file, got {frame!r}")
    ann = read_annotations(path=annotations, units=units)  # type: ignore[arg-type]
    by_id = {o.object_id: o for o in objects}
    unknown = sorted(set(ann.hands) - set(by_id))
    if unknown:
        raise AnnotationError(f"annotations name unknown objects: {', '.join(unknown[:5])}")
    out_dir = Path(out_dir)
    start = time.perf_counter()
    summary = RunSummary(
        objects=len(ann.hands), done=0, skipped=0, attempted=0, kept=0, seconds=0.0
    )
    hand = load_hand(cfg.hand)
    hand_model = hand_model_name(cfg.hand)
    from s2hgrasp.grasps.filter import vertex_finger_labels

    scorer = GraspScorer(
        hand_faces=hand.faces.cpu().numpy(),
        vertex_finger=vertex_finger_labels(skinning_weights=hand.weights),
        gravity=cfg.filter.gravity,
        workers=cfg.metric_workers,
    )
    ids = sorted(ann.hands)
    for object_id in tqdm(
        ids, desc="importing", unit="object", disable=not progress, file=sys.stderr
    ):
        path = grasp_path(out_dir, object_id)
        if path.is_file():
            summary.skipped += 1
            continue
        obj = by_id[object_id]
        result = import_object_grasps(
            hands=ann.hands[object_id],
            obj=obj,
            hand=hand,
            hand_model=hand_model,
            scorer=scorer,
            filter_cfg=cfg.filter,
            source=str(annotations),
            plane=table_plane(vertices=obj.vertices, mode=cfg.table),
            flat_hand_mean=flat_hand_mean,
            frame=frame,  # type: ignore[arg-type]
        )
        save_grasps(path, result.grasps)
        summary.done += 1
        summary.attempted += result.grasps.attempted
        summary.kept += len(result.grasps)
    summary.seconds = time.perf_counter() - start
    return summary
