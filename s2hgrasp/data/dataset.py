"""The torch Dataset over a built S2HGD-style dataset (docs/design.md, "A dataset sample").

Samples are read from memory-mapped ``.npy`` files (``s2hgrasp.data.storage``), so opening is
instant and random access costs one small read per field. Everything is in the camera frame of
the sample's view; ``object_points_full`` is the object's stored surface sample moved by the
sample's ``object_pose``. Use ``collate_samples`` as the DataLoader's ``collate_fn``: it stacks
``Sample`` objects into one ``SampleBatch``.

Which grasp a sample carries: ``grasps="closest"`` is the paper's rule (one grasp per scene,
the table-clear grasp closest to the object); ``grasps="all"`` draws one of the scene's
table-clear grasps each time the sample is read. The draw is a hash of (seed, epoch, sample),
so it does not depend on worker processes or on where a resumed run restarted; call
``set_epoch`` at the start of every epoch to get a new draw.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Literal

import numpy as np
import torch
from torch.utils.data import Dataset

from s2hgrasp.data.splits import load_split
from s2hgrasp.data.storage import StoredDataset, open_dataset

__all__ = ["S2HGDataset", "Sample", "SampleBatch", "collate_samples"]


@dataclasses.dataclass
class Sample:
    """One view of one scene (camera frame, metres).

    points: (N, 3) float32 scene cloud. point_labels: (N,) uint8, 1 object / 0 table.
    object_points_full: (M, 3) float32 complete-object surface points (GSP target).
    category: () int64 (GCP target). hand: (61,) float32 annotated grasp.
    table_plane: (4,) float32, n·x + d = 0 with n up. object_pose: (4, 4) object → camera.
    K: (3, 3) intrinsics. extrinsic: (4, 4) world → camera.
    object_id, pose_id, view_id: keys into the object library and the scene; index: row.
    """

    points: torch.Tensor
    point_labels: torch.Tensor
    object_points_full: torch.Tensor
    category: torch.Tensor
    hand: torch.Tensor
    table_plane: torch.Tensor
    object_pose: torch.Tensor
    K: torch.Tensor  # noqa: N815 - the standard symbol
    extrinsic: torch.Tensor
    object_id: str
    pose_id: int
    view_id: int
    index: int


@dataclasses.dataclass
class SampleBatch:
    """``Sample`` fields stacked along a leading batch dimension B (ids as lists/tensors)."""

    points: torch.Tensor  # (B, N, 3)
    point_labels: torch.Tensor  # (B, N)
    object_points_full: torch.Tensor  # (B, M, 3)
    category: torch.Tensor  # (B,)
    hand: torch.Tensor  # (B, 61)
    table_plane: torch.Tensor  # (B, 4)
    object_pose: torch.Tensor  # (B, 4, 4)
    K: torch.Tensor  # noqa: N815 - (B, 3, 3)
    extrinsic: torch.Tensor  # (B, 4, 4)
    object_id: list[str]
    pose_id: torch.Tensor  # (B,)
    view_id: torch.Tensor  # (B,)
    index: torch.Tensor  # (B,)

    def __len__(self) -> int:
        return len(self.object_id)

    def to(self, device: torch.device | str) -> SampleBatch:
        """A copy with every tensor on ``device``."""
        return SampleBatch(
            **{
                f.name: (v.to(device) if isinstance(v, torch.Tensor) else v)
                for f in dataclasses.fields(self)
                for v in [getattr(self, f.name)]
            }
        )


_TENSOR_FIELDS = (
    "points",
    "point_labels",
    "object_points_full",
    "category",
    "hand",
    "table_plane",
    "object_pose",
    "K",
    "extrinsic",
)


def collate_samples(samples: list[Sample]) -> SampleBatch:
    """Stack samples into a batch (the DataLoader ``collate_fn``)."""
    if not samples:
        raise ValueError("collate_samples needs at least one sample")
    stacked = {name: torch.stack([getattr(s, name) for s in samples]) for name in _TENSOR_FIELDS}
    return SampleBatch(
        **stacked,
        object_id=[s.object_id for s in samples],
        pose_id=torch.tensor([s.pose_id for s in samples]),
        view_id=torch.tensor([s.view_id for s in samples]),
        index=torch.tensor([s.index for s in samples]),
    )


class S2HGDataset(Dataset):
    """Samples of a built dataset, optionally one side of a split.

    root: the build's ``out`` folder. split: None (every sample), "view" (View-S2HGD) or
    "object" (Object-S2HGD). subset: "train" or "test" side of the split.
    """

    def __init__(
        self,
        *,
        root: str | Path,
        split: Literal["view", "object"] | None = None,
        subset: Literal["train", "test"] = "train",
        grasps: Literal["closest", "all"] = "closest",
        seed: int = 0,
    ) -> None:
        self.root = Path(root)
        self.store: StoredDataset = open_dataset(self.root)
        if grasps not in ("closest", "all"):
            raise ValueError(f"grasps must be 'closest' or 'all', got {grasps!r}")
        if grasps == "all" and self.store.hand_all_offsets is None:
            raise ValueError(
                f"{self.root} stores one grasp per scene (built before every table-clear grasp "
                "was kept): rebuild it, or train with grasps: closest"
            )
        self.grasps = grasps
        self.seed = int(seed)
        self.epoch = 0
        if split is None:
            self.indices = np.arange(len(self.store), dtype=np.int64)
        else:
            if split not in ("view", "object"):
                raise ValueError(f"split must be 'view', 'object' or None, got {split!r}")
            if subset not in ("train", "test"):
                raise ValueError(f"subset must be 'train' or 'test', got {subset!r}")
            s = load_split(self.root / "splits" / f"{split}_s2hgd.json")
            self.indices = getattr(s, subset)
            if len(self.indices) and self.indices.max() >= len(self.store):
                raise ValueError(
                    f"split {split} indexes past the dataset's {len(self.store)} samples"
                )
        self.object_ids = self.store.object_ids
        f = self.store.fields
        # Small per-sample arrays are read into memory once; points stay memory-mapped.
        self._small = {
            name: np.ascontiguousarray(f[name])
            for name in ("category", "hand", "table_plane", "object_pose", "K", "extrinsic")
        }
        self._ids = {name: np.asarray(f[name]) for name in ("object_index", "pose_id", "view_id")}

    def __len__(self) -> int:
        return len(self.indices)

    def set_epoch(self, epoch: int) -> None:
        """Pick the epoch whose grasp draw ``grasps="all"`` uses."""
        self.epoch = int(epoch)

    def grasp_count(self, i: int) -> int:
        """Number of stored table-clear grasps of sample row ``i`` (1 without them)."""
        off = self.store.hand_all_offsets
        return 1 if off is None else int(off[i + 1] - off[i])

    def _hand(self, i: int) -> np.ndarray:
        if self.grasps == "closest":
            return self._small["hand"][i].copy()
        off = self.store.hand_all_offsets
        n = int(off[i + 1] - off[i])
        # SplitMix64-style mixing of (seed, epoch, row): a stateless, uniform-enough draw.
        x = (self.seed * 0x9E3779B97F4A7C15 + self.epoch * 0xBF58476D1CE4E5B9 + i) % 2**64
        x = ((x ^ (x >> 30)) * 0xBF58476D1CE4E5B9) % 2**64
        x = ((x ^ (x >> 27)) * 0x94D049BB133111EB) % 2**64
        x ^= x >> 31
        return self.store.hand_all[int(off[i]) + x % n].copy()

    @property
    def n_categories(self) -> int:
        return 1 + max((o["category_id"] for o in self.store.index["objects"]), default=-1)

    def __getitem__(self, item: int) -> Sample:
        if not -len(self) <= item < len(self):
            raise IndexError(f"sample {item} out of range for {len(self)} samples")
        i = int(self.indices[item])
        f = self.store.fields
        obj = int(self._ids["object_index"][i])
        pose = self._small["object_pose"][i]
        full = self.store.object_points_full[obj] @ pose[:3, :3].T + pose[:3, 3]
        return Sample(
            points=torch.from_numpy(np.array(f["points"][i])),
            point_labels=torch.from_numpy(np.array(f["point_labels"][i])),
            object_points_full=torch.from_numpy(full.astype(np.float32, copy=False)),
            category=torch.tensor(int(self._small["category"][i])),
            hand=torch.from_numpy(self._hand(i)),
            table_plane=torch.from_numpy(self._small["table_plane"][i].copy()),
            object_pose=torch.from_numpy(pose.copy()),
            K=torch.from_numpy(self._small["K"][i].copy()),
            extrinsic=torch.from_numpy(self._small["extrinsic"][i].copy()),
            object_id=self.object_ids[obj],
            pose_id=int(self._ids["pose_id"][i]),
            view_id=int(self._ids["view_id"][i]),
            index=i,
        )
