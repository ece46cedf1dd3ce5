"""The penetration-volume vs displacement trade-off plot (the S2HGrasp paper's Fig. 4).

Each method is one large marker at (mean penetration volume in cm³, mean simulation
displacement in cm), numbered beside it and named in the legend by that number (full names
beside the markers overlap when two methods lie close); its per-category means are small
markers of the same colour. A grasp that is both stable and clean lies near the origin, which
is how the paper reads the figure.
Rendered with matplotlib's Agg backend (no display) and written atomically.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from s2hgrasp.viz import save_figure

__all__ = ["plot_tradeoff"]


def _finite(*values: float) -> bool:
    return all(v is not None and math.isfinite(float(v)) for v in values)


def plot_tradeoff(
    *,
    summaries: dict[str, Any],
    by_category: dict[str, dict[str, Any]] | None = None,
    path: str | Path,
    title: str = "Penetration volume vs. simulation displacement",
) -> Path | None:
    """Write the plot as PNG. summaries: method -> ``MethodSummary`` (fields
    ``penetration_volume_cm3``, ``displacement_mean_cm``); by_category: category -> method ->
    summary, or None. Returns the path, or None when no method has both numbers."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = {
        m: (s.penetration_volume_cm3, s.displacement_mean_cm)
        for m, s in summaries.items()
        if _finite(s.penetration_volume_cm3, s.displacement_mean_cm)
    }
    if not points:
        return None
    fig, ax = plt.subplots(figsize=(5.5, 4.5), dpi=120)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (method, (vol, disp)) in enumerate(points.items()):
        colour = colours[i % len(colours)]
        if by_category:
            cat = [
                (per[method].penetration_volume_cm3, per[method].displacement_mean_cm)
                for per in by_category.values()
                if method in per
                and _finite(per[method].penetration_volume_cm3, per[method].displacement_mean_cm)
            ]
            if cat:
                xs, ys = zip(*cat, strict=True)
                ax.scatter(xs, ys, s=14, color=colour, alpha=0.35, linewidths=0)
        number = str(i + 1)
        ax.scatter(
            [vol],
            [disp],
            s=90,
            color=colour,
            edgecolors="black",
            label=f"{number}  {method}",
            zorder=3,
        )
        ax.annotate(
            number,
            (vol, disp),
            textcoords="offset points",
            xytext=(6, 6),
            fontsize=9,
            fontweight="bold",
        )
    ax.set_xlabel("penetration volume (cm³) ↓")
    ax.set_ylabel("simulation displacement (cm) ↓")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return save_figure(fig, path)
