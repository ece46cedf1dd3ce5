"""On-disk format of an S2HGD-style dataset: scene units while building, memory-mapped arrays after.

While building, each scene (one object in one resting pose, all its camera views) is one
*unit file* ``units/<object index>_<object id>_p<pose>.npz``, written atomically; a unit file
that exists is complete, which is what makes builds resumable and shardable.

The merge step concatenates units in their fixed order (object index, pose, view) into one
``.npy`` file per sample field under ``samples/`` (docs/design.md, "A dataset sample"):

| file | shape | dtype |
|---|---|---|
| points | (S, N, 3) | float32, camera frame |
| point_labels | (S, N) | uint8, 1 object / 0 table |
| hand | (S, 61) | float32, camera frame |
| table_plane | (S, 4) | float32, camera frame, normal up |
| object_pose | (S, 4, 4) | float32, object → camera |
| extrinsic | (S, 4, 4) | float32, world → camera |
| K | (S, 3, 3) | float32 |
| category | (S,) | int64 |
| object_index, pose_id, view_id, grasp_index | (S,) | int32 |

Every grasp of a scene that clears the table, not only the chosen one, is kept too (ragged,
camera frame): ``hand_all.npy`` (G, 61) float32 and ``hand_all_offsets.npy`` (S + 1,) int64 —
sample i's grasps are rows ``offsets[i]:offsets[i + 1]``, the chosen (closest) grasp first.

And the complete-object surface points once per object, in the object frame,
``objects/object_points_full.npy`` (O, M, 3) float32 — a sample's completion target is
``object_pose`` applied to its object's row, which saves storing M points per view.
``index.json`` names the objects (``object_index`` rows) and the sizes; it is written last, so
a folder with an ``index.json`` is a complete dataset. ``.npy`` files open with
``np.load(mmap_mode="r")`` and give random access without reading the whole file.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from s2hgrasp.io import atomic_path, atomic_write_text

__all__ = [
    "FORMAT",
    "ObjectEntry",
    "SAMPLE_FIELDS",
    "SceneUnit",
    "StoredDataset",
    "merge_units",
    "open_dataset",
    "read_unit",
    "unit_filename",
    "write_arrays",
    "write_unit",
]

FORMAT = "s2hgrasp-s2hgd-v1"

# name -> (dtype, per-sample shape given N points); the per-view arrays of a unit share them.
SAMPLE_FIELDS: dict[str, tuple[type, tuple[str | int, ...]]] = {
    "points": (np.float32, ("N", 3)),
    "point_labels": (np.uint8, ("N",)),
    "hand": (np.float32, (61,)),
    "table_plane": (np.float32, (4,)),
    "object_pose": (np.float32, (4, 4)),
    "extrinsic": (np.float32, (4, 4)),
    "K": (np.float32, (3, 3)),
    "category": (np.int64, ()),
    "object_index": (np.int32, ()),
    "pose_id": (np.int32, ()),
    "view_id": (np.int32, ()),
    "grasp_index": (np.int32, ()),
}


@dataclasses.dataclass
class SceneUnit:
    """One scene: an object in one resting pose and its kept views (v of them).

    status: "ok", or why the scene was dropped ("no_valid_grasp", "missing_grasp_file").
    world_pose: (4, 4) object → world. hand_object: (61,) the chosen grasp, object frame.
    view_ids: (v,) kept camera indices; points (v, N, 3); point_labels (v, N); hand (v, 61);
    table_plane (v, 4); object_pose (v, 4, 4); extrinsic (v, 4, 4); K (3, 3).
    full_points: (M, 3) float32 object-frame surface points of the complete object.
    dropped_views: reason -> number of camera views dropped. n_grasps / n_touching_table:
    grasps in the file and how many of them touch the table in this pose.
    valid_grasps: (G,) int32 indices (into the grasp file) of every grasp that clears the table,
    the chosen one first, then by closeness; hand_all: (v, G, 61) those grasps per view, camera
    frame. Units written before these existed read back with G = 1 (the chosen grasp).
    fingerprint: hash of the build options that shape a unit (resume refuses a mismatch);
    object_hash / grasp_hash: hashes of the inputs (a changed input rebuilds the unit).
    """

    object_index: int
    object_id: str
    category: str
    category_id: int
    pose_id: int
    status: str
    fingerprint: str
    object_hash: str
    grasp_hash: str
    world_pose: np.ndarray
    settled: bool
    settle_steps: int
    grasp_index: int
    n_grasps: int
    n_touching_table: int
    hand_object: np.ndarray
    views_total: int
    dropped_views: dict[str, int]
    view_ids: np.ndarray
    points: np.ndarray
    point_labels: np.ndarray
    hand: np.ndarray
    table_plane: np.ndarray
    object_pose: np.ndarray
    extrinsic: np.ndarray
    K: np.ndarray  # noqa: N815 - the standard symbol
    full_points: np.ndarray
    valid_grasps: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros(0, dtype=np.int32)
    )
    hand_all: np.ndarray = dataclasses.field(
        default_factory=lambda: np.zeros((0, 0, 61), dtype=np.float32)
    )

    @property
    def n_views(self) -> int:
        return len(self.view_ids)


_UNIT_SCALARS = (
    "object_index",
    "object_id",
    "category",
    "category_id",
    "pose_id",
    "status",
    "fingerprint",
    "object_hash",
    "grasp_hash",
    "settled",
    "settle_steps",
    "grasp_index",
    "n_grasps",
    "n_touching_table",
    "views_total",
)
_UNIT_ARRAYS = (
    "world_pose",
    "hand_object",
    "view_ids",
    "points",
    "point_labels",
    "hand",
    "table_plane",
    "object_pose",
    "extrinsic",
    "K",
    "full_points",
)
# Arrays added later: a unit file without them reads back with the chosen grasp alone.
_UNIT_OPTIONAL = ("valid_grasps", "hand_all")


def unit_filename(*, object_index: int, object_id: str, pose_id: int) -> str:
    """File name of a unit; folder-style object ids ("mug/a") are flattened ("mug__a")."""
    safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in object_id.replace("/", "__"))
    return f"{object_index:05d}_{safe}_p{pose_id:02d}.npz"


def write_unit(path: str | Path, unit: SceneUnit) -> None:
    """Write ``unit`` atomically (a reader never sees a half-written unit)."""
    meta = {name: getattr(unit, name) for name in _UNIT_SCALARS}
    meta["dropped_views"] = dict(unit.dropped_views)
    arrays = {name: np.asarray(getattr(unit, name)) for name in _UNIT_ARRAYS + _UNIT_OPTIONAL}
    with atomic_path(path) as tmp:
        np.savez(tmp, meta=np.array(json.dumps(meta)), **arrays)


def read_unit(path: str | Path) -> SceneUnit:
    """Read a unit file; an unreadable one is a one-line ``ValueError``."""
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(str(data["meta"]))
            arrays = {name: data[name] for name in _UNIT_ARRAYS}
            optional = {name: data[name] for name in _UNIT_OPTIONAL if name in data.files}
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"unit file {path} is unreadable: {exc}") from None
    if len(optional) != len(_UNIT_OPTIONAL):
        optional = {
            "valid_grasps": np.asarray(
                [meta["grasp_index"]] if meta["grasp_index"] >= 0 else [], dtype=np.int32
            ),
            "hand_all": arrays["hand"][:, None].astype(np.float32),
        }
    return SceneUnit(**meta, **arrays, **optional)


def read_unit_meta(path: str | Path) -> dict:
    """Only the small metadata of a unit (fast; used to check what is already built)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data["meta"]))
    except (OSError, ValueError, KeyError) as exc:
        raise ValueError(f"unit file {path} is unreadable: {exc}") from None


