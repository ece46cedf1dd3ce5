"""Test scenes of an evaluation: one view each, camera frame, metres.

Scenes come from a built dataset's test split (:class:`DatasetScenes`: View-S2HGD or
Object-S2HGD) or are made on the fly from a folder of unseen meshes (:class:`ObjectFolderScenes`,
the paper's HO3D / ObMan-object generalization sets: a few resting poses × a few camera views
per mesh, with the dataset builder's settle / camera / ray-cast / cloud code, no annotations).
Every scene set also gives the object meshes its grasps are scored against (``meshes``) and a
description from which :func:`open_scene_set` rebuilds it (the merge step of a sharded run).
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from s2hgrasp.config import config_to_dict, from_dict
from s2hgrasp.data.builder import (
    render_view,
    scene_camera_rig,
    scene_resting_pose,
    table_plane_in_camera,
)
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.data.dataset import S2HGDataset
from s2hgrasp.objects import CATEGORIES, iter_objects, load_mesh_folder, make_object
from s2hgrasp.scenes.raycast import SceneRaycaster

__all__ = [
    "DatasetScenes",
    "EvalScene",
    "ObjectFolderScenes",
    "SceneBatches",
    "SceneSet",
    "object_folder_scenes",
    "object_meshes",
    "open_scene_set",
    "records_scenes",
    "shard_batches",
]


@dataclasses.dataclass
class EvalScene:
    """One test scene (one view), camera frame, metres.

    scene: position in the scene set (the key of every record); points: (N, 3) float32;
    point_labels: (N,) uint8; table_plane: (4,) n·x + d = 0, n up; object_pose: (4, 4) object
    mesh → camera; hand: (61,) the annotated grasp, or None (no annotations); hand_pool:
    (P, 61) every table-clear grasp the dataset stores for this view (the annotation first), or
    None (a dataset built without the pool, or no annotations);
    sample_index: the dataset row (−1 for generated scenes); category_id: the dataset's class
    id, the GCP target (−1: none in the model's label space, as for mesh-folder scenes).
    """

    scene: int
    points: np.ndarray
    point_labels: np.ndarray
    table_plane: np.ndarray
    object_pose: np.ndarray
    object_id: str
    category: str
    pose_id: int
    view_id: int
    hand: np.ndarray | None
    sample_index: int = -1
    hand_pool: np.ndarray | None = None
    category_id: int = -1


# (batch number, that batch's scenes that exist): one shard's share of a scene set.
SceneBatches = list[tuple[int, list[EvalScene]]]


class SceneSet(Protocol):
    """Test scenes addressed by position; ``scene(i)`` is None for a view that was dropped."""

    has_annotations: bool
    hand_model: str  # the hand model of the annotations ("open" or a MANO file)

    def __len__(self) -> int: ...

    def scene(self, i: int) -> EvalScene | None: ...

    def meshes(self, object_ids: set[str]) -> dict[str, Any]: ...

    def describe(self) -> dict[str, Any]: ...


# ---------------------------------------------------------------------------- scene sets


class DatasetScenes:
    """The test side of a built dataset's split (View-S2HGD "view" or Object-S2HGD "object").

    max_scenes: keep an evenly spaced subset of at most this many scenes (every object keeps
    some); None keeps all.
    """

    has_annotations = True

    def __init__(
        self, *, root: str | Path, split: str, subset: str = "test", max_scenes: int | None = None
    ) -> None:
        if split not in ("view", "object"):
            raise ValueError(f"--split must be 'view' or 'object', got {split!r}")
        self.root = Path(root)
        if not (self.root / "index.json").is_file():
            raise ValueError(f"{self.root} is not a built dataset (no index.json)")
        self.split = split
        self.subset = subset
        self.dataset = S2HGDataset(root=self.root, split=split, subset=subset)  # type: ignore[arg-type]
        n = len(self.dataset)
        if n == 0:
            raise ValueError(f"{self.root}: the {split} split has no {subset} samples")
        if max_scenes is not None and max_scenes < 1:
            raise ValueError(f"max scenes must be positive, got {max_scenes}")
        if max_scenes is None or max_scenes >= n:
            self.items = list(range(n))
        else:
            self.items = np.unique(np.linspace(0, n - 1, max_scenes).round().astype(int)).tolist()
        self.max_scenes = max_scenes
        self._categories = {
            o["object_id"]: o["category"] for o in self.dataset.store.index["objects"]
        }

    def __len__(self) -> int:
        return len(self.items)

    def scene(self, i: int) -> EvalScene:
        s = self.dataset[self.items[i]]
        return EvalScene(
            scene=i,
            points=s.points.numpy(),
            point_labels=s.point_labels.numpy(),
            table_plane=s.table_plane.numpy().astype(np.float64),
            object_pose=s.object_pose.numpy().astype(np.float64),
            object_id=s.object_id,
            category=self._categories.get(s.object_id, ""),
            pose_id=int(s.pose_id),
            view_id=int(s.view_id),
            hand=s.hand.numpy(),
            sample_index=int(s.index),
            hand_pool=self._pool(int(s.index)),
            category_id=int(s.category),
        )

    def _pool(self, row: int) -> np.ndarray | None:
        """(P, 61) the stored table-clear grasps of dataset row ``row``, or None."""
        store = self.dataset.store
        off = getattr(store, "hand_all_offsets", None)
        if off is None:
            return None
        return np.asarray(store.hand_all[int(off[row]) : int(off[row + 1])], dtype=np.float32)

    def meshes(self, object_ids: set[str]) -> dict[str, Any]:
        return object_meshes(self.dataset.store, object_ids)

    @property
    def hand_model(self) -> str:
        """The hand model the dataset's annotations use (its build config's ``hand``)."""
        return str(self.dataset.store.index.get("config", {}).get("hand", "open"))

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "dataset",
            "root": str(self.root),
            "split": self.split,
            "subset": self.subset,
            "max_scenes": self.max_scenes,
        }


class ObjectFolderScenes:
    """Single-view test scenes made from a folder of meshes (no annotations).

    objects: the meshes (``load_mesh_folder``); build: a ``BuildConfig`` giving the settle,
    camera and cloud settings (and ``seed``); poses: resting poses per object; views: camera
    views per pose, evenly spaced over the build's camera rig. Scene i is (object, pose, view)
    in that order; it is rendered when asked for and is None when the view is dropped (too few
    object or table pixels, the builder's rule). Every draw is seeded from (seed, object id,
    pose, view), so any scene can be rebuilt alone (shards, renders).
    """

    has_annotations = False
    hand_model = "open"  # no annotations; unused

    def __init__(
        self,
        *,
        objects: Sequence[Any],
        build: Any,
        poses: int,
        views: int,
        folder: str | Path | None = None,
        units: str = "m",
    ) -> None:
        if not objects:
            raise ValueError("the object folder holds no meshes")
        if poses < 1 or views < 1:
            raise ValueError("--poses and --views must be at least 1")
        total = build.cameras.views
        if views > total:
            raise ValueError(f"--views {views} exceeds the {total} cameras of the rig")
        self.objects = list(objects)
        self.build = build
        self.poses = poses
        self.view_ids = np.unique(np.linspace(0, total - 1, views).round().astype(int)).tolist()
        self.folder = None if folder is None else str(folder)
        self.units = units
        self._settled: dict[tuple[int, int], Any] = {}

    def __len__(self) -> int:
        return len(self.objects) * self.poses * len(self.view_ids)

    def _pose(self, obj_index: int, pose_id: int) -> Any:
        key = (obj_index, pose_id)
        if key not in self._settled:
            obj = self.objects[obj_index]
            self._settled[key] = scene_resting_pose(obj=obj, pose_id=pose_id, config=self.build)
        return self._settled[key]

    def scene(self, i: int) -> EvalScene | None:
        if not 0 <= i < len(self):
            raise IndexError(f"scene {i} out of range for {len(self)} scenes")
        per_object = self.poses * len(self.view_ids)
        obj_index, rest = divmod(i, per_object)
        pose_id, v = divmod(rest, len(self.view_ids))
        view_id = self.view_ids[v]
        obj = self.objects[obj_index]
        pose = self._pose(obj_index, pose_id)
        cfg = self.build
        world = obj.vertices @ pose.rotation.T + pose.translation
        rig = scene_camera_rig(
            world_vertices=world, config=cfg, object_id=obj.object_id, pose_id=pose_id
        )
        extrinsic = rig.extrinsics[view_id]
        caster = SceneRaycaster(
            object_vertices=world,
            object_faces=obj.faces,
            table_size=cfg.table_size,
            nthreads=cfg.raycast_threads,
        )
        view = render_view(
            caster=caster,
            object_id=obj.object_id,
            pose_id=pose_id,
            view_id=view_id,
            extrinsic=extrinsic,
            config=cfg,
        )
        if view.drop_reason:
            return None
        plane = table_plane_in_camera(extrinsic)
        return EvalScene(
            scene=i,
            points=view.points,
            point_labels=view.labels,
            table_plane=plane.astype(np.float64),
            object_pose=extrinsic @ pose.matrix,
            object_id=obj.object_id,
            category=obj.category,
            pose_id=pose_id,
            view_id=view_id,
            hand=None,
        )

    def meshes(self, object_ids: set[str]) -> dict[str, Any]:
        found = {o.object_id: o for o in self.objects if o.object_id in object_ids}
        missing = sorted(object_ids - set(found))
        if missing:
            raise ValueError(f"objects {missing[:3]} are not in the mesh folder")
        return found

    def describe(self) -> dict[str, Any]:
        return {
            "kind": "objects",
            "folder": self.folder,
            "units": self.units,
            "poses": self.poses,
            "views": len(self.view_ids),
            "build": config_to_dict(self.build),
        }


def object_meshes(store: Any, object_ids: set[str]) -> dict[str, Any]:
    """``object_id -> ObjectMesh`` for the ids of a built dataset (``StoredDataset``).

    Procedural ids (``<category>_<seed:04d>``) are rebuilt directly; others are looked up by
    walking the build's object spec once.
    """
    found: dict[str, Any] = {}
    spec = str(store.index.get("config", {}).get("objects", ""))
    rest = set()
    for oid in object_ids:
        category, _, seed = oid.rpartition("_")
        if spec.startswith("procedural") and category in CATEGORIES and seed.isdigit():
            found[oid] = make_object(category, int(seed))
        else:
            rest.add(oid)
    if rest:
        if not spec:
            raise ValueError(f"{store.root}: index.json names no object spec to find meshes in")
        for obj in iter_objects(spec):
            if obj.object_id in rest:
                found[obj.object_id] = obj
                rest.discard(obj.object_id)
                if not rest:
                    break
    if rest:
        raise ValueError(f"objects {sorted(rest)[:3]} are not in the build's spec {spec!r}")
    return found


def shard_batches(*, num_scenes: int, batch_size: int, shard: tuple[int, int]) -> list[range]:
    """The batches (ranges of scene positions) that shard (K, N) evaluates."""
    k, n = shard
    starts = range(0, num_scenes, batch_size)
    return [range(s, min(s + batch_size, num_scenes)) for b, s in enumerate(starts) if b % n == k]


def open_scene_set(description: dict[str, Any]) -> SceneSet:
    """Rebuild a scene set from its ``describe()`` (the merge step renders from it)."""
    kind = description.get("kind")
    if kind == "dataset":
        return DatasetScenes(
            root=description["root"],
            split=description["split"],
            subset=description.get("subset", "test"),
            max_scenes=description.get("max_scenes"),
        )
    if kind == "objects":
        return object_folder_scenes(
            folder=description["folder"],
            poses=int(description["poses"]),
            views=int(description["views"]),
            build=description.get("build"),
            units=description.get("units", "m"),
        )
    raise ValueError(f"unknown scene set kind {kind!r}")


def records_scenes(scene_set: SceneSet, records: Sequence[Any]) -> dict[int, EvalScene]:
    """{scene: EvalScene} of the scenes an evaluation's records (``GraspRecord``) were drawn
    for, each checked against its records: a one-line ValueError when a record's scene is not
    in ``scene_set`` or holds another object or view there (then the evaluation was made on
    another scene set)."""
    out: dict[int, EvalScene] = {}
    for r in records:
        if r.scene not in out:
            s = scene_set.scene(r.scene) if 0 <= r.scene < len(scene_set) else None
            if s is None:
                raise ValueError(
                    f"scene {r.scene} is not in the scene set (was the evaluation made on it?)"
                )
            out[r.scene] = s
        s = out[r.scene]
        if (s.object_id, s.view_id) != (r.object_id, r.view_id):
            raise ValueError(
                f"scene {r.scene} is {r.object_id} view {r.view_id} in the records but "
                f"{s.object_id} view {s.view_id} in the scene set"
            )
    return out


def object_folder_scenes(
    *,
    folder: str | Path,
    poses: int = 2,
    views: int = 3,
    build: Any = None,
    units: str = "m",
) -> ObjectFolderScenes:
    """Scenes of every mesh under ``folder`` (``load_mesh_folder`` layout: one sub-folder per
    category). build: a ``BuildConfig``, its dict, or None (the builder's defaults)."""
    if build is None:
        build = BuildConfig()
    elif isinstance(build, dict):
        build = from_dict(BuildConfig, copy.deepcopy(build))
    build.validate()
    objs = load_mesh_folder(folder, units=units)
    return ObjectFolderScenes(
        objects=objs, build=build, poses=poses, views=views, folder=folder, units=units
    )
