"""MeshQuery against analytic answers and a brute-force point-triangle reference."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from s2hgrasp.geometry import MeshQuery


def brute_force_distance(mesh: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    """Exact unsigned distance: closest point on every triangle, keep the minimum."""
    tris = mesh.triangles
    out = np.empty(len(points))
    for i, p in enumerate(points):
        closest = trimesh.triangles.closest_point(tris, np.repeat(p[None], len(tris), axis=0))
        out[i] = np.linalg.norm(closest - p, axis=1).min()
    return out


def box_signed_distance(points: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Analytic signed distance of an axis-aligned box centred at the origin."""
    q = np.abs(points) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return outside + inside


def test_sphere_signed_distance_is_norm_minus_radius():
    radius = 0.05
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=radius)
    query = MeshQuery(sphere.vertices, sphere.faces)
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.08, 0.08, size=(3000, 3))
    sd = query.signed_distance(points)
    # the facets lie at most r(1 - cos(half edge angle)) ~ 1e-5 m inside the true sphere
    np.testing.assert_allclose(sd, np.linalg.norm(points, axis=1) - radius, atol=3e-5)
    clear = np.abs(np.linalg.norm(points, axis=1) - radius) > 1e-4  # off the facet band
    inside = np.linalg.norm(points, axis=1) < radius
    assert np.array_equal(query.contains(points)[clear], inside[clear])


def test_box_matches_analytic_and_brute_force():
    half = np.array([0.04, 0.025, 0.06])
    box = trimesh.creation.box(extents=2 * half)
    query = MeshQuery(box.vertices, box.faces)
    rng = np.random.default_rng(1)
    points = rng.uniform(-0.08, 0.08, size=(2000, 3))
    sd = query.signed_distance(points)
    np.testing.assert_allclose(sd, box_signed_distance(points, half), atol=1e-6)
    np.testing.assert_allclose(np.abs(sd[:100]), brute_force_distance(box, points[:100]), atol=1e-6)
    closest = query.closest_points(points[:100])
    np.testing.assert_allclose(
        np.linalg.norm(closest - points[:100], axis=1), np.abs(sd[:100]), atol=1e-6
    )
    # closest points lie on the surface
    np.testing.assert_allclose(query.distance(closest), 0.0, atol=1e-6)


def test_contains_on_grid_aligned_with_box_edges():
    """Grid points collinear with box edges and face diagonals are where single-ray parity
    tests go wrong; points exactly on the surface are left out (either answer is fine)."""
    half = 0.05
    box = trimesh.creation.box(extents=(2 * half,) * 3)
    query = MeshQuery(box.vertices, box.faces)
    axis = np.arange(-0.07, 0.0701, 0.005)
    grid = np.stack(np.meshgrid(axis, axis, axis, indexing="ij"), axis=-1).reshape(-1, 3)
    on_surface = np.isclose(np.abs(grid).max(axis=1), half, atol=1e-9)
    inside = np.abs(grid).max(axis=1) < half
    got = query.contains(grid)
    assert np.array_equal(got[~on_surface], inside[~on_surface])


def test_nonconvex_torus_matches_trimesh_contains():
    torus = trimesh.creation.torus(major_radius=0.04, minor_radius=0.015)
    query = MeshQuery(torus.vertices, torus.faces)
    rng = np.random.default_rng(2)
    points = rng.uniform(-0.06, 0.06, size=(3000, 3))
    points[:, 2] *= 0.4
    # analytic torus distance, away from the faceted surface band
    ring = np.linalg.norm(points[:, :2], axis=1) - 0.04
    analytic = np.hypot(ring, points[:, 2]) - 0.015
    clear = np.abs(analytic) > 1e-3
    got = query.contains(points)
    assert np.array_equal(got[clear], (analytic < 0)[clear])
    assert np.array_equal(got[clear], torus.contains(points[clear]))


def test_far_from_origin_keeps_precision():
    """Camera-frame coordinates (metres away from the origin) give the same answers."""
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.03)
    offset = np.array([0.4, -0.3, 1.7])
    rng = np.random.default_rng(3)
    points = rng.uniform(-0.05, 0.05, size=(500, 3))
    near = MeshQuery(sphere.vertices, sphere.faces).signed_distance(points)
    far = MeshQuery(sphere.vertices + offset, sphere.faces).signed_distance(points + offset)
    np.testing.assert_allclose(far, near, atol=1e-7)


def test_empty_query_and_bad_input():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    query = MeshQuery(box.vertices, box.faces)
    assert query.signed_distance(np.zeros((0, 3))).shape == (0,)
    assert query.contains(np.zeros((0, 3))).shape == (0,)
    with pytest.raises(ValueError, match="shape"):
        query.contains(np.zeros((4, 2)))
    with pytest.raises(ValueError, match="NaN"):
        query.distance(np.full((1, 3), np.nan))
    with pytest.raises(ValueError, match="faces index"):
        MeshQuery(box.vertices, box.faces + 100)
    with pytest.raises(ValueError, match="odd"):
        MeshQuery(box.vertices, box.faces, nsamples=2)
