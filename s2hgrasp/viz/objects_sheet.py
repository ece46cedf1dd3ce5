"""Contact sheet of the object library: one shaded tile per object, its name and size in cm.

Tiles are drawn with ``s2hgrasp.viz.render.render_meshes`` (pybullet's headless software
rasteriser) from a three-quarter view above the object (z up in the object frame), each tile
framed on its own object, so sizes are read from the caption, not from the picture.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from s2hgrasp.objects.mesh import ObjectMesh
from s2hgrasp.viz.render import View, contact_sheet, render_meshes, save_png

_VIEW = View(direction=(1.0, -1.5, 1.0), up=(0.0, 0.0, 1.0), fov_deg=30.0, margin=1.05)
_PALETTE = (
    (0.85, 0.45, 0.30, 1.0),
    (0.35, 0.55, 0.80, 1.0),
    (0.45, 0.70, 0.40, 1.0),
    (0.80, 0.70, 0.35, 1.0),
    (0.65, 0.45, 0.75, 1.0),
    (0.55, 0.60, 0.60, 1.0),
)


def object_caption(obj: ObjectMesh) -> str:
    """``"mug_0003  11.9 x 8.5 x 9.8 cm"``: id and bounding-box extents (x, y, z)."""
    x, y, z = (float(v) * 100.0 for v in obj.extents)
    return f"{obj.object_id}  {x:.1f} x {y:.1f} x {z:.1f} cm"


def render_object_tile(obj: ObjectMesh, *, size_px: int = 256, index: int = 0) -> np.ndarray:
    """One object, shaded, on white: (size_px, size_px, 3) uint8."""
    colour = _PALETTE[index % len(_PALETTE)]
    return render_meshes(
        meshes=[(obj.vertices, obj.faces, colour)], view=_VIEW, width=size_px, height=size_px
    )


def render_object_sheet(
    *, objects: Sequence[ObjectMesh], out: str | Path, columns: int = 6, tile_px: int = 256
) -> Path:
    """Write a PNG grid with one captioned tile per object; returns the path."""
    if not objects:
        raise ValueError("render_object_sheet: no objects to draw")
    tiles = [render_object_tile(o, size_px=tile_px, index=i) for i, o in enumerate(objects)]
    sheet = contact_sheet(
        images=tiles, labels=[object_caption(o) for o in objects], columns=columns
    )
    return save_png(image=sheet, path=out)
