"""The S2HGD-style build pipeline: objects → settled scenes → camera views → annotated samples.

Follows the paper's §4 recipe (BlenderProc replaced by pybullet + open3d ray casting):
for each object, ``settle.poses`` drops from 20 cm give resting poses; each pose is one
*scene*; its grasp annotation is chosen once (``s2hgrasp.data.annotate``) and the same grasp,
expressed in each camera's frame, annotates all of the scene's views (36 by default); each view
is ray cast into a depth image with per-pixel labels and sampled into a cloud (rules in
``CloudConfig``).

Units of work: one scene = one unit, written atomically to ``<out>/units/``. Units are listed
in a fixed order (object index, then pose); ``--shard K/N`` (0 ≤ K < N) takes the units whose
position is K modulo N. Every random draw is seeded from (``seed``, object id, pose, view) and
never from the shard or the run, so shards reproduce the unsharded build bit for bit, and a
killed build rerun skips the finished units and yields the same dataset. When all units exist,
the run that finds them complete merges them (``finalize_dataset``: samples, card, splits; it
is idempotent, so two shards finishing together are harmless).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from s2hgrasp.config import config_to_dict, save_config
from s2hgrasp.data.annotate import choose_grasp, grasp_closeness, hand_vertices
from s2hgrasp.data.card import DatasetCard, card_from_units, save_card
from s2hgrasp.data.config import BuildConfig, CloudConfig
from s2hgrasp.data.splits import object_split, save_split, view_split
from s2hgrasp.data.storage import (
    ObjectEntry,
    SceneUnit,
    merge_units,
    read_unit_meta,
    unit_filename,
    write_unit,
)
from s2hgrasp.geometry import MeshQuery
from s2hgrasp.io import atomic_write_text
from s2hgrasp.scenes.cameras import CameraIntrinsics, camera_rings, random_cameras
from s2hgrasp.scenes.raycast import (
    LABEL_OBJECT,
    LABEL_TABLE,
    DepthRender,
    SceneRaycaster,
    backproject,
)
from s2hgrasp.scenes.settle import RestingPose, settle_object
from s2hgrasp.sharding import Shard

__all__ = [
    "BuildResult",
    "ViewCloud",
    "build_dataset",
    "finalize_dataset",
    "render_view",
    "sample_cloud",
    "scene_camera_rig",
    "scene_resting_pose",
    "table_plane_in_camera",
    "unit_fingerprint",
]

# Seed streams: one purpose per integer, so draws never share a stream.
_STREAM_SETTLE, _STREAM_VIEW, _STREAM_FULL, _STREAM_CAMERAS = 1, 2, 3, 4


def _stable_int(text: str) -> int:
    """A 63-bit integer from a string, the same on every machine and run (unlike hash())."""
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:8], "little") >> 1


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def unit_fingerprint(config: BuildConfig) -> str:
    """Hash of the options that shape a unit's content (not paths, names, threads or splits)."""
    data = config_to_dict(config)
    for key in ("name", "out", "objects", "grasps", "raycast_threads", "splits"):
        data.pop(key)
    if data["cameras"]["distance_range"] is None:
        # the paper's rings: builds made before random cameras existed keep their fingerprint
        for key in ("distance_range", "elevation_range_deg"):
            data["cameras"].pop(key)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()[:16]


@dataclasses.dataclass(frozen=True)
class ViewCloud:
    """One view's sampled cloud (or why it was dropped).

    points: (N, 3) float32 camera frame; labels: (N,) uint8; None when dropped.
    drop_reason: "" or "too_few_object_points" / "too_few_table_points".
    object_pixels / table_pixels: pixels of each label in the depth image.
    """

    points: np.ndarray | None
    labels: np.ndarray | None
    drop_reason: str
    object_pixels: int
    table_pixels: int