@dataclasses.dataclass(frozen=True)
class ObjectEntry:
    """One object of the dataset's object table (row ``object_index``)."""

    object_id: str
    category: str
    category_id: int


def merge_units(
    *,
    root: str | Path,
    unit_paths: Sequence[Path],
    objects: Sequence[ObjectEntry],
    n_points: int,
    n_full_points: int,
    extra: dict | None = None,
) -> dict:
    """Concatenate unit files (in the given order) into the memory-mappable dataset at ``root``.

    Streams unit by unit into pre-sized files, so memory stays at one unit. Every file is
    written atomically and ``index.json`` last; running it again gives identical files.
    Returns the index dict.
    """
    root = Path(root)
    counts = []
    for p in unit_paths:
        meta = read_unit_meta(p)
        counts.append(0)
        if meta["status"] == "ok":
            with np.load(p, allow_pickle=False) as data:
                counts[-1] = len(data["view_ids"])
    total = int(sum(counts))
    sizes = {"N": n_points}
    (root / "samples").mkdir(parents=True, exist_ok=True)
    (root / "objects").mkdir(parents=True, exist_ok=True)

    full = np.zeros((len(objects), n_full_points, 3), dtype=np.float32)
    have_full = np.zeros(len(objects), dtype=bool)
    hand_all: list[np.ndarray] = []  # per kept view: (G, 61), small enough to hold
    offsets = [0]
    with _FieldWriters(root / "samples", total, sizes) as out:
        offset = 0
        for p, n in zip(unit_paths, counts, strict=True):
            unit = read_unit(p)
            if not have_full[unit.object_index]:
                full[unit.object_index] = unit.full_points
                have_full[unit.object_index] = True
            if n == 0:
                continue
            sl = slice(offset, offset + n)
            for name in (
                "points",
                "point_labels",
                "hand",
                "table_plane",
                "object_pose",
                "extrinsic",
            ):
                out[name][sl] = getattr(unit, name)
            out["K"][sl] = unit.K
            out["category"][sl] = unit.category_id
            out["object_index"][sl] = unit.object_index
            out["pose_id"][sl] = unit.pose_id
            out["view_id"][sl] = unit.view_ids
            out["grasp_index"][sl] = unit.grasp_index
            for view_hands in unit.hand_all:
                hand_all.append(view_hands)
                offsets.append(offsets[-1] + len(view_hands))
            offset += n
    with atomic_path(root / "objects" / "object_points_full.npy") as tmp:
        np.save(tmp, full)
    all_rows = np.concatenate(hand_all) if hand_all else np.zeros((0, 61), np.float32)
    with atomic_path(root / "samples" / "hand_all.npy") as tmp:
        np.save(tmp, all_rows.astype(np.float32))
    with atomic_path(root / "samples" / "hand_all_offsets.npy") as tmp:
        np.save(tmp, np.asarray(offsets, dtype=np.int64))
    index = {
        "format": FORMAT,
        "n_samples": total,
        "n_points": n_points,
        "n_full_points": n_full_points,
        "objects": [dataclasses.asdict(o) for o in objects],
        **(extra or {}),
    }
    atomic_write_text(root / "index.json", json.dumps(index, indent=1) + "\n")
    return index


