"""Score grasps against object meshes with the full metric protocol (GraspTTA + exact).

``score_grasp`` scores one hand mesh against one object; ``score_grasps`` scores many, in
worker processes, grouping the grasps by object so that the per-object work is done once per
worker: the object's ``MeshQuery``, its GraspTTA voxel points, its manifold3d solid, its
centre of mass and its V-HACD convex decomposition (the last also cached on disk).
``summarize`` turns a list of results into the mean / std numbers of a results table.

Frames: everything is scored in the object's own frame, where its caches live. Hand
vertices, gravity and the table plane are given in one frame; if that is not the object's,
pass ``object_pose`` (4×4, object → that frame) and they are mapped into the object frame.
All metrics except the GraspTTA voxel count are invariant to that rigid change; the voxel
count depends on where the 0.5 cm grid lies, and s2hgrasp anchors it in the object frame.

Gravity: by default −9.8 m/s² along the table normal when a plane is given, else along −z.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import os
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

import numpy as np
import trimesh
from tqdm import tqdm

from s2hgrasp.geometry import MeshQuery
from s2hgrasp.metrics.contact import fingers_in_contact, in_contact
from s2hgrasp.metrics.penetration import M_TO_CM, penetration_depth_cm, table_penetration_cm
from s2hgrasp.metrics.simulation import (
    Simulator,
    cache_dir,
    convex_decomposition,
    mesh_content_hash,
)
from s2hgrasp.metrics.volume import (
    intersection_volume_cm3,
    object_voxel_points,
    to_manifold,
    voxel_penetration_volume_cm3,
)

METRIC_NAMES = (
    "penetration_depth",
    "penetration_volume",
    "intersection_volume",
    "displacement",
    "contact",
    "table_penetration",
)
GRAVITY_M_S2 = 9.8


class MeshLike(Protocol):
    """Anything with a watertight triangle mesh: ``ObjectMesh``, ``trimesh.Trimesh``."""

    vertices: np.ndarray  # (V, 3) float, metres
    faces: np.ndarray  # (F, 3) int


@dataclasses.dataclass(frozen=True)
class GraspMetrics:
    """One grasp's scores; ``None`` for a metric not requested (or no plane / finger labels)."""

    penetration_depth_cm: float | None
    penetration_volume_cm3: float | None
    intersection_volume_cm3: float | None
    displacement_cm: float | None
    contact: bool | None
    table_penetration_cm: float | None
    fingers_in_contact: int | None

    def to_dict(self) -> dict[str, float | bool | int | None]:
        return dataclasses.asdict(self)