def _choose_pixels(pixels: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """``count`` of ``pixels``: without replacement when enough, else all plus repeats."""
    if len(pixels) >= count:
        return rng.choice(pixels, size=count, replace=False)
    extra = rng.choice(pixels, size=count - len(pixels), replace=True)
    return np.concatenate([pixels, extra])


def sample_cloud(
    *,
    render: DepthRender,
    intrinsics: CameraIntrinsics,
    cloud: CloudConfig,
    rng: np.random.Generator,
) -> ViewCloud:
    """Apply the cloud rule of ``CloudConfig`` to one depth render (labels from the ray hits)."""
    labels = render.labels.reshape(-1)
    obj_px = np.flatnonzero(labels == LABEL_OBJECT)
    tab_px = np.flatnonzero(labels == LABEL_TABLE)
    counts = {"object_pixels": len(obj_px), "table_pixels": len(tab_px)}
    if len(obj_px) < cloud.min_object_pixels:
        return ViewCloud(points=None, labels=None, drop_reason="too_few_object_points", **counts)
    if len(tab_px) < cloud.min_table_pixels:
        return ViewCloud(points=None, labels=None, drop_reason="too_few_table_points", **counts)
    chosen = np.concatenate(
        [
            _choose_pixels(obj_px, cloud.object_points, rng),
            _choose_pixels(tab_px, cloud.table_points, rng),
        ]
    )
    chosen = chosen[rng.permutation(len(chosen))]  # order must not reveal the label
    points = backproject(depth=render.depth, intrinsics=intrinsics, pixels=chosen)
    return ViewCloud(
        points=points.astype(np.float32), labels=labels[chosen].copy(), drop_reason="", **counts
    )


@dataclasses.dataclass
class _ObjectInputs:
    """What every scene of one object shares, computed once per object."""

    grasps: np.ndarray  # (K, 61) float32, object frame
    grasp_hash: str
    vertices: np.ndarray  # (K, V, 3) hand vertices, object frame
    closeness: np.ndarray  # (K,)
    full_points: np.ndarray  # (M, 3) float32, object frame


def _object_inputs(*, obj, config: BuildConfig, hand) -> _ObjectInputs | str:
    """Grasps and shared per-object data, or the reason the object's scenes are dropped."""
    from s2hgrasp.grasps.io import grasp_path, load_grasps
    from s2hgrasp.hand import hand_model_name

    path = grasp_path(config.grasps, obj.object_id)
    if not path.is_file():
        if config.missing_grasps == "error":
            raise ValueError(
                f"no grasp file for {obj.object_id} at {path} (synthesize grasps first, "
                "or set missing_grasps=drop)"
            )
        return "missing_grasp_file"
    gs = load_grasps(path)
    if gs.object_id != obj.object_id:
        raise ValueError(f"grasp file {path} is for {gs.object_id}, not {obj.object_id}")
    if gs.hand_model != hand_model_name(config.hand):
        raise ValueError(
            f"grasp file {path} uses hand {gs.hand_model!r}, the build uses {config.hand!r}"
        )
    verts = hand_vertices(hand=hand, params=gs.hand)
    query = MeshQuery(obj.vertices, obj.faces)
    contact_ids = np.asarray(hand.contact_vertex_ids)
    close = grasp_closeness(vertices=verts, contact_ids=contact_ids, query=query)
    rng = np.random.default_rng([config.seed, _stable_int(obj.object_id), _STREAM_FULL])
    full, _ = _sample_surface(obj, config.cloud.full_points, rng)
    return _ObjectInputs(
        grasps=gs.hand,
        grasp_hash=_file_hash(path),
        vertices=verts,
        closeness=close,
        full_points=full,
    )


def _sample_surface(obj, count: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Area-uniform points on the object surface: (count, 3) float32 and their face ids."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=obj.vertices, faces=obj.faces, process=False)
    pts, face_ids = trimesh.sample.sample_surface(mesh, count, seed=rng)
    return np.asarray(pts, dtype=np.float32), np.asarray(face_ids)


def _camera_hands(*, hand_object: np.ndarray, object_pose: np.ndarray, hand) -> np.ndarray:
    """Object-frame grasps (G, 61) in each camera frame given object → camera (v, 4, 4).

    Returns (v, G, 61) float32.
    """
    from s2hgrasp.hand.params import transform_hand_params

    v, G = len(object_pose), len(hand_object)
    H = torch.as_tensor(np.tile(hand_object.astype(np.float32), (v, 1)))  # (v·G, 61)
    rot = np.repeat(object_pose[:, :3, :3], G, axis=0)
    trans = np.repeat(object_pose[:, :3, 3], G, axis=0)
    with torch.no_grad():
        out = transform_hand_params(
            H,
            rotation=torch.as_tensor(rot, dtype=torch.float32),
            translation=torch.as_tensor(trans, dtype=torch.float32),
            hand=hand,
        )
    return out.numpy().astype(np.float32).reshape(v, G, -1)


def scene_resting_pose(*, obj, pose_id: int, config: BuildConfig) -> RestingPose:
    """The resting pose of scene (obj, pose_id): the seeded drop every build of it uses."""
    rng = np.random.default_rng([config.seed, _stable_int(obj.object_id), pose_id, _STREAM_SETTLE])
    return settle_object(
        vertices=obj.vertices, faces=obj.faces, rng=rng, settings=config.settle.settings()
    )


def scene_camera_rig(
    *, world_vertices: np.ndarray, config: BuildConfig, object_id: str, pose_id: int
):
    """The cameras of scene (object_id, pose_id), aimed at the centre of the object's world
    bounding box: the paper's rings, or with ``cameras.distance_range`` the seeded random
    cameras every build of the scene uses."""
    target = 0.5 * (world_vertices.min(axis=0) + world_vertices.max(axis=0))
    cam = config.cameras
    if cam.distance_range is not None:
        rng = np.random.default_rng([config.seed, _stable_int(object_id), pose_id, _STREAM_CAMERAS])
        return random_cameras(
            target=target,
            rings=len(cam.heights),
            per_ring=cam.per_ring,
            distance_range=cam.distance_range,
            elevation_range_deg=cam.elevation_range_deg,
            rng=rng,
        )
    return camera_rings(
        target=target,
        heights=config.cameras.heights,
        per_ring=config.cameras.per_ring,
        radius=config.cameras.radius,
    )


def render_view(
    *,
    caster: SceneRaycaster,
    object_id: str,
    pose_id: int,
    view_id: int,
    extrinsic: np.ndarray,
    config: BuildConfig,
) -> ViewCloud:
    """Render camera ``view_id`` of scene (object_id, pose_id) and sample its cloud, with the
    seeded noise stream the builder uses, so any caller gets the builder's exact cloud."""
    rng = np.random.default_rng(
        [config.seed, _stable_int(object_id), pose_id, _STREAM_VIEW, view_id]
    )
    intr = config.cameras.intrinsics()
    render = caster.render(
        intrinsics=intr,
        extrinsic=extrinsic,
        depth_noise_std=config.cameras.depth_noise_std,
        rng=rng,
    )
    return sample_cloud(render=render, intrinsics=intr, cloud=config.cloud, rng=rng)


def table_plane_in_camera(extrinsics: np.ndarray) -> np.ndarray:
    """extrinsics (..., 4, 4) world -> camera -> the table plane z = 0 in each camera frame,
    (..., 4) = [n, d] with n the table's up normal and n·x + d = 0 on the table."""
    normal = extrinsics[..., :3, 2]  # R_wc @ (0, 0, 1)
    d = -np.sum(normal * extrinsics[..., :3, 3], axis=-1, keepdims=True)
    return np.concatenate([normal, d], axis=-1)


def build_scene(
    *, obj, object_index: int, pose_id: int, config: BuildConfig, inputs: _ObjectInputs | str, hand
) -> SceneUnit:
    """Settle, annotate, render and sample one scene (one object in one resting pose)."""
    pose = scene_resting_pose(obj=obj, pose_id=pose_id, config=config)
    intr = config.cameras.intrinsics()
    n_points = config.cloud.object_points + config.cloud.table_points
    unit = SceneUnit(
        object_index=object_index,
        object_id=obj.object_id,
        category=obj.category,
        category_id=int(obj.category_id),
        pose_id=pose_id,
        status="ok",
        fingerprint=unit_fingerprint(config),
        object_hash=obj.content_hash(),
        grasp_hash="",
        world_pose=pose.matrix,
        settled=bool(pose.settled),
        settle_steps=int(pose.steps),
        grasp_index=-1,
        n_grasps=0,
        n_touching_table=0,
        hand_object=np.zeros(61, dtype=np.float32),
        views_total=config.cameras.views,
        dropped_views={},
        view_ids=np.zeros(0, dtype=np.int32),
        points=np.zeros((0, n_points, 3), dtype=np.float32),
        point_labels=np.zeros((0, n_points), dtype=np.uint8),
        hand=np.zeros((0, 61), dtype=np.float32),
        table_plane=np.zeros((0, 4), dtype=np.float32),
        object_pose=np.zeros((0, 4, 4), dtype=np.float32),
        extrinsic=np.zeros((0, 4, 4), dtype=np.float32),
        K=intr.K.astype(np.float32),
        full_points=np.zeros((config.cloud.full_points, 3), dtype=np.float32),
    )
    if isinstance(inputs, str):
        unit.status = inputs
        return unit
    unit.grasp_hash = inputs.grasp_hash
    unit.full_points = inputs.full_points
    unit.n_grasps = len(inputs.grasps)
    choice = choose_grasp(
        vertices=inputs.vertices,
        closeness=inputs.closeness,
        rotation=pose.rotation,
        translation=pose.translation,
        table_clearance=config.table_clearance,
    )
    unit.n_touching_table = int(choice.touches_table.sum())
    if not choice.valid:
        unit.status = "no_valid_grasp"
        return unit
    unit.grasp_index = choice.index
    unit.hand_object = inputs.grasps[choice.index].astype(np.float32)
    # Every table-clear grasp, the chosen one first, then by closeness (stable order).
    clear = np.flatnonzero(~choice.touches_table)
    clear = clear[np.argsort(inputs.closeness[clear], kind="stable")]
    unit.valid_grasps = np.concatenate([[choice.index], clear[clear != choice.index]]).astype(
        np.int32
    )

    world_verts = obj.vertices @ pose.rotation.T + pose.translation
    rig = scene_camera_rig(
        world_vertices=world_verts, config=config, object_id=obj.object_id, pose_id=pose_id
    )
    caster = SceneRaycaster(
        object_vertices=world_verts,
        object_faces=obj.faces,
        table_size=config.table_size,
        nthreads=config.raycast_threads,
    )
    kept, clouds, dropped = [], [], {}
    for view_id, extrinsic in enumerate(rig.extrinsics):
        view = render_view(
            caster=caster,
            object_id=obj.object_id,
            pose_id=pose_id,
            view_id=view_id,
            extrinsic=extrinsic,
            config=config,
        )
        if view.drop_reason:
            dropped[view.drop_reason] = dropped.get(view.drop_reason, 0) + 1
            continue
        kept.append(view_id)
        clouds.append(view)
    unit.dropped_views = dropped
    if not kept:
        return unit
    extr = rig.extrinsics[kept]  # (v, 4, 4) world → camera
    obj_pose = extr @ pose.matrix  # (v, 4, 4) object → camera
    plane = table_plane_in_camera(extr)
    unit.view_ids = np.asarray(kept, dtype=np.int32)
    unit.points = np.stack([c.points for c in clouds])
    unit.point_labels = np.stack([c.labels for c in clouds])
    unit.hand_all = _camera_hands(
        hand_object=inputs.grasps[unit.valid_grasps], object_pose=obj_pose, hand=hand
    )
    unit.hand = unit.hand_all[:, 0].copy()
    unit.table_plane = plane.astype(np.float32)
    unit.object_pose = obj_pose.astype(np.float32)
    unit.extrinsic = extr.astype(np.float32)
    return unit


@dataclasses.dataclass
class BuildResult:
    """What one run of ``build_dataset`` did.

    units_total: scenes in the whole build; units_mine: in this shard; built / skipped: of
    this shard's units, rendered now / found already done; views_rendered: camera views cast
    now; seconds: wall time of this run; card: the dataset card when this run merged the
    dataset (all units present), else None.
    """

    out: Path
    units_total: int
    units_mine: int
    built: int
    skipped: int
    views_rendered: int
    seconds: float
    card: DatasetCard | None

    @property
    def views_per_second(self) -> float:
        return self.views_rendered / self.seconds if self.seconds > 0 else 0.0


def _check_build_dir(out: Path, config: BuildConfig, object_ids: list[str]) -> None:
    """Refuse to mix units of a different build into ``out``; record this build otherwise."""
    stamp = out / "build.json"
    record = {"fingerprint": unit_fingerprint(config), "object_ids": object_ids}
    if stamp.is_file():
        old = json.loads(stamp.read_text())
        if old.get("fingerprint") != record["fingerprint"]:
            raise ValueError(
                f"{out} holds a build with other options (fingerprint {old.get('fingerprint')}, "
                f"now {record['fingerprint']}); use a new out folder"
            )
        if old.get("object_ids") == object_ids:
            return
    atomic_write_text(stamp, json.dumps(record) + "\n")


def build_dataset(
    *,
    config: BuildConfig,
    shard: Shard | None = None,
    objects: Iterable | None = None,
    hand: torch.nn.Module | None = None,
    progress: bool = True,
    on_unit_done: Callable[[int, int], None] | None = None,
) -> BuildResult:
    """Build (or resume) this shard's scenes; merge the dataset once every scene exists.

    shard: this run's part of the units (``Shard.parse("K/N")``); None: all of them.
    objects: the ObjectMesh sequence; default ``s2hgrasp.objects.iter_objects(config.objects)``.
    hand: the hand layer the grasps use; default loaded from ``config.hand``.
    on_unit_done(object_index, pose_id) is called after each unit is written (progress hooks).
    """
    config.validate()
    shard = shard or Shard()
    k, n = shard.index, shard.count
    start = time.perf_counter()
    if objects is None:
        from s2hgrasp.objects import iter_objects

        objects = iter_objects(config.objects)
    objs = list(objects)
    if not objs:
        raise ValueError(f"object spec {config.objects!r} gives no objects")
    ids = [o.object_id for o in objs]
    if len(set(ids)) != len(ids):
        dup = next(i for i in ids if ids.count(i) > 1)
        raise ValueError(f"object id {dup!r} occurs twice in {config.objects!r}")
    out = Path(config.out)
    (out / "units").mkdir(parents=True, exist_ok=True)
    _check_build_dir(out, config, ids)
    save_config(config, out / "build_config.yaml")

    units = [(i, p) for i in range(len(objs)) for p in range(config.settle.poses)]
    mine = [u for pos, u in enumerate(units) if pos % n == k]
    hashes: dict[int, str] = {}
    todo = []
    for i, p in mine:
        path = out / "units" / unit_filename(object_index=i, object_id=ids[i], pose_id=p)
        if path.is_file():
            meta = read_unit_meta(path)
            h = hashes.setdefault(i, objs[i].content_hash())
            same = meta["fingerprint"] == unit_fingerprint(config) and meta["object_hash"] == h
            if same and meta["grasp_hash"] == _grasp_hash_or_empty(config, ids[i]):
                continue  # done by an earlier run or another shard, from the same inputs
        todo.append((i, p, path))

    if todo and hand is None:
        from s2hgrasp.hand import load_hand

        hand = load_hand(config.hand)
    views = 0
    inputs_cache: dict[int, _ObjectInputs | str] = {}
    bar = tqdm(todo, desc=f"scenes {k}/{n}", unit="scene", disable=not progress)
    for i, p, path in bar:
        if i not in inputs_cache:
            inputs_cache.clear()  # units are ordered by object: keep one object's data at a time
            inputs_cache[i] = _object_inputs(obj=objs[i], config=config, hand=hand)
        unit = build_scene(
            obj=objs[i], object_index=i, pose_id=p, config=config, inputs=inputs_cache[i], hand=hand
        )
        write_unit(path, unit)
        if unit.status == "ok" and unit.grasp_index >= 0:
            views += unit.views_total
        bar.set_postfix(views=views)
        if on_unit_done is not None:
            on_unit_done(i, p)
    seconds = time.perf_counter() - start

    paths = [
        out / "units" / unit_filename(object_index=i, object_id=ids[i], pose_id=p) for i, p in units
    ]
    card = None
    if all(p.is_file() for p in paths):
        card = finalize_dataset(config=config, objects=objs, unit_paths=paths)
    return BuildResult(
        out=out,
        units_total=len(units),
        units_mine=len(mine),
        built=len(todo),
        skipped=len(mine) - len(todo),
        views_rendered=views,
        seconds=seconds,
        card=card,
    )


def _grasp_hash_or_empty(config: BuildConfig, object_id: str) -> str:
    from s2hgrasp.grasps.io import grasp_path

    path = grasp_path(config.grasps, object_id)
    return _file_hash(path) if path.is_file() else ""


def finalize_dataset(
    *, config: BuildConfig, objects: Sequence, unit_paths: Sequence[Path]
) -> DatasetCard:
    """Merge the units into the dataset, write the card and both split files (idempotent)."""
    out = Path(config.out)
    entries = [
        ObjectEntry(object_id=o.object_id, category=o.category, category_id=int(o.category_id))
        for o in objects
    ]
    metas = [read_unit_meta(p) for p in unit_paths]
    index = merge_units(
        root=out,
        unit_paths=unit_paths,
        objects=entries,
        n_points=config.cloud.object_points + config.cloud.table_points,
        n_full_points=config.cloud.full_points,
        extra={"name": config.name, "config": config_to_dict(config)},
    )
    object_index = np.load(out / "samples" / "object_index.npy")
    pose_id = np.load(out / "samples" / "pose_id.npy")
    splits = [
        view_split(
            object_index=object_index,
            pose_id=pose_id,
            objects=entries,
            seed=config.splits.seed,
            test_fraction=config.splits.view_test_fraction,
        ),
        object_split(
            object_index=object_index,
            objects=entries,
            seed=config.splits.seed,
            test_fraction=config.splits.object_test_fraction,
        ),
    ]
    for s in splits:
        save_split(out / "splits" / f"{s.name}.json", s)
    card = card_from_units(
        config=config, objects=entries, unit_metas=metas, index=index, splits=splits
    )
    save_card(out / "card.json", card)
    return card
