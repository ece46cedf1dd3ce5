"""Grasp files: one ``.npz`` per object holding its grasps in the object frame.

Layout (docs/interfaces.md, "Grasp files"): ``hand`` (K, 61) float32 in the order of docs/design.md
[β | θ | R | T], object frame, metres / radians; ``hand_model`` (str), ``object_id``,
``category``, ``seed`` and, per grasp, the metric values it was kept with:
``penetration_depth_cm, penetration_volume_cm3, displacement_cm`` (K,) float32,
``contact`` (K,) bool, ``fingers_in_contact`` (K,) int16. ``source`` says where the grasps came
from ("synthesized" or "imported:<file>"), ``attempted`` how many candidates were tried.
Files are written atomically, so a file that exists is complete.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from s2hgrasp.io import atomic_path

HAND_DIM = 61
PER_GRASP_FIELDS = (
    "penetration_depth_cm",
    "penetration_volume_cm3",
    "displacement_cm",
    "contact",
    "fingers_in_contact",
)


@dataclass
class GraspSet:
    """The grasps of one object.

    hand: (K, 61) float32, object frame
    penetration_depth_cm, penetration_volume_cm3, displacement_cm: (K,) float32
    contact: (K,) bool; fingers_in_contact: (K,) int16
    """

    hand: np.ndarray
    hand_model: str
    object_id: str
    category: str
    seed: int
    penetration_depth_cm: np.ndarray
    penetration_volume_cm3: np.ndarray
    displacement_cm: np.ndarray
    contact: np.ndarray
    fingers_in_contact: np.ndarray
    source: str = "synthesized"
    attempted: int = 0

    def __post_init__(self) -> None:
        self.hand = np.asarray(self.hand, dtype=np.float32).reshape(-1, HAND_DIM)
        k = len(self.hand)
        for name, dtype in (
            ("penetration_depth_cm", np.float32),
            ("penetration_volume_cm3", np.float32),
            ("displacement_cm", np.float32),
            ("contact", bool),
            ("fingers_in_contact", np.int16),
        ):
            value = np.asarray(getattr(self, name), dtype=dtype).reshape(-1)
            if len(value) != k:
                raise ValueError(
                    f"grasp set {self.object_id}: {name} has {len(value)} rows, hand has {k}"
                )
            setattr(self, name, value)

    def __len__(self) -> int:
        return len(self.hand)


def grasp_path(out_dir: str | Path, object_id: str) -> Path:
    """Where the grasps of ``object_id`` live under ``out_dir``."""
    return Path(out_dir) / f"{object_id}.npz"


def save_grasps(path: str | Path, grasps: GraspSet) -> None:
    """Write ``grasps`` to ``path`` atomically (a reader never sees a half-written file)."""
    with atomic_path(path) as tmp:
        np.savez(
            tmp,
            hand=grasps.hand,
            hand_model=np.array(grasps.hand_model),
            object_id=np.array(grasps.object_id),
            category=np.array(grasps.category),
            seed=np.array(grasps.seed, dtype=np.int64),
            source=np.array(grasps.source),
            attempted=np.array(grasps.attempted, dtype=np.int64),
            **{name: getattr(grasps, name) for name in PER_GRASP_FIELDS},
        )


def load_grasps(path: str | Path) -> GraspSet:
    """Read a grasp file; a missing key or a wrong shape is a one-line ``ValueError``."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"grasp file {path} does not exist")
    try:
        with np.load(path, allow_pickle=False) as data:
            fields = {k: data[k] for k in data.files}
    except (OSError, ValueError) as exc:
        raise ValueError(f"grasp file {path} is not a readable .npz: {exc}") from None
    required = ("hand", "hand_model", "object_id", "category", "seed", *PER_GRASP_FIELDS)
    missing = [k for k in required if k not in fields]
    if missing:
        raise ValueError(f"grasp file {path} lacks {', '.join(missing)}")
    hand = fields["hand"]
    if hand.ndim != 2 or hand.shape[1] != HAND_DIM:
        raise ValueError(f"grasp file {path}: hand has shape {hand.shape}, expected (K, 61)")
    return GraspSet(
        hand=hand,
        hand_model=str(fields["hand_model"]),
        object_id=str(fields["object_id"]),
        category=str(fields["category"]),
        seed=int(fields["seed"]),
        source=str(fields.get("source", "synthesized")),
        attempted=int(fields.get("attempted", 0)),
        **{name: fields[name] for name in PER_GRASP_FIELDS},
    )


def iter_grasp_files(out_dir: str | Path) -> list[Path]:
    """The grasp files in ``out_dir``, sorted (temporary files of a killed run excluded)."""
    return sorted(p for p in Path(out_dir).glob("*.npz") if not p.name.startswith("."))
