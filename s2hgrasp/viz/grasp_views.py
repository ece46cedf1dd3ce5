"""The picture of K grasps of one scene: two viewpoints side by side, one colour per grasp.

``grasp_views_image`` renders the object points, the table (a light square of the table plane
around the object, with the table points on it) and every hand (grasp k in
``s2hgrasp.viz.palette.grasp_color(k)``) twice with ``render_meshes`` (arrays straight to the
software rasteriser, no files): from the sensor's side turned 75° about the table normal and a
little above the table (so a hand does not hide the object it holds), and from the opposite
side, higher up. Grasps that differ land in different places and colours; a legend strip under
the views maps colours to grasp indices (``grasp_00k.obj``).
"""

from __future__ import annotations

import numpy as np

from s2hgrasp.viz.palette import (
    OBJECT_POINTS_RGB,
    OBSTACLE_POINTS_RGB,
    TABLE_POINTS_RGB,
    TABLE_RGB,
    grasp_color,
)
from s2hgrasp.viz.render import RenderMesh, RenderPoints, View, render_meshes

__all__ = ["VIEW_CAPTIONS", "grasp_views_image", "table_patch", "view_directions"]

VIEW_CAPTIONS = ("sensor side, turned 75°", "opposite side, from above")
_LEGEND_PX = 40


