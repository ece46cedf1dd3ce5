"""The two-view grasp picture and the per-grasp palette (``s2hgrasp.viz.grasp_views``,
``s2hgrasp.viz.palette``): analytic view directions, the table square on the plane, and each
grasp drawn in its own colour in both views."""

from __future__ import annotations

import colorsys

import numpy as np
import pytest
import trimesh

from s2hgrasp.viz.grasp_views import grasp_views_image, table_patch, view_directions
from s2hgrasp.viz.palette import (
    GRASP_PALETTE,
    OBJECT_POINTS_RGB,
    OBSTACLE_POINTS_RGB,
    TABLE_POINTS_RGB,
    TABLE_RGB,
    grasp_color,
)


def _hue(rgb) -> float:
    return colorsys.rgb_to_hsv(*rgb)[0]


def test_palette_colours_are_distinct_and_cycle():
    hexes = {tuple(round(255 * c) for c in rgb) for rgb in GRASP_PALETTE}
    assert len(hexes) == len(GRASP_PALETTE) == 10
    for rgb in GRASP_PALETTE:  # every grasp colour is saturated; the scene's greys are not
        assert colorsys.rgb_to_hsv(*rgb)[1] > 0.4
    for grey in (OBJECT_POINTS_RGB, TABLE_POINTS_RGB, TABLE_RGB, OBSTACLE_POINTS_RGB):
        assert colorsys.rgb_to_hsv(*grey)[1] < 0.2
    assert grasp_color(0) == GRASP_PALETTE[0] and grasp_color(13) == GRASP_PALETTE[3]
    with pytest.raises(ValueError):
        grasp_color(-1)


def test_view_directions_are_the_documented_ones():
    up, toward = np.array([0.0, 0.0, 2.0]), np.array([3.0, 0.0, -1.0])
    a, b = view_directions(up=up, toward_sensor=toward)
    c, s = np.cos(np.radians(75)), np.sin(np.radians(75))
    ea = np.array([c, s, 0.45])  # x turned 75° about z (toward y), raised 0.45
    eb = np.array([-c, -s, 0.9])
    np.testing.assert_allclose(a, ea / np.linalg.norm(ea), atol=1e-12)
    np.testing.assert_allclose(b, eb / np.linalg.norm(eb), atol=1e-12)
    # Looking straight down still gives two finite views.
    a, b = view_directions(up=up, toward_sensor=np.array([0.0, 0.0, 1.0]))
    assert np.isfinite(a).all() and np.isfinite(b).all()


def test_table_patch_lies_on_the_plane_under_the_centre():
    n = np.array([0.0, -0.6, -0.8])  # a camera-frame table normal (unit)
    d = 0.4
    centre = np.array([0.05, 0.02, 0.5])
    v, f = table_patch(centre=centre, up=n, plane_offset=d, half_size=0.1)
    np.testing.assert_allclose(v @ n + d, -0.001, atol=1e-12)  # 1 mm below the plane
    foot = centre - (centre @ n + d + 0.001) * n
    np.testing.assert_allclose(v[:4].mean(0), foot, atol=1e-12)
    assert f.shape == (4, 3) and f.max() == 7


def test_each_grasp_appears_in_its_own_colour_in_both_views():
    box = trimesh.creation.box(extents=(0.03, 0.03, 0.03))
    hands = np.stack([box.vertices + [-0.05, 0.0, 0.03], box.vertices + [0.05, 0.0, 0.03]])
    rng = np.random.default_rng(0)
    obj = rng.normal(scale=0.01, size=(300, 3)) + [0.0, 0.0, 0.02]
    table = np.c_[rng.uniform(-0.1, 0.1, size=(300, 2)), np.zeros(300)]
    image = grasp_views_image(
        object_points=obj,
        table_points=table,
        hand_vertices=hands,
        hand_faces=np.asarray(box.faces),
        up=np.array([0.0, 0.0, 1.0]),
        toward_sensor=np.array([0.0, -1.0, 0.5]),
        plane_offset=0.0,
        width=400,
        height=300,
    )
    assert image.shape == (300, 400, 3) and image.dtype == np.uint8
    hsv = np.array([colorsys.rgb_to_hsv(*(p / 255.0)) for p in image.reshape(-1, 3)])
    hsv = hsv.reshape(300, 400, 3)
    saturated = hsv[..., 1] > 0.4
    for k in range(2):
        hue = _hue(grasp_color(k))
        near = saturated & (np.abs(hsv[..., 0] - hue) < 0.03)
        for panel in (slice(0, 200), slice(200, 400)):
            assert near[:260, panel].sum() > 50, (k, panel)  # the box of grasp k, shaded
    # The legend strip carries the exact palette colours.
    legend = {tuple(p) for p in image[260:].reshape(-1, 3)}
    for k in range(2):
        assert tuple(round(255 * c) for c in grasp_color(k)) in legend