class _FieldWriters:
    """Pre-sized ``.npy`` memmaps for every sample field, renamed into place on success."""

    def __init__(self, folder: Path, total: int, sizes: dict[str, int]) -> None:
        self.folder, self.total, self.sizes = folder, total, sizes
        self._ctx: list = []
        self._arrays: dict[str, np.ndarray] = {}

    def __enter__(self) -> dict[str, np.ndarray]:
        for name, (dtype, shape) in SAMPLE_FIELDS.items():
            ctx = atomic_path(self.folder / f"{name}.npy")
            tmp = ctx.__enter__()
            self._ctx.append(ctx)
            dims = tuple(self.sizes[d] if isinstance(d, str) else d for d in shape)
            if self.total == 0:  # numpy cannot memory-map an empty file
                arr = np.zeros((0, *dims), dtype=dtype)
                np.save(tmp, arr)
            else:
                arr = np.lib.format.open_memmap(
                    tmp, mode="w+", dtype=dtype, shape=(self.total, *dims)
                )
            self._arrays[name] = arr
        return self._arrays

    def __exit__(self, exc_type, exc, tb) -> None:
        for arr in self._arrays.values():
            if isinstance(arr, np.memmap):
                arr.flush()
        self._arrays.clear()
        for ctx in self._ctx:
            ctx.__exit__(exc_type, exc, tb)


@dataclasses.dataclass
class StoredDataset:
    """A built dataset opened for reading: memory-mapped sample fields and the object table.

    fields: name -> (S, ...) read-only memmap (see SAMPLE_FIELDS).
    object_points_full: (O, M, 3) float32, object frame (loaded into memory; it is small).
    hand_all / hand_all_offsets: (G, 61) float32 and (S + 1,) int64, every table-clear grasp of
    each sample (see the module docstring); None for a dataset written without them.
    """

    root: Path
    index: dict
    fields: dict[str, np.ndarray]
    object_points_full: np.ndarray
    hand_all: np.ndarray | None = None
    hand_all_offsets: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.index["n_samples"])

    @property
    def object_ids(self) -> list[str]:
        return [o["object_id"] for o in self.index["objects"]]