class PreparedObject:
    """Per-object cache. Built lazily: only what the requested metrics need is computed.

    vertices: (V, 3) float64, object frame metres; faces: (F, 3) int64.
    """

    def __init__(self, *, vertices: np.ndarray, faces: np.ndarray, nthreads: int = 0) -> None:
        self.vertices = np.ascontiguousarray(vertices, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        self.key = mesh_content_hash(self.vertices, self.faces)
        self.query = MeshQuery(self.vertices, self.faces, nthreads=nthreads)
        self._voxel_points: np.ndarray | None = None
        self._manifold = None
        self._pieces: Path | None = None
        self._com: np.ndarray | None = None

    @property
    def voxel_points(self) -> np.ndarray:
        if self._voxel_points is None:
            self._voxel_points = object_voxel_points(vertices=self.vertices, faces=self.faces)
        return self._voxel_points

    @property
    def manifold(self):
        if self._manifold is None:
            self._manifold = to_manifold(vertices=self.vertices, faces=self.faces)
        return self._manifold

    @property
    def pieces_obj(self) -> Path:
        if self._pieces is None or not self._pieces.exists():  # the cache may be cleared
            self._pieces = convex_decomposition(vertices=self.vertices, faces=self.faces)
        return self._pieces

    @property
    def center_of_mass(self) -> np.ndarray:
        if self._com is None:
            mesh = trimesh.Trimesh(vertices=self.vertices, faces=self.faces, process=False)
            self._com = np.asarray(mesh.center_mass, dtype=np.float64)
        return self._com


class Scorer:
    """Scores grasps; keeps an LRU of ``PreparedObject`` and one pybullet client."""

    def __init__(self, *, nthreads: int = 0, max_objects: int = 32) -> None:
        self.nthreads = nthreads
        self.max_objects = max_objects
        self._objects: OrderedDict[str, PreparedObject] = OrderedDict()
        self._simulator: Simulator | None = None

    def prepare(self, obj: MeshLike) -> PreparedObject:
        vertices, faces = _mesh_arrays(obj, what="object")
        key = mesh_content_hash(vertices, faces)
        if key in self._objects:
            self._objects.move_to_end(key)
            return self._objects[key]
        prepared = PreparedObject(vertices=vertices, faces=faces, nthreads=self.nthreads)
        self._objects[key] = prepared
        while len(self._objects) > self.max_objects:
            self._objects.popitem(last=False)
        return prepared

    @property
    def simulator(self) -> Simulator:
        if self._simulator is None:
            self._simulator = Simulator()
        return self._simulator

    def score(
        self,
        *,
        hand_vertices: np.ndarray,
        hand_faces: np.ndarray,
        obj: PreparedObject,
        gravity: np.ndarray,
        plane: np.ndarray | None,
        vertex_finger: np.ndarray | None,
        metrics: frozenset[str],
    ) -> GraspMetrics:
        """All arrays in the object frame (see ``score_grasp`` for shapes)."""
        need_sd = bool(metrics & {"penetration_depth", "contact"})
        sd = obj.query.signed_distance(hand_vertices) if need_sd else None
        pen_vol = inter_vol = disp = None
        if "penetration_volume" in metrics:
            hand_query = MeshQuery(hand_vertices, hand_faces, nthreads=self.nthreads)
            pen_vol = voxel_penetration_volume_cm3(
                voxel_points=obj.voxel_points, hand_query=hand_query
            )
        if "intersection_volume" in metrics:
            hand_solid = to_manifold(vertices=hand_vertices, faces=hand_faces)
            inter_vol = intersection_volume_cm3(hand=hand_solid, obj=obj.manifold)
        if "displacement" in metrics:
            disp_m = self.simulator.displacement(
                hand_vertices=hand_vertices,
                hand_faces=hand_faces,
                pieces_obj=obj.pieces_obj,
                center_of_mass=obj.center_of_mass,
                gravity=gravity,
            )
            disp = disp_m * M_TO_CM
        contact = fingers = None
        if "contact" in metrics:
            contact = in_contact(signed_distance=sd)
            if vertex_finger is not None:
                fingers = fingers_in_contact(signed_distance=sd, vertex_finger=vertex_finger)
        table = None
        if "table_penetration" in metrics and plane is not None:
            table = table_penetration_cm(points=hand_vertices, plane=plane)
        return GraspMetrics(
            penetration_depth_cm=(
                penetration_depth_cm(signed_distance=sd) if "penetration_depth" in metrics else None
            ),
            penetration_volume_cm3=pen_vol,
            intersection_volume_cm3=inter_vol,
            displacement_cm=disp,
            contact=contact,
            table_penetration_cm=table,
            fingers_in_contact=fingers,
        )


def _mesh_arrays(mesh: MeshLike, *, what: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        faces = np.asarray(mesh.faces, dtype=np.int64)
    except AttributeError as exc:
        raise TypeError(
            f"{what} must have .vertices and .faces, got {type(mesh).__name__}"
        ) from exc
    if vertices.ndim != 2 or vertices.shape[1] != 3 or len(vertices) == 0:
        raise ValueError(f"{what} vertices must have shape (V>0, 3), got {vertices.shape}")
    if faces.ndim != 2 or faces.shape[1] != 3 or len(faces) == 0:
        raise ValueError(f"{what} faces must have shape (F>0, 3), got {faces.shape}")
    return vertices, faces


def _metric_set(metrics: Sequence[str] | str) -> frozenset[str]:
    names = (metrics,) if isinstance(metrics, str) else tuple(metrics)
    if "all" in names:
        return frozenset(METRIC_NAMES)
    unknown = sorted(set(names) - set(METRIC_NAMES))
    if unknown:
        raise ValueError(f"unknown metrics {unknown}; choose from {list(METRIC_NAMES)} or 'all'")
    if not names:
        raise ValueError("metrics must name at least one metric")
    return frozenset(names)


@dataclasses.dataclass(frozen=True)
class _GraspInput:
    """One grasp mapped into its object's frame."""

    hand_vertices: np.ndarray  # (V, 3)
    gravity: np.ndarray  # (3,)
    plane: np.ndarray | None  # (4,)


def _to_object_frame(
    *,
    hand_vertices: np.ndarray,
    gravity: np.ndarray | Sequence[float] | None,
    plane: np.ndarray | Sequence[float] | None,
    object_pose: np.ndarray | None,
) -> _GraspInput:
    hv = np.asarray(hand_vertices, dtype=np.float64)
    if hv.ndim != 2 or hv.shape[1] != 3 or len(hv) == 0:
        raise ValueError(f"hand_vertices must have shape (V>0, 3), got {hv.shape}")
    if not np.all(np.isfinite(hv)):
        raise ValueError("hand_vertices contain NaN or infinite values")
    pl = None
    if plane is not None:
        pl = np.asarray(plane, dtype=np.float64).reshape(-1)
        if pl.shape != (4,) or not np.all(np.isfinite(pl)) or np.linalg.norm(pl[:3]) < 1e-12:
            raise ValueError(f"plane must be 4 finite numbers with a non-zero normal, got {plane}")
        pl = pl / np.linalg.norm(pl[:3])
    if gravity is None:
        g = -GRAVITY_M_S2 * (pl[:3] if pl is not None else np.array([0.0, 0.0, 1.0]))
    else:
        g = np.asarray(gravity, dtype=np.float64).reshape(-1)
        if g.shape != (3,) or not np.all(np.isfinite(g)):
            raise ValueError(f"gravity must be 3 finite numbers (m/s²), got {gravity}")
    if object_pose is not None:
        pose = np.asarray(object_pose, dtype=np.float64)
        if pose.shape != (4, 4):
            raise ValueError(f"object_pose must be a 4x4 matrix, got shape {pose.shape}")
        rot, t = pose[:3, :3], pose[:3, 3]
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-4):  # float32 poses
            raise ValueError("object_pose rotation must be orthonormal (a rigid transform)")
        hv = (hv - t) @ rot  # x_obj = Rᵀ (x − t)
        g = g @ rot
        if pl is not None:
            pl = np.concatenate([pl[:3] @ rot, [pl[3] + pl[:3] @ t]])
    return _GraspInput(hand_vertices=hv, gravity=g, plane=pl)


_DEFAULT_SCORER: Scorer | None = None


def _default_scorer() -> Scorer:
    global _DEFAULT_SCORER
    if _DEFAULT_SCORER is None:
        _DEFAULT_SCORER = Scorer()
    return _DEFAULT_SCORER


def score_grasp(
    *,
    hand_vertices: np.ndarray,
    hand_faces: np.ndarray,
    obj: MeshLike,
    gravity: Sequence[float] | np.ndarray | None = None,
    plane: Sequence[float] | np.ndarray | None = None,
    vertex_finger: np.ndarray | None = None,
    object_pose: np.ndarray | None = None,
    metrics: Sequence[str] | str = ("all",),
) -> GraspMetrics:
    """Score one grasp with the GraspTTA-style metric protocol.

    hand_vertices: (V, 3) float, metres, the posed hand; hand_faces: (F, 3) int, the hand
    model's closed (watertight) faces. obj: ``ObjectMesh``, ``trimesh.Trimesh`` or anything
    with watertight ``.vertices`` / ``.faces`` (metres). gravity: (3,) m/s², default
    −9.8 × plane normal, or (0, 0, −9.8) without a plane. plane: (4,) [a, b, c, d] of the
    table, normal up, or None. vertex_finger: (V,) int, finger 0..4 per vertex, −1 others,
    for ``fingers_in_contact``. object_pose: (4, 4), object frame → the frame of the other
    inputs; None when they are already in the object frame. metrics: names from
    ``METRIC_NAMES`` or "all".
    The per-object cache of this process is reused across calls with the same object.
    """
    wanted = _metric_set(metrics)
    scorer = _default_scorer()
    prepared = scorer.prepare(obj)
    hf = _check_faces(hand_faces, num_vertices=len(np.asarray(hand_vertices)))
    g = _to_object_frame(
        hand_vertices=hand_vertices, gravity=gravity, plane=plane, object_pose=object_pose
    )
    vf = _check_vertex_finger(vertex_finger, num_vertices=len(g.hand_vertices))
    return scorer.score(
        hand_vertices=g.hand_vertices,
        hand_faces=hf,
        obj=prepared,
        gravity=g.gravity,
        plane=g.plane,
        vertex_finger=vf,
        metrics=wanted,
    )


def _check_faces(faces: np.ndarray, *, num_vertices: int) -> np.ndarray:
    f = np.asarray(faces, dtype=np.int64)
    if f.ndim != 2 or f.shape[1] != 3 or len(f) == 0:
        raise ValueError(f"hand_faces must have shape (F>0, 3), got {f.shape}")
    if f.min() < 0 or f.max() >= num_vertices:
        raise ValueError(f"hand_faces index outside 0..{num_vertices - 1}")
    return f


def _check_vertex_finger(labels: np.ndarray | None, *, num_vertices: int) -> np.ndarray | None:
    if labels is None:
        return None
    lab = np.asarray(labels, dtype=np.int64)
    if lab.shape != (num_vertices,):
        raise ValueError(f"vertex_finger must have shape ({num_vertices},), got {lab.shape}")
    if lab.min() < -1 or lab.max() > 4:
        raise ValueError("vertex_finger labels must be 0..4 for fingers or -1")
    return lab


# ----------------------------------------------------------------------------- batches

_WORKER_SCORER: Scorer | None = None


def _init_worker(nthreads: int, cache_root: str) -> None:
    global _WORKER_SCORER
    # the forkserver's environment dates from its start; use the caller's cache now
    os.environ["S2HGRASP_CACHE"] = cache_root
    _WORKER_SCORER = Scorer(nthreads=nthreads)


@dataclasses.dataclass(frozen=True)
class _Chunk:
    """Grasps of one object sent to a worker together."""

    indices: list[int]
    vertices: np.ndarray  # object (V, 3)
    faces: np.ndarray  # object (F, 3)
    grasps: list[_GraspInput]
    vertex_finger: np.ndarray | None
    hand_faces: np.ndarray
    metrics: frozenset[str]


def _score_chunk(chunk: _Chunk, scorer: Scorer | None = None) -> list[tuple[int, GraspMetrics]]:
    scorer = scorer if scorer is not None else _WORKER_SCORER
    assert scorer is not None, "worker not initialised"

    class _Mesh:
        vertices = chunk.vertices
        faces = chunk.faces

    prepared = scorer.prepare(_Mesh)
    return [
        (
            i,
            scorer.score(
                hand_vertices=g.hand_vertices,
                hand_faces=chunk.hand_faces,
                obj=prepared,
                gravity=g.gravity,
                plane=g.plane,
                vertex_finger=chunk.vertex_finger,
                metrics=chunk.metrics,
            ),
        )
        for i, g in zip(chunk.indices, chunk.grasps, strict=True)
    ]


def _pool_context() -> mp.context.BaseContext:
    """forkserver: workers fork from a clean server that has imported this module once, so
    a pool starts in milliseconds after the first (open3d takes seconds to import), and no
    worker inherits the Embree/TBB threads of a parent that already ran queries (plain fork
    could deadlock on them)."""
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(["s2hgrasp.metrics.scorer"])
    return ctx


def _per_grasp(value: np.ndarray | Sequence[float] | None, *, count: int, width: int, name: str):
    """None, one (width,) value for all grasps, or (count, width) -> list of per-grasp values."""
    if value is None:
        return [None] * count
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape == (width,):
        return [arr] * count
    if arr.shape == (count, width):
        return list(arr)
    raise ValueError(f"{name} must have shape ({width},) or ({count}, {width}), got {arr.shape}")


def score_grasps(
    *,
    hand_vertices: np.ndarray,
    hand_faces: np.ndarray,
    objects: Sequence[MeshLike],
    gravity: np.ndarray | Sequence[float] | None = None,
    plane: np.ndarray | Sequence[float] | None = None,
    vertex_finger: np.ndarray | None = None,
    object_poses: np.ndarray | None = None,
    metrics: Sequence[str] | str = ("all",),
    workers: int = 2,
    chunk_size: int = 16,
    progress: bool = True,
    scorer: Scorer | None = None,
) -> list[GraspMetrics]:
    """Score G grasps; results in input order.

    hand_vertices: (G, V, 3) float, metres; hand_faces: (F, 3) int, shared by all grasps.
    objects: G meshes, one per grasp; grasps on the same mesh (equal content) share its cache.
    gravity: (3,) or (G, 3); plane: (4,) or (G, 4) or None; object_poses: (G, 4, 4) or None;
    vertex_finger: (V,) int or None. Same meaning as in ``score_grasp``.
    workers: processes (0 or 1 = in this process). Grasps are grouped by object and sent in
    chunks of at most ``chunk_size``; a tqdm bar on stderr counts grasps when ``progress``.
    scorer: the in-process ``Scorer`` (and its caches) to use when workers <= 1; default the
    module's own, shared with ``score_grasp``.
    """
    wanted = _metric_set(metrics)
    hv = np.asarray(hand_vertices, dtype=np.float64)
    if hv.ndim != 3 or hv.shape[2] != 3:
        raise ValueError(f"hand_vertices must have shape (G, V, 3), got {hv.shape}")
    count = len(hv)
    if len(objects) != count:
        raise ValueError(f"objects has {len(objects)} entries for {count} grasps")
    hf = _check_faces(hand_faces, num_vertices=hv.shape[1])
    vf = _check_vertex_finger(vertex_finger, num_vertices=hv.shape[1])
    gravities = _per_grasp(gravity, count=count, width=3, name="gravity")
    planes = _per_grasp(plane, count=count, width=4, name="plane")
    if object_poses is None:
        poses = [None] * count
    else:
        poses = np.asarray(object_poses, dtype=np.float64)
        if poses.shape != (count, 4, 4):
            raise ValueError(f"object_poses must have shape ({count}, 4, 4), got {poses.shape}")
    inputs = [
        _to_object_frame(
            hand_vertices=hv[i], gravity=gravities[i], plane=planes[i], object_pose=poses[i]
        )
        for i in range(count)
    ]

    groups: dict[str, list[int]] = {}
    meshes: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for i, obj in enumerate(objects):
        v, f = _mesh_arrays(obj, what=f"objects[{i}]")
        key = mesh_content_hash(v, f)
        groups.setdefault(key, []).append(i)
        meshes.setdefault(key, (v, f))
    chunks = []
    for key, idx in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        for start in range(0, len(idx), chunk_size):
            part = idx[start : start + chunk_size]
            chunks.append(
                _Chunk(
                    indices=part,
                    vertices=meshes[key][0],
                    faces=meshes[key][1],
                    grasps=[inputs[i] for i in part],
                    vertex_finger=vf,
                    hand_faces=hf,
                    metrics=wanted,
                )
            )

    results: list[GraspMetrics | None] = [None] * count
    with tqdm(total=count, disable=not progress, desc="scoring grasps", unit="grasp") as bar:
        if workers <= 1:
            scorer = scorer if scorer is not None else _default_scorer()
            for chunk in chunks:
                for i, m in _score_chunk(chunk, scorer):
                    results[i] = m
                bar.update(len(chunk.indices))
        else:
            with _pool_context().Pool(
                processes=workers, initializer=_init_worker, initargs=(1, str(cache_dir()))
            ) as pool:
                for done in pool.imap_unordered(_score_chunk, chunks):
                    for i, m in done:
                        results[i] = m
                    bar.update(len(done))
    return results  # type: ignore[return-value]


# ----------------------------------------------------------------------------- summaries


def summarize(metrics: Sequence[GraspMetrics]) -> dict[str, float]:
    """Mean and std (population) of each metric over the grasps that have it, the contact
    ratio in percent and the number of grasps: a flat dict of floats, ready for a table."""
    out: dict[str, float] = {"num_grasps": float(len(metrics))}
    for field in dataclasses.fields(GraspMetrics):
        values = [getattr(m, field.name) for m in metrics]
        values = [v for v in values if v is not None]
        if field.name == "contact":
            out["contact_ratio_percent"] = 100.0 * float(np.mean(values)) if values else math.nan
            continue
        arr = np.asarray(values, dtype=np.float64)
        out[f"{field.name}_mean"] = float(arr.mean()) if arr.size else math.nan
        out[f"{field.name}_std"] = float(arr.std()) if arr.size else math.nan
    return out


# ----------------------------------------------------------------------------- files

OBJECT_MAX_DIAGONAL_M = 1.0
"""A hand-held object's bounding-box diagonal is under 1 m (the library's largest: ~0.4 m)."""

HAND_MAX_DIAGONAL_M = 0.5
"""A hand's bounding-box diagonal is under 0.5 m (MANO's, fingers spread: ~0.25 m)."""


def check_metres(*, vertices: np.ndarray, max_diagonal_m: float, what: str = "mesh") -> None:
    """ValueError when a mesh is too large to be in metres: its bounding-box diagonal d (in
    file units) exceeds ``max_diagonal_m``. The message names the likely unit: millimetres
    when d >= 100 (a 10 cm-to-1 m object or hand in mm), centimetres below that.

    vertices: (V, 3) float, the mesh as read from its file.
    """
    v = np.asarray(vertices, dtype=np.float64)
    diagonal = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    if diagonal <= max_diagonal_m:
        return
    unit, symbol = ("millimetres", "mm") if diagonal >= 100.0 else ("centimetres", "cm")
    d = np.format_float_positional(diagonal, precision=3, fractional=False, trim="-")
    raise ValueError(
        f"{what} looks like {unit} (bounding-box diagonal {d} {symbol}; read as metres it"
        f" would be {d} m, over the {max_diagonal_m:g} m limit): convert to metres"
    )


def load_watertight_mesh(path: str | Path, *, what: str = "mesh") -> trimesh.Trimesh:
    """Read a triangle mesh file and make sure it is watertight (repairing small holes and
    winding with trimesh); ValueError with a one-line reason otherwise."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{what} file not found: {path}")
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise ValueError(f"cannot read {what} {path}: {exc}") from exc
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"{what} {path} has no triangles")
    if not np.all(np.isfinite(mesh.vertices)):
        raise ValueError(f"{what} {path} has NaN or infinite vertices")
    if not mesh.is_watertight:
        mesh.merge_vertices()
        trimesh.repair.fill_holes(mesh)
    if not mesh.is_watertight:
        raise ValueError(f"{what} {path} is not watertight and trimesh cannot repair it")
    trimesh.repair.fix_normals(mesh)
    return mesh
