"""The shift scatter of diagnose_sim_noise.py: one panel per method, a PNG written atomically,
nothing for no grasps, a clear error for arrays that do not pair up."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from s2hgrasp.viz.sim_noise import plot_shift_scatter


def test_one_panel_per_method_side_by_side(tmp_path):
    rng = np.random.default_rng(0)
    d = rng.uniform(0, 10, 50)
    one = plot_shift_scatter(before={"A": d}, after={"A": {0.5: d + 0.1}}, path=tmp_path / "1.png")
    two = plot_shift_scatter(
        before={"A": d, "B": d[:20]},
        after={"A": {0.5: d, 3.0: d[::-1]}, "B": {0.5: d[:20]}},
        path=tmp_path / "2.png",
    )
    h1, w1 = mpimg.imread(one).shape[:2]
    h2, w2 = mpimg.imread(two).shape[:2]
    assert h1 == h2 and w2 == pytest.approx(2 * w1, rel=0.02)  # panels of one size, in a row
    assert sorted(p.name for p in tmp_path.iterdir()) == ["1.png", "2.png"]  # no temporaries


def test_nothing_to_draw_and_mismatched_grasps(tmp_path):
    assert plot_shift_scatter(before={"A": np.zeros(0)}, after={}, path=tmp_path / "x.png") is None
    assert not (tmp_path / "x.png").exists()
    with pytest.raises(ValueError, match="after the 1 mm shift"):
        plot_shift_scatter(
            before={"A": np.zeros(3)}, after={"A": {1.0: np.zeros(2)}}, path=tmp_path / "y.png"
        )
