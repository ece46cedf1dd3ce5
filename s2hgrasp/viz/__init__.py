"""Headless pictures (PNG) and self-contained HTML viewers."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from s2hgrasp.io import atomic_path

__all__ = ["save_figure"]


def save_figure(fig: Any, path: str | Path, *, dpi: int | None = None) -> Path:
    """Write a matplotlib figure as PNG through a temporary name (``s2hgrasp.io.atomic_path``),
    so a killed job never leaves half a picture, and close it. Returns ``path``."""
    import matplotlib.pyplot as plt

    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi)
    finally:
        plt.close(fig)
    return path
