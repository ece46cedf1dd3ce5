"""Test-only inputs for the dataset builder: box objects and fabricated grasp files.

Grasps are placed by hand geometry, not synthesized: for each of the six axis directions a
flat hand is turned so its palm faces the object from that side and moved so that its closest
vertex is ``standoff`` from that face of the box. The answers the annotation tests need
(which grasps touch the table, which is closest) follow from this construction.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
import trimesh

from s2hgrasp.config import load_config
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.grasps.io import GraspSet, grasp_path, save_grasps
from s2hgrasp.hand.params import transform_hand_params
from s2hgrasp.objects.mesh import ObjectMesh

AXES = np.array(
    [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=np.float64
)


def box_object(*, extents=(0.06, 0.08, 0.12), object_id="box_0000", category="box", category_id=0):
    """A watertight box ObjectMesh centred at the origin (object frame = bbox centre)."""
    box = trimesh.creation.box(extents=extents)
    return ObjectMesh(
        vertices=np.asarray(box.vertices),
        faces=np.asarray(box.faces),
        category=category,
        category_id=category_id,
        object_id=object_id,
        source="test",
    )


def _palm_rotation(side: np.ndarray) -> np.ndarray:
    """Rotation taking the open hand's rest frame to one whose palm (-y) faces -side."""
    helper = np.array([0.0, 0.0, 1.0]) if abs(side[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    fingers = np.cross(side, helper)
    fingers /= np.linalg.norm(fingers)
    # columns: images of rest x (fingers), rest y (-palm normal = side), rest z.
    return np.stack([fingers, side, np.cross(fingers, side)], axis=1)


def place_hands(
    *, hand, extents, sides: np.ndarray = AXES, standoffs=None, betas=None
) -> tuple[np.ndarray, np.ndarray]:
    """Flat hands facing each side of a box centred at the origin.

    Returns H (K, 61) float32 in the object frame and the vertices (K, V, 3) float64.
    The closest vertex of hand k lies exactly ``standoffs[k]`` outside the face it faces.
    """
    sides = np.asarray(sides, dtype=np.float64)
    K = len(sides)
    standoffs = np.full(K, 0.004) if standoffs is None else np.asarray(standoffs, dtype=np.float64)
    half = np.asarray(extents, dtype=np.float64) / 2
    H = torch.zeros(K, 61, dtype=torch.float32)
    if betas is not None:
        H[:, :10] = torch.as_tensor(betas, dtype=torch.float32)
    rots = torch.as_tensor(np.stack([_palm_rotation(s) for s in sides]), dtype=torch.float32)
    H = transform_hand_params(H, rotation=rots, translation=torch.zeros(K, 3), hand=hand)
    with torch.no_grad():
        verts = hand.forward_vector(H).vertices.double().numpy()
    shift = []
    for k in range(K):
        s = sides[k]
        # Centre the hand's extent over the face, then set its gap to the face.
        lo, hi = verts[k].min(axis=0), verts[k].max(axis=0)
        centre = 0.5 * (lo + hi)
        t = -(centre - s * (centre @ s))
        gap = (verts[k] @ s).min() - half @ np.abs(s)
        t = t + s * (standoffs[k] - gap)
        shift.append(t)
    shift = torch.as_tensor(np.stack(shift), dtype=torch.float32)
    eye = torch.eye(3).expand(K, 3, 3)
    H = transform_hand_params(H, rotation=eye, translation=shift, hand=hand)
    with torch.no_grad():
        verts = hand.forward_vector(H).vertices.double().numpy()
    return H.numpy(), verts


def write_box_grasps(
    *, grasp_dir: Path, obj: ObjectMesh, hand, hand_model: str = "open"
) -> np.ndarray:
    """Write the six face-facing grasps of ``obj`` (a box) as its grasp file; return H (6, 61)."""
    H, _ = place_hands(hand=hand, extents=obj.extents)
    K = len(H)
    save_grasps(
        grasp_path(grasp_dir, obj.object_id),
        GraspSet(
            hand=H,
            hand_model=hand_model,
            object_id=obj.object_id,
            category=obj.category,
            seed=0,
            penetration_depth_cm=np.zeros(K),
            penetration_volume_cm3=np.zeros(K),
            displacement_cm=np.zeros(K),
            contact=np.ones(K, dtype=bool),
            fingers_in_contact=np.full(K, 5),
        ),
    )
    return H


def hand_model_name(hand_spec: str) -> str:
    return hand_spec if hand_spec == "open" else Path(hand_spec).name


def tiny_config(*, out: Path, grasp_dir: Path, hand_spec: str, extra=()) -> BuildConfig:
    """A small, fast build: 2 poses, 3 rings of 4 cameras at 320×240."""
    return load_config(
        BuildConfig,
        None,
        [
            f"out={out}",
            f"grasps={grasp_dir}",
            f"hand={hand_spec}",
            "name=test",
            "settle.poses=2",
            "cameras.per_ring=4",
            "cameras.width=320",
            "cameras.height=240",
            "cloud.object_points=300",
            "cloud.table_points=200",
            "cloud.full_points=256",
            "splits.view_test_fraction=0.5",
            "splits.object_test_fraction=0.5",
            *extra,
        ],
    )
