"""Contact sheet of synthesized grasps: several per category, rendered headless to one PNG.

Each tile shows one kept grasp on its object (object frame), seen from the side of the hand
(the camera looks across the approach direction, a little from above), captioned
with the object id and the grasp's displacement / penetration volume. Rendering uses the
shared TinyRenderer path of ``s2hgrasp.viz.render``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from s2hgrasp.grasps.io import GraspSet, iter_grasp_files, load_grasps

OBJECT_RGBA = (0.55, 0.68, 0.85, 1.0)


def pick_grasps(*, sets: list[GraspSet], per_category: int) -> list[tuple[GraspSet, int]]:
    """Up to ``per_category`` (set, row) pairs per category, round robin over its objects."""
    by_cat: dict[str, list[GraspSet]] = {}
    for s in sets:
        if len(s):
            by_cat.setdefault(s.category, []).append(s)
    picked = []
    for cat in sorted(by_cat):
        group = by_cat[cat]
        rows = [(s, i) for i in range(max(len(s) for s in group)) for s in group if i < len(s)]
        picked += rows[:per_category]
    return picked


def render_grasp_sheet(
    *,
    grasp_dir: str | Path,
    objects: Iterable[Any],
    hand: torch.nn.Module,
    out: str | Path,
    per_category: int = 3,
    size_px: int = 256,
    columns: int = 6,
) -> Path:
    """Render kept grasps from ``grasp_dir`` on their ``objects`` into the PNG ``out``."""
    from s2hgrasp.viz.render import SKIN_RGBA, View, contact_sheet, render_meshes, save_png

    files = iter_grasp_files(grasp_dir)
    if not files:
        raise ValueError(f"no grasp files in {grasp_dir}")
    by_id = {o.object_id: o for o in objects}
    sets = [s for s in (load_grasps(p) for p in files) if s.object_id in by_id]
    picked = pick_grasps(sets=sets, per_category=per_category)
    if not picked:
        raise ValueError(f"no kept grasps in {grasp_dir} for the given objects")
    H = torch.as_tensor(np.stack([s.hand[i] for s, i in picked]))
    with torch.no_grad():
        verts = hand.forward_vector(H.to(hand.device)).vertices.double().cpu().numpy()
    faces = hand.faces.cpu().numpy()
    images, labels = [], []
    for (s, i), v in zip(picked, verts, strict=True):
        obj = by_id[s.object_id]
        centre = (obj.vertices.min(axis=0) + obj.vertices.max(axis=0)) / 2
        # Look across the approach (hand and object side by side), a little from above.
        approach = v.mean(axis=0) - centre
        approach = approach / max(np.linalg.norm(approach), 1e-9)
        across = np.cross(approach, [0.0, 0.0, 1.0])
        if np.linalg.norm(across) < 0.3:
            across = np.cross(approach, [1.0, 0.0, 0.0])
        across = across / np.linalg.norm(across)
        side = across + 0.35 * approach + np.array([0.0, 0.0, 0.4])
        up = (0.0, 0.0, 1.0) if abs(side[2]) < 0.95 * np.linalg.norm(side) else (1.0, 0.0, 0.0)
        image = render_meshes(
            meshes=[(obj.vertices, obj.faces, OBJECT_RGBA), (v, faces, SKIN_RGBA)],
            view=View(direction=tuple(side), up=up),
            width=size_px,
            height=size_px,
        )
        images.append(image)
        labels.append(
            f"{s.object_id} #{i} d{s.displacement_cm[i]:.1f}cm v{s.penetration_volume_cm3[i]:.1f}"
        )
    sheet = contact_sheet(images=images, labels=labels, columns=columns)
    return save_png(image=sheet, path=out)
