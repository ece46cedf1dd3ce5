"""The two S2HGD splits (paper §4): View-S2HGD and Object-S2HGD, deterministic from a seed.

- **View-S2HGD**: the same objects in train and test, different views. We hold out whole
  scenes: for every object, ``round(test_fraction × its scenes)`` of its resting poses (at least
  one when it has two or more, never all) go to test with all their camera views, so a test
  cloud never shares a pose with a training cloud of the same object, and every test object
  also appears in training.
- **Object-S2HGD**: test objects never seen in training, stratified per category: in each
  category ``round(test_fraction × its objects)`` objects (at least one when it has two or
  more, never all) go to test with all their samples.

Choices are drawn from generators seeded by (seed, object or category name), so a split
depends only on the seed and on which samples exist, never on build order or sharding. Split
files are JSON: ``{"name", "seed", "test_fraction", "train": [sample indices],
"test": [...], "test_objects": [...]}``.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from s2hgrasp.io import atomic_write_text

__all__ = ["Split", "load_split", "object_split", "save_split", "view_split"]

SPLIT_NAMES = ("view_s2hgd", "object_s2hgd")


@dataclasses.dataclass
class Split:
    """Sample indices of a train/test split.

    train, test: (n,) int64 sorted sample indices into the dataset.
    test_objects: object ids held out (Object-S2HGD) or having held-out scenes (View-S2HGD).
    """

    name: str
    seed: int
    test_fraction: float
    train: np.ndarray
    test: np.ndarray
    test_objects: list[str]


def _rng(seed: int, key: str) -> np.random.Generator:
    salt = int.from_bytes(hashlib.sha256(key.encode()).digest()[:8], "little") >> 1
    return np.random.default_rng([seed, salt])


def _n_test(n: int, fraction: float) -> int:
    if n < 2 or fraction <= 0.0:
        return 0
    return int(min(max(round(fraction * n), 1), n - 1))


def view_split(
    *,
    object_index: np.ndarray,
    pose_id: np.ndarray,
    objects: Sequence,
    seed: int,
    test_fraction: float,
) -> Split:
    """View-S2HGD: per object, a share of its scenes (poses) held out.

    object_index, pose_id: (S,) int per sample. objects: the object table (``.object_id``).
    """
    object_index = np.asarray(object_index)
    pose_id = np.asarray(pose_id)
    test_mask = np.zeros(len(object_index), dtype=bool)
    test_objects = []
    for i in np.unique(object_index):
        mine = object_index == i
        poses = np.unique(pose_id[mine])
        k = _n_test(len(poses), test_fraction)
        if k == 0:
            continue
        oid = objects[int(i)].object_id
        held = _rng(seed, "view:" + oid).permutation(poses)[:k]
        test_mask |= mine & np.isin(pose_id, held)
        test_objects.append(oid)
    return Split(
        name="view_s2hgd",
        seed=seed,
        test_fraction=test_fraction,
        train=np.flatnonzero(~test_mask),
        test=np.flatnonzero(test_mask),
        test_objects=sorted(test_objects),
    )


def object_split(
    *, object_index: np.ndarray, objects: Sequence, seed: int, test_fraction: float
) -> Split:
    """Object-S2HGD: per category, a share of its objects (those with samples) held out.

    object_index: (S,) int per sample. objects: the object table (``.object_id``, ``.category``).
    """
    object_index = np.asarray(object_index)
    present = np.unique(object_index)
    by_cat: dict[str, list[str]] = {}
    for i in present:
        o = objects[int(i)]
        by_cat.setdefault(o.category, []).append(o.object_id)
    held: list[str] = []
    for cat in sorted(by_cat):
        ids = sorted(by_cat[cat])
        k = _n_test(len(ids), test_fraction)
        order = _rng(seed, "object:" + cat).permutation(len(ids))
        held.extend(ids[j] for j in order[:k])
    held_index = [i for i, o in enumerate(objects) if o.object_id in set(held)]
    test_mask = np.isin(object_index, held_index)
    return Split(
        name="object_s2hgd",
        seed=seed,
        test_fraction=test_fraction,
        train=np.flatnonzero(~test_mask),
        test=np.flatnonzero(test_mask),
        test_objects=sorted(held),
    )


def save_split(path: str | Path, split: Split) -> None:
    """Write a split file atomically."""
    data = {
        "name": split.name,
        "seed": split.seed,
        "test_fraction": split.test_fraction,
        "train": split.train.tolist(),
        "test": split.test.tolist(),
        "test_objects": split.test_objects,
    }
    atomic_write_text(path, json.dumps(data) + "\n")


def load_split(path: str | Path) -> Split:
    """Read a split file; a missing or malformed one is a one-line ValueError."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"split file {path} does not exist")
    try:
        data = json.loads(path.read_text())
        return Split(
            name=data["name"],
            seed=int(data["seed"]),
            test_fraction=float(data["test_fraction"]),
            train=np.asarray(data["train"], dtype=np.int64),
            test=np.asarray(data["test"], dtype=np.int64),
            test_objects=list(data["test_objects"]),
        )
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise ValueError(f"split file {path} is malformed: {exc}") from None
