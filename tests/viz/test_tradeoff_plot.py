"""The trade-off plot numbers its methods beside the markers and names them in the legend, so
that methods lying close to each other stay readable; methods without both numbers are left out."""

from __future__ import annotations

import math
from types import SimpleNamespace

import matplotlib.figure
from matplotlib.text import Annotation

from s2hgrasp.viz.tradeoff import plot_tradeoff


def _summary(volume: float, displacement: float) -> SimpleNamespace:
    return SimpleNamespace(penetration_volume_cm3=volume, displacement_mean_cm=displacement)


def test_markers_are_numbered_and_the_legend_names_the_numbers(tmp_path, monkeypatch):
    seen: dict[str, list[str]] = {}
    save = matplotlib.figure.Figure.savefig

    def capture(fig, *args, **kwargs):
        ax = fig.axes[0]
        seen["annotations"] = [c.get_text() for c in ax.get_children() if isinstance(c, Annotation)]
        seen["legend"] = [t.get_text() for t in ax.get_legend().get_texts()]
        return save(fig, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", capture)
    path = plot_tradeoff(
        summaries={
            "GC": _summary(6.79, 3.05),
            "no volume": _summary(math.nan, 1.0),
            "Ours, λ_pe 35": _summary(5.62, 2.52),
        },
        path=tmp_path / "t.png",
    )
    assert path is not None and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert seen["annotations"] == ["1", "2"]
    assert seen["legend"] == ["1  GC", "2  Ours, λ_pe 35"]


def test_no_plottable_method_writes_nothing(tmp_path):
    assert plot_tradeoff(summaries={"A": _summary(math.nan, 1.0)}, path=tmp_path / "t.png") is None
    assert not (tmp_path / "t.png").exists()
