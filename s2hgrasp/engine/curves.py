"""Training curves from a run's ``metrics.jsonl`` (see ``s2hgrasp.engine.logging``).

One PNG with a panel per loss term: the training curve (per log interval, against the
optimizer step) and the validation means (against the step at which they were taken), plus
panels for the learning rate and for any validation metric that is not a loss (the quick grasp
metrics: contact ratio, penetration depth). Loss panels use a log scale when every value is
positive.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from s2hgrasp.viz import save_figure

_SKIP = {"kind", "epoch", "step", "time_s", "samples_per_s"}


def _series(records: Sequence[dict[str, Any]], kind: str, key: str) -> tuple[list, list]:
    xs, ys = [], []
    for r in records:
        if r.get("kind") == kind and isinstance(r.get(key), (int, float)):
            xs.append(r["step"])
            ys.append(float(r[key]))
    return xs, ys


def plot_training_curves(
    records: Sequence[dict[str, Any]], *, out_path: str | Path, title: str = ""
) -> list[str]:
    """Draw the curves of ``records`` (read_log's output) into ``out_path`` (PNG), atomically.

    Returns the names of the panels drawn; raises ValueError when there is nothing to plot.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train_keys = [k for r in records if r.get("kind") == "train" for k in r if k not in _SKIP]
    terms = [k for k in dict.fromkeys(train_keys) if k != "lr"]
    val_keys = [k for r in records if r.get("kind") == "val" for k in r if k not in _SKIP]
    val_keys = list(dict.fromkeys(val_keys))
    extra = [k for k in val_keys if not (k.startswith("loss/") and k[5:] in terms)]
    panels = terms + (["lr"] if "lr" in train_keys else []) + extra
    if not panels:
        raise ValueError("the metrics log has no training or validation records to plot")

    cols = min(4, len(panels))
    rows = math.ceil(len(panels) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4 * cols, 3 * rows), squeeze=False)
    for ax, name in zip(axes.flat, panels, strict=False):
        if name in terms:
            xs, ys = _series(records, "train", name)
            ax.plot(xs, ys, lw=1, label="train")
            vx, vy = _series(records, "val", f"loss/{name}")
            if vx:
                ax.plot(vx, vy, "o-", ms=3, lw=1, label="val")
                ax.legend(fontsize=7)
            if ys and min(ys + vy) > 0:
                ax.set_yscale("log")
        elif name == "lr":
            xs, ys = _series(records, "train", "lr")
            ax.plot(xs, ys, lw=1)
            if ys and min(ys) > 0:
                ax.set_yscale("log")
        else:
            xs, ys = _series(records, "val", name)
            ax.plot(xs, ys, "o-", ms=3, lw=1, color="tab:green")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("step", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(panels) :]:
        ax.axis("off")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    save_figure(fig, out_path, dpi=110)
    return panels