def view_directions(*, up: np.ndarray, toward_sensor: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The two viewing directions (unit, from the scene toward the eye).

    up: (3,) the table normal; toward_sensor: (3,) from the object toward the camera. The first
    is the sensor's side flattened onto the table, turned 75° about ``up``, raised by 0.45 ×
    up; the second is its horizontal part reversed (the far side), raised by 0.9 × up.
    """
    up = np.asarray(up, dtype=np.float64)
    up = up / max(float(np.linalg.norm(up)), 1e-12)
    side = np.asarray(toward_sensor, dtype=np.float64)
    side = side - (side @ up) * up
    if float(np.linalg.norm(side)) < 1e-9:  # looking straight down: any horizontal direction
        side = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    side /= float(np.linalg.norm(side))
    angle = np.deg2rad(75.0)
    turned = np.cos(angle) * side + np.sin(angle) * np.cross(up, side)
    first, second = turned + 0.45 * up, -turned + 0.9 * up
    return first / np.linalg.norm(first), second / np.linalg.norm(second)


def table_patch(
    *, centre: np.ndarray, up: np.ndarray, plane_offset: float, half_size: float
) -> tuple[np.ndarray, np.ndarray]:
    """A square of the plane n·x + d = 0 (n = ``up`` unit, d = ``plane_offset``) centred under
    ``centre``, lowered 1 mm so points on the table stay visible: (8, 3) vertices, (4, 3) faces
    (both windings, so it shows from either side)."""
    n = np.asarray(up, dtype=np.float64)
    norm = max(float(np.linalg.norm(n)), 1e-12)
    n, d = n / norm, float(plane_offset) / norm
    foot = centre - (centre @ n + d + 0.001) * n
    e1 = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(n, e1)
    corners = [
        foot + half_size * (a * e1 + b * e2) for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))
    ]
    v = np.asarray(corners + corners)
    f = np.array([[0, 1, 2], [0, 2, 3], [4, 6, 5], [4, 7, 6]])
    return v, f


def grasp_views_image(
    *,
    object_points: np.ndarray,
    table_points: np.ndarray,
    hand_vertices: np.ndarray,
    hand_faces: np.ndarray,
    up: np.ndarray,
    toward_sensor: np.ndarray,
    plane_offset: float | None = None,
    width: int = 800,
    height: int = 600,
    obstacle_points: np.ndarray | None = None,
) -> np.ndarray:
    """Two views of the scene side by side, grasp k in ``grasp_color(k)``, and a legend.

    object_points: (N, 3), table_points: (M, 3) float, metres (any frame, e.g. the camera's);
    hand_vertices: (K, V, 3) posed hands in the same frame; hand_faces: (F, 3) int; up: (3,)
    table normal; toward_sensor: (3,) from the object toward the sensor (for a camera-frame
    scene: minus the object's centroid); plane_offset: d of the table plane up·x + d = 0, for
    the table square (None: no square, the table points only); obstacle_points: (P, 3) the
    other things on the table, drawn in ``OBSTACLE_POINTS_RGB`` near the object (None: none).
    Returns a (height, width, 3)
    uint8 image: the two views (``VIEW_CAPTIONS``) each width/2 wide above a legend strip.
    """
    from PIL import Image, ImageDraw

    obj = np.asarray(object_points, dtype=np.float64).reshape(-1, 3)
    table = np.asarray(table_points, dtype=np.float64).reshape(-1, 3)
    hands = np.asarray(hand_vertices, dtype=np.float64)
    if len(obj) == 0:
        raise ValueError("grasp_views_image: no object points")
    if hands.ndim != 3 or hands.shape[-1] != 3:
        raise ValueError(f"hand_vertices must be (K, V, 3), got {hands.shape}")
    K = len(hands)
    up = np.asarray(up, dtype=np.float64)
    centre = obj.mean(axis=0)
    near = np.concatenate([obj, hands.reshape(-1, 3)]) if K else obj
    reach = max(float(np.linalg.norm(near - centre, axis=1).max()), 0.08)
    around = table[np.linalg.norm(table - centre, axis=1) <= 0.8 * reach]
    meshes = [RenderMesh(hands[k], hand_faces, (*grasp_color(k), 1.0)) for k in range(K)]
    if plane_offset is not None:
        tv, tf = table_patch(centre=centre, up=up, plane_offset=plane_offset, half_size=reach)
        meshes.append(RenderMesh(tv, tf, (*TABLE_RGB, 1.0)))
    points = [RenderPoints(obj, (*OBJECT_POINTS_RGB, 1.0), 0.002)]
    if len(around):
        points.append(RenderPoints(around, (*TABLE_POINTS_RGB, 1.0), 0.0015))
    if obstacle_points is not None:
        others = np.asarray(obstacle_points, dtype=np.float64).reshape(-1, 3)
        others = others[np.linalg.norm(others - centre, axis=1) <= reach]
        if len(others):
            points.append(RenderPoints(others, (*OBSTACLE_POINTS_RGB, 1.0), 0.002))
    panel_w, panel_h = width // 2, height - _LEGEND_PX
    canvas = Image.new("RGB", (width, height), (255, 255, 255))
    draw = ImageDraw.Draw(canvas)
    for i, direction in enumerate(view_directions(up=up, toward_sensor=toward_sensor)):
        image = render_meshes(
            meshes=meshes,
            point_clouds=points,
            view=View(direction=tuple(direction), up=tuple(up), margin=0.9, fov_deg=40.0),
            width=panel_w,
            height=panel_h,
        )
        canvas.paste(Image.fromarray(image), (i * panel_w, 0))
        draw.text((i * panel_w + 8, 4), f"view {i + 1}: {VIEW_CAPTIONS[i]}", fill=(0, 0, 0))
    draw.line([(panel_w, 0), (panel_w, panel_h)], fill=(200, 200, 200))
    # Legend: one swatch per grasp, as many per row as fit.
    slot = max(60, min(100, width // max(K, 1)))
    per_row = max(1, width // slot)
    rows = (K + per_row - 1) // per_row
    row_h = _LEGEND_PX // max(rows, 1)
    for k in range(K):
        r, c = divmod(k, per_row)
        x, y = 8 + c * slot, panel_h + 4 + r * row_h
        size = max(6, min(14, row_h - 4))
        rgb = tuple(int(round(255 * v)) for v in grasp_color(k))
        draw.rectangle([x, y, x + size, y + size], fill=rgb, outline=(0, 0, 0))
        draw.text((x + size + 4, y), f"grasp {k}", fill=(0, 0, 0))
    return np.asarray(canvas)
