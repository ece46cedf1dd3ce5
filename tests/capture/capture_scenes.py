"""Synthetic captures with known answers: a table plane, a box object and a smaller distractor,
seen by a camera 0.45 m above the table (world z up, table z = 0), in the camera frame."""

from __future__ import annotations

import dataclasses

import numpy as np

from s2hgrasp.scenes.cameras import look_at

EYE = np.array([0.40, 0.0, 0.45])
TARGET = np.array([0.0, 0.0, 0.04])
BOX = np.array([0.06, 0.06, 0.08])  # the object: a box centred on the origin, on the table
SMALL = np.array([0.03, 0.03, 0.03])  # the distractor, at DISTRACTOR_AT
DISTRACTOR_AT = np.array([0.05, 0.20])


@dataclasses.dataclass
class SyntheticScene:
    points: np.ndarray  # (N, 3) camera frame
    is_object: np.ndarray  # (N,) bool: on the big box, above 1 cm
    extrinsic: np.ndarray  # world -> camera

    @property
    def plane(self) -> np.ndarray:
        """The table z = 0 in the camera frame, normal toward the camera."""
        n = self.extrinsic[:3, :3] @ np.array([0.0, 0.0, 1.0])
        return np.concatenate([n, [-n @ self.extrinsic[:3, 3]]])


def _box_surface(size: np.ndarray, spacing: float, rng: np.random.Generator) -> np.ndarray:
    """Points on the 5 visible-ish faces of a box standing on z = 0 (no bottom)."""
    area = 2 * size[2] * (size[0] + size[1]) + size[0] * size[1]
    n = int(area / spacing**2)
    pts = rng.uniform(-0.5, 0.5, size=(n, 3)) * size
    face = rng.integers(0, 5, size=n)
    for axis in range(2):
        pts[face == 2 * axis, axis] = -size[axis] / 2
        pts[face == 2 * axis + 1, axis] = size[axis] / 2
    pts[face == 4, 2] = size[2] / 2
    pts[:, 2] += size[2] / 2
    return pts


def make_scene(
    *,
    seed: int = 0,
    table_half: float = 0.35,
    spacing: float = 0.004,
    distractor: bool = True,
    object_scale: float = 1.0,
) -> SyntheticScene:
    rng = np.random.default_rng(seed)
    g = np.arange(-table_half, table_half, spacing)
    tx, ty = np.meshgrid(g, g)
    table = np.stack([tx.ravel(), ty.ravel(), np.zeros(tx.size)], axis=1)
    table += rng.normal(scale=0.0005, size=table.shape) * [0, 0, 1]
    inside = (np.abs(table[:, 0]) < BOX[0] / 2) & (np.abs(table[:, 1]) < BOX[1] / 2)
    table = table[~inside]
    box = _box_surface(BOX * object_scale, spacing / 2, rng)
    parts = [table, box]
    labels = [np.zeros(len(table), bool), box[:, 2] > 0.01]
    if distractor:
        small = _box_surface(SMALL, spacing / 2, rng) + [*DISTRACTOR_AT, 0.0]
        parts.append(small)
        labels.append(np.zeros(len(small), bool))
    world = np.concatenate(parts)
    E = look_at(eye=EYE, target=TARGET)
    cam = world @ E[:3, :3].T + E[:3, 3]
    return SyntheticScene(
        points=cam.astype(np.float32), is_object=np.concatenate(labels), extrinsic=E
    )


def to_world(scene: SyntheticScene, points: np.ndarray) -> np.ndarray:
    E = scene.extrinsic
    return (np.asarray(points, dtype=np.float64) - E[:3, 3]) @ E[:3, :3]


def prepare_as_seen(points: np.ndarray, *, config=None, **kwargs):
    """``prepare_scene`` with the lattice steps off (``table_lattice``, ``object_lattice``):
    these synthetic clouds are sampled evenly on the surfaces, not on a depth image's pixels,
    so the clean-up would re-sample them on a lattice; the tests of the other steps read the
    points as made (the lattice steps have tests of their own)."""
    from s2hgrasp.capture import PreprocessConfig, prepare_scene

    config = PreprocessConfig() if config is None else config
    config = dataclasses.replace(config, table_lattice=False, object_lattice=False)
    return prepare_scene(points, config=config, **kwargs)
