"""Table-aware ground-truth grasps for the resting poses the dataset builder will use.

S2HGD (paper §4, "Data Processing") moves every grasp of an object into each resting pose and
discards the ones that touch the table; ``s2hgrasp.data.annotate`` calls a grasp touching when
a hand vertex lies less than ``table_clearance`` (5 mm) above the table top z = 0. Grasps
synthesized without a table wrap under flat objects (phones, pens, knives lying down), so
nearly all of them fail in every pose and the scene is dropped.

This module synthesizes grasps *with* the table of each resting pose instead. The poses are
the builder's own: ``s2hgrasp.data.builder.scene_resting_pose`` runs the same seeded drop that
``build_scene`` runs, so they are known before synthesis. For a pose (R, t) that maps object →
world, the table z = 0 is, in the object frame, the plane n·x + d = 0 with n = Rᵀ e_z (the
third row of R) and d = t_z. The synthesizer gets that plane raised by the clearance (plus a
tiny margin against round-off), so its starts approach from above the table, its table energy
pushes every vertex above the raised plane and its filter rejects any vertex below it: a kept
grasp has no vertex within the clearance of the real table. The simulation test of the filter
pulls the object along −n (the protocol's gravity against the table normal).

A grasp file stays in the object frame (docs/interfaces.md) and holds the union of the grasps
of all poses, plus an int16 array ``pose_index`` (K,): the resting pose a grasp was synthesized
for, −1 for a grasp synthesized without a table (``load_pose_index`` gives −1s for files that
lack the array).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from s2hgrasp.config import config_to_dict, save_config
from s2hgrasp.data.config import BuildConfig, SettleConfig
from s2hgrasp.grasps.io import GraspSet, save_grasps
from s2hgrasp.grasps.synthesize import GraspScorer, GraspSynthesizer
from s2hgrasp.io import atomic_path

__all__ = [
    "SETTINGS_NAME",
    "TableGrasps",
    "TablePose",
    "TablePoseSettings",
    "check_table_settings",
    "default_per_pose",
    "load_pose_index",
    "object_table_poses",
    "save_table_grasps",
    "synthesize_table_grasps",
    "table_plane_in_object_frame",
]

SETTINGS_NAME = "table_poses.yaml"


@dataclass
class TablePoseSettings:
    """What fixes the table poses of a run and how grasps keep clear of the table.

    seed, settle, poses: the data config's ``seed``, ``settle`` section and ``settle.poses``,
    which fix the builder's resting poses. clearance: metres; the dataset's rule (the data
    config's ``table_clearance``, 5 mm): no hand vertex this close to the table. margin:
    metres added to the clearance during synthesis so that round-off never flips a grasp at
    the limit. per_pose: grasps to keep per resting pose.
    """

    seed: int = 0
    settle: SettleConfig = field(default_factory=SettleConfig)
    clearance: float = 0.005
    margin: float = 1e-4
    per_pose: int = 4

    @property
    def poses(self) -> int:
        return self.settle.poses

    @classmethod
    def from_build(
        cls, *, build: BuildConfig, per_pose: int, clearance: float | None = None
    ) -> TablePoseSettings:
        """The settings of a data config (its seed, settle section and table clearance)."""
        settings = cls(
            seed=build.seed,
            settle=dataclasses.replace(build.settle),
            clearance=build.table_clearance if clearance is None else float(clearance),
            per_pose=per_pose,
        )
        settings.validate()
        return settings

    def validate(self) -> None:
        """Raise ValueError with one line on settings no run can use."""
        if self.settle.poses < 1:
            raise ValueError(f"settle.poses must be at least 1, got {self.settle.poses}")
        if self.per_pose < 1:
            raise ValueError(f"grasps per pose must be at least 1, got {self.per_pose}")
        if not (self.clearance >= 0 and self.margin >= 0):
            raise ValueError(
                f"table clearance and margin must be >= 0, got {self.clearance}, {self.margin}"
            )

    def build_config(self) -> BuildConfig:
        """A BuildConfig with the fields that decide the resting poses (for the builder)."""
        return BuildConfig(seed=self.seed, settle=self.settle, table_clearance=self.clearance)


def default_per_pose(*, per_object: int, poses: int) -> int:
    """Grasps per pose so that all poses together give about ``per_object`` (rounded up)."""
    return max(1, math.ceil(per_object / poses))


@dataclass(frozen=True)
class TablePose:
    """One resting pose of an object and its table in the object frame.

    pose_index: the builder's pose id. rotation: (3, 3), translation: (3,): object → world,
    table top z = 0. plane: (4,) float64, the table n·x + d = 0 in the object frame, unit n
    pointing up (away from the table). settled: whether the drop came to rest.
    """

    pose_index: int
    rotation: np.ndarray
    translation: np.ndarray
    plane: np.ndarray
    settled: bool


def table_plane_in_object_frame(
    *, rotation: np.ndarray, translation: np.ndarray, height: float = 0.0
) -> np.ndarray:
    """The world plane z = ``height`` expressed in the object frame of a pose.

    rotation: (3, 3), translation: (3,): object → world, x_w = R x_o + t. A point's height
    above the plane is e_z·(R x_o + t) − height = R[2]·x_o + (t_z − height), so the plane is
    n = R[2] (unit, since R is a rotation), d = t_z − height. Returns (4,) float64 [n, d].
    """
    rot = np.asarray(rotation, dtype=np.float64)
    trans = np.asarray(translation, dtype=np.float64).reshape(-1)
    if rot.shape != (3, 3) or trans.shape != (3,):
        raise ValueError(f"pose must be a (3, 3) rotation and a (3,) translation, got {rot.shape}")
    if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6):
        raise ValueError("pose rotation is not orthonormal")
    return np.concatenate([rot[2], [trans[2] - float(height)]])


def object_table_poses(*, obj: object, settings: TablePoseSettings) -> list[TablePose]:
    """The builder's resting poses of ``obj`` (same seeds, same settle), with their planes.

    obj: an ObjectMesh (vertices, faces, object_id).
    """
    from s2hgrasp.data.builder import scene_resting_pose

    build = settings.build_config()
    out = []
    for pose_id in range(settings.poses):
        pose = scene_resting_pose(obj=obj, pose_id=pose_id, config=build)
        out.append(
            TablePose(
                pose_index=pose_id,
                rotation=pose.rotation,
                translation=pose.translation,
                plane=table_plane_in_object_frame(
                    rotation=pose.rotation, translation=pose.translation
                ),
                settled=bool(pose.settled),
            )
        )
    return out


@dataclass
class TableGrasps:
    """The grasps of one object over its resting poses.

    grasps: the union, object frame; pose_index: (K,) int16 pose of each grasp;
    kept_per_pose: grasps kept in each pose (in pose order); attempted: candidates optimized;
    rejected: reason -> count over all poses; seconds: wall time.
    """

    grasps: GraspSet
    pose_index: np.ndarray
    kept_per_pose: list[int]
    attempted: int
    rejected: dict[str, int]
    seconds: float


def synthesize_table_grasps(
    *,
    synth: GraspSynthesizer,
    obj: object,
    poses: list[TablePose],
    per_pose: int,
    clearance: float,
) -> TableGrasps:
    """Synthesize up to ``per_pose`` grasps on ``obj`` with the table of each pose.

    Each pose runs ``synth.synthesize_object`` with its plane raised by ``clearance`` (metres)
    and gravity −|g| n in the simulation, on its own random stream (object id and pose index),
    so a pose's grasps do not depend on the other poses, the order or the shard.
    """
    start = time.perf_counter()
    g = float(np.linalg.norm(synth.cfg.filter.gravity))
    faces = synth.hand.faces.detach().cpu().numpy()
    sets: list[GraspSet] = []
    index: list[np.ndarray] = []
    kept: list[int] = []
    rejected: dict[str, int] = {}
    attempted = 0
    for pose in poses:
        normal = pose.plane[:3]
        scorer = GraspScorer(
            hand_faces=faces,
            vertex_finger=synth.finger_labels,
            gravity=tuple(-g * normal),
            workers=synth.cfg.metric_workers,
        )
        raised = np.concatenate([normal, [pose.plane[3] - clearance]])
        result = synth.synthesize_object(
            obj=obj,
            per_object=per_pose,
            scorer=scorer,
            table=raised,
            seed_name=f"{obj.object_id}/pose{pose.pose_index}",
        )
        sets.append(result.grasps)
        index.append(np.full(len(result.grasps), pose.pose_index, dtype=np.int16))
        kept.append(len(result.grasps))
        attempted += result.attempted
        for reason, count in result.rejected.items():
            rejected[reason] = rejected.get(reason, 0) + count
    return TableGrasps(
        grasps=_union(sets, obj=obj, synth=synth, attempted=attempted),
        pose_index=np.concatenate(index) if index else np.zeros(0, dtype=np.int16),
        kept_per_pose=kept,
        attempted=attempted,
        rejected=rejected,
        seconds=time.perf_counter() - start,
    )


def _union(
    sets: list[GraspSet], *, obj: object, synth: GraspSynthesizer, attempted: int
) -> GraspSet:
    """One GraspSet holding the grasps of ``sets`` in order."""

    def cat(name: str) -> np.ndarray:
        parts = [getattr(s, name) for s in sets]
        return np.concatenate(parts) if parts else np.zeros(0)

    return GraspSet(
        hand=cat("hand").reshape(-1, 61),
        hand_model=synth.hand_model,
        object_id=obj.object_id,
        category=obj.category,
        seed=synth.cfg.seed,
        penetration_depth_cm=cat("penetration_depth_cm"),
        penetration_volume_cm3=cat("penetration_volume_cm3"),
        displacement_cm=cat("displacement_cm"),
        contact=cat("contact"),
        fingers_in_contact=cat("fingers_in_contact"),
        source="synthesized",
        attempted=attempted,
    )


def save_table_grasps(path: str | Path, grasps: GraspSet, pose_index: np.ndarray) -> None:
    """Write a grasp file (``save_grasps`` layout) with its ``pose_index`` (K,), atomically."""
    pose_index = np.asarray(pose_index, dtype=np.int16).reshape(-1)
    if len(pose_index) != len(grasps):
        raise ValueError(f"{len(pose_index)} pose indices for {len(grasps)} grasps")
    with atomic_path(path) as tmp:
        save_grasps(tmp, grasps)  # the one grasp-file layout; then add the pose index
        with np.load(tmp, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        np.savez(tmp, **arrays, pose_index=pose_index)


def load_pose_index(path: str | Path) -> np.ndarray:
    """(K,) int16 pose index of each grasp of a file; −1 (no table) when it has none."""
    with np.load(path, allow_pickle=False) as data:
        if "pose_index" in data.files:
            return data["pose_index"].astype(np.int16)
        return np.full(len(data["hand"]), -1, dtype=np.int16)


def check_table_settings(out_dir: str | Path, settings: TablePoseSettings) -> None:
    """Write ``<out>/table_poses.yaml``, or refuse a folder made with other table settings."""
    path = Path(out_dir) / SETTINGS_NAME
    if path.is_file():
        if yaml.safe_load(path.read_text()) != config_to_dict(settings):
            raise ValueError(
                f"{path} holds other table-pose settings; resume with the same ones or use a "
                "new --out"
            )
        return
    save_config(settings, path)
