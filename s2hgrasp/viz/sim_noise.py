"""Each grasp's simulation displacement before and after a small rigid shift of the hand
(``scripts/diagnose_sim_noise.py --plot``): one panel per method, one colour per shift length,
the diagonal where a grasp's displacement did not change and the 2 cm lines of "keeps the
object". Points off the diagonal across a 2 cm line are grasps whose verdict the shift changed.
Rendered with matplotlib's Agg backend (no display) and written atomically.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from s2hgrasp.viz import save_figure

__all__ = ["plot_shift_scatter"]


def plot_shift_scatter(
    *,
    before: Mapping[str, np.ndarray],
    after: Mapping[str, Mapping[float, np.ndarray]],
    path: str | Path,
    held_cm: float = 2.0,
) -> Path | None:
    """Write the PNG. before: method -> (G,) displacements (cm) as recorded; after: method ->
    {shift in mm -> (G,) displacements of the same grasps shifted}. Returns the path, or None
    when there is no method with grasps."""
    methods = [m for m, d in before.items() if len(d)]
    if not methods:
        return None
    for m in methods:
        for mm, d in after.get(m, {}).items():
            if np.shape(d) != np.shape(before[m]):
                raise ValueError(
                    f"{m}: {np.shape(d)} displacements after the {mm:g} mm shift for "
                    f"{np.shape(before[m])} before"
                )
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(
        1, len(methods), figsize=(4.2 * len(methods), 4.2), dpi=110, squeeze=False
    )
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    top = max(
        float(np.max(np.concatenate([before[m], *after.get(m, {}).values()]))) for m in methods
    )
    top = max(top * 1.05, 2 * held_cm)
    for ax, method in zip(axes[0], methods, strict=True):
        for i, (mm, d) in enumerate(sorted(after.get(method, {}).items())):
            ax.scatter(
                before[method], d, s=9, alpha=0.5, color=colours[i % len(colours)],
                linewidths=0, label=f"{mm:g} mm",
            )  # fmt: skip
        ax.plot([0, top], [0, top], color="black", lw=0.8)
        ax.axvline(held_cm, color="grey", lw=0.8, ls="--")
        ax.axhline(held_cm, color="grey", lw=0.8, ls="--")
        ax.set_xlim(0, top)
        ax.set_ylim(0, top)
        ax.set_aspect("equal")
        ax.set_title(f"{method} ({len(before[method])} grasps)", fontsize=9)
        ax.set_xlabel("displacement as recorded (cm)")
        ax.set_ylabel("displacement, hand shifted (cm)")
        ax.grid(alpha=0.3)
        if after.get(method):
            ax.legend(fontsize=8, loc="lower right", title="shift", title_fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