def open_dataset(root: str | Path) -> StoredDataset:
    """Open the dataset at ``root`` (a folder with ``index.json``)."""
    root = Path(root)
    index_path = root / "index.json"
    if not index_path.is_file():
        raise ValueError(f"{root} is not a built dataset (no index.json; did the build finish?)")
    index = json.loads(index_path.read_text())
    if index.get("format") != FORMAT:
        raise ValueError(f"{root}: format {index.get('format')!r}, expected {FORMAT!r}")
    fields = {}
    for name in SAMPLE_FIELDS:
        path = root / "samples" / f"{name}.npy"
        if not path.is_file():
            raise ValueError(f"{root}: missing samples/{name}.npy")
        fields[name] = np.load(path, mmap_mode="r")
        if len(fields[name]) != index["n_samples"]:
            raise ValueError(
                f"{root}: samples/{name}.npy has {len(fields[name])} rows, "
                f"index.json says {index['n_samples']}"
            )
    full = np.load(root / "objects" / "object_points_full.npy")
    hand_all = offsets = None
    if (root / "samples" / "hand_all_offsets.npy").is_file():
        hand_all = np.load(root / "samples" / "hand_all.npy")
        offsets = np.load(root / "samples" / "hand_all_offsets.npy")
        if len(offsets) != index["n_samples"] + 1 or offsets[-1] != len(hand_all):
            raise ValueError(
                f"{root}: samples/hand_all_offsets.npy does not match hand_all.npy and "
                f"{index['n_samples']} samples (a partial build?)"
            )
    return StoredDataset(
        root=root,
        index=index,
        fields=fields,
        object_points_full=full,
        hand_all=hand_all,
        hand_all_offsets=offsets,
    )


def write_arrays(
    *,
    root: str | Path,
    fields: dict[str, np.ndarray],
    object_points_full: np.ndarray,
    objects: Sequence[ObjectEntry],
    extra: dict | None = None,
    hand_all: np.ndarray | None = None,
    hand_all_offsets: np.ndarray | None = None,
) -> dict:
    """Write in-memory sample arrays in the dataset format (benchmarks, converters).

    fields: every name of SAMPLE_FIELDS -> (S, ...) array; object_points_full: (O, M, 3).
    hand_all / hand_all_offsets: optional grasp pool, (G, 61) and (S + 1,) (module docstring).
    """
    root = Path(root)
    missing = sorted(set(SAMPLE_FIELDS) - set(fields))
    if missing:
        raise ValueError(f"write_arrays: missing fields {', '.join(missing)}")
    n = len(fields["points"])
    for name, (dtype, _) in SAMPLE_FIELDS.items():
        arr = np.asarray(fields[name], dtype=dtype)
        if len(arr) != n:
            raise ValueError(f"write_arrays: {name} has {len(arr)} rows, points has {n}")
        with atomic_path(root / "samples" / f"{name}.npy") as tmp:
            np.save(tmp, arr)
    with atomic_path(root / "objects" / "object_points_full.npy") as tmp:
        np.save(tmp, np.asarray(object_points_full, dtype=np.float32))
    if (hand_all is None) != (hand_all_offsets is None):
        raise ValueError("write_arrays: pass hand_all and hand_all_offsets together")
    if hand_all is not None:
        off = np.asarray(hand_all_offsets, dtype=np.int64)
        if len(off) != n + 1 or off[0] != 0 or off[-1] != len(hand_all) or np.any(np.diff(off) < 1):
            raise ValueError("write_arrays: hand_all_offsets must run 0 … len(hand_all) over S + 1")
        with atomic_path(root / "samples" / "hand_all.npy") as tmp:
            np.save(tmp, np.asarray(hand_all, dtype=np.float32))
        with atomic_path(root / "samples" / "hand_all_offsets.npy") as tmp:
            np.save(tmp, off)
    index = {
        "format": FORMAT,
        "n_samples": n,
        "n_points": int(fields["points"].shape[1]),
        "n_full_points": int(object_points_full.shape[1]),
        "objects": [dataclasses.asdict(o) for o in objects],
        **(extra or {}),
    }
    atomic_write_text(root / "index.json", json.dumps(index, indent=1) + "\n")
    return index
