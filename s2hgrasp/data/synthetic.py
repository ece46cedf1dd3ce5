"""A synthetic dataset in the real on-disk format, for tests and ``scripts/bench_dataset.py``.

``synthetic_dataset`` writes random arrays (and a grasp pool of 1–8 grasps per sample) with
``s2hgrasp.data.storage.write_arrays``, so it exercises the format and the loader, not the
builder: the numbers are noise, the shapes, dtypes and index files are those of a real build.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from s2hgrasp.data.storage import ObjectEntry, write_arrays

__all__ = ["synthetic_dataset"]


def synthetic_dataset(
    *,
    root: str | Path,
    n_samples: int = 10_000,
    n_points: int = 2000,
    n_full: int = 2048,
    n_objects: int = 100,
    seed: int = 0,
) -> Path:
    """Random samples in the dataset format at ``root`` (object poses are proper rigid motions)."""
    rng = np.random.default_rng(seed)
    eye = np.broadcast_to(np.eye(4, dtype=np.float32), (n_samples, 4, 4)).copy()
    eye[:, :3, 3] = rng.normal(size=(n_samples, 3))
    fields = {
        "points": rng.normal(size=(n_samples, n_points, 3)).astype(np.float32),
        "point_labels": rng.integers(0, 2, size=(n_samples, n_points)).astype(np.uint8),
        "hand": rng.normal(size=(n_samples, 61)).astype(np.float32),
        "table_plane": rng.normal(size=(n_samples, 4)).astype(np.float32),
        "object_pose": eye,
        "extrinsic": eye.copy(),
        "K": np.broadcast_to(np.eye(3, dtype=np.float32), (n_samples, 3, 3)).copy(),
        "category": rng.integers(0, 24, size=n_samples),
        "object_index": rng.integers(0, n_objects, size=n_samples),
        "pose_id": rng.integers(0, 10, size=n_samples),
        "view_id": rng.integers(0, 36, size=n_samples),
        "grasp_index": np.zeros(n_samples, dtype=np.int32),
    }
    objects = [
        ObjectEntry(object_id=f"obj_{i:04d}", category="x", category_id=0) for i in range(n_objects)
    ]
    # A grasp pool of 1–8 table-clear grasps per sample, the first one the sample's ``hand``.
    counts = rng.integers(1, 9, size=n_samples)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    pool = rng.normal(size=(int(offsets[-1]), 61)).astype(np.float32)
    pool[offsets[:-1]] = fields["hand"]
    full = rng.normal(size=(n_objects, n_full, 3)).astype(np.float32)
    write_arrays(
        root=root,
        fields=fields,
        object_points_full=full,
        objects=objects,
        hand_all=pool,
        hand_all_offsets=offsets,
    )
    return Path(root)
