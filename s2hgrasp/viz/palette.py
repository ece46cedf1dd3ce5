"""Colours shared by every picture and viewer: one fixed qualitative colour per grasp.

``GRASP_PALETTE`` is matplotlib's "tab10" (Tableau's categorical palette) with its grey
replaced by a gold, so no grasp shares the grey of the table points or the near-black of the
object points; grasp k gets ``grasp_color(k)`` (the palette repeats after 10 grasps). The PNG of
``scripts/sample.py`` and its HTML viewer use the same colours, so grasp k looks the same in
both and matches ``grasp_00k.obj``.
"""

from __future__ import annotations

__all__ = [
    "GRASP_PALETTE",
    "OBJECT_POINTS_RGB",
    "OBSTACLE_POINTS_RGB",
    "TABLE_POINTS_RGB",
    "TABLE_RGB",
    "grasp_color",
]

RGB = tuple[float, float, float]


def _hex(code: str) -> RGB:
    return tuple(int(code[i : i + 2], 16) / 255.0 for i in (1, 3, 5))  # type: ignore[return-value]


GRASP_PALETTE: tuple[RGB, ...] = tuple(
    _hex(c)
    for c in (
        "#1f77b4",  # blue
        "#ff7f0e",  # orange
        "#2ca02c",  # green
        "#d62728",  # red
        "#9467bd",  # purple
        "#8c564b",  # brown
        "#e377c2",  # pink
        "#e6ab02",  # gold (in place of tab10's grey)
        "#bcbd22",  # olive
        "#17becf",  # cyan
    )
)
OBJECT_POINTS_RGB: RGB = (0.15, 0.15, 0.18)
TABLE_POINTS_RGB: RGB = (0.55, 0.55, 0.58)
TABLE_RGB: RGB = (0.9, 0.9, 0.91)  # the table surface under the points
OBSTACLE_POINTS_RGB: RGB = (0.68, 0.61, 0.55)  # a warm grey: the other things on the table


def grasp_color(k: int) -> RGB:
    """RGB in [0, 1] of grasp ``k`` (k ≥ 0; cycles through ``GRASP_PALETTE``)."""
    if k < 0:
        raise ValueError(f"grasp index must be >= 0, got {k}")
    return GRASP_PALETTE[k % len(GRASP_PALETTE)]
