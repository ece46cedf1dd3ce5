"""Flying pixels: only depth-edge pixels change, each to a depth between the edge's two sides."""

import numpy as np
import pytest

from s2hgrasp.scenes.sensor import add_flying_pixels


def _step(near=0.5, far=0.8, rows=8, cols=20, at=10):
    depth = np.full((rows, cols), far, dtype=np.float32)
    depth[:, :at] = near
    return depth


def test_every_edge_pixel_moves_between_the_two_surfaces_and_nothing_else_moves():
    depth = _step()
    out = add_flying_pixels(depth, probability=1.0, rng=np.random.default_rng(0))
    changed = out != depth
    assert changed[:, [9, 10]].all()  # the two columns on either side of the step
    assert not changed[:, :9].any() and not changed[:, 11:].any()
    assert np.all((out[:, 9] > 0.5) & (out[:, 9] < 0.8))  # the near side pulled back
    assert np.all((out[:, 10] > 0.5) & (out[:, 10] < 0.8))  # the far side pulled forward


def test_a_smooth_slope_and_missing_pixels_have_no_edge():
    ramp = (0.5 + 0.005 * np.arange(30, dtype=np.float32))[None].repeat(6, axis=0)  # 5 mm/pixel
    np.testing.assert_array_equal(
        add_flying_pixels(ramp, probability=1.0, rng=np.random.default_rng(0)), ramp
    )
    holes = _step()
    holes[:, 10:] = np.inf  # no return beyond the object: no partner to mix with
    out = add_flying_pixels(holes, probability=1.0, rng=np.random.default_rng(0))
    np.testing.assert_array_equal(out, holes)


def test_probability_is_the_share_of_edge_pixels_hit():
    depth = _step(rows=2000)
    out = add_flying_pixels(depth, probability=0.3, rng=np.random.default_rng(1))
    share = (out[:, [9, 10]] != depth[:, [9, 10]]).mean()
    assert share == pytest.approx(0.3, abs=0.03)


def test_seeded_and_validated():
    depth = _step()
    a = add_flying_pixels(depth, probability=0.5, rng=np.random.default_rng(3))
    b = add_flying_pixels(depth, probability=0.5, rng=np.random.default_rng(3))
    c = add_flying_pixels(depth, probability=0.5, rng=np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    np.testing.assert_array_equal(
        add_flying_pixels(depth, probability=0.0, rng=np.random.default_rng(0)), depth
    )
    with pytest.raises(ValueError, match="probability"):
        add_flying_pixels(depth, probability=1.5, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="min_jump"):
        add_flying_pixels(depth, probability=0.5, rng=np.random.default_rng(0), min_jump=0.0)
    with pytest.raises(ValueError, match=r"\(H, W\)"):
        add_flying_pixels(depth[0], probability=0.5, rng=np.random.default_rng(0))
