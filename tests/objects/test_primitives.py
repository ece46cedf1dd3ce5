"""Solid-modelling helpers against closed-form volumes, and the sliver repair on built cases."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from s2hgrasp.objects.primitives import (
    canonical_order,
    inner_curve,
    manifold_to_arrays,
    remove_slivers,
    revolve_profile,
    rounded_box,
    shell_profile,
    sweep_tube,
    triangle_heights,
)


def _polygon_area(n: int, r: float) -> float:
    return 0.5 * n * r * r * np.sin(2 * np.pi / n)


def _closed(faces: np.ndarray) -> bool:
    edges = faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    directed = {tuple(e) for e in edges.tolist()}
    return len(directed) == len(edges) and all((b, a) in directed for a, b in directed)


def _volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    return float(trimesh.Trimesh(vertices=vertices, faces=faces, process=False).volume)


def test_straight_tube_is_a_prism() -> None:
    path = np.array([[0.0, 0, 0], [0.05, 0, 0], [0.1, 0, 0]])
    solid = sweep_tube(path, radius=0.01, segments=12)
    assert solid.volume() == pytest.approx(_polygon_area(12, 0.01) * 0.1, rel=1e-9)
    elliptic = sweep_tube(path, radius=0.01, segments=12, aspect=0.5)
    assert elliptic.volume() == pytest.approx(0.5 * solid.volume(), rel=1e-9)


def test_bent_tube_closed_with_positive_volume() -> None:
    t = np.linspace(0, np.pi, 30)
    path = np.stack([0.05 * np.cos(t), np.zeros_like(t), 0.05 * np.sin(t)], 1)
    verts, faces = manifold_to_arrays(sweep_tube(path, radius=0.006, segments=16))
    mesh = trimesh.Trimesh(vertices=verts, faces=faces, process=False)
    assert mesh.is_watertight and mesh.volume > 0
    # Pappus: half a torus, within the polygonal approximation
    assert mesh.volume == pytest.approx(np.pi * 0.05 * np.pi * 0.006**2, rel=0.03)


def test_revolved_rectangle_and_cup_volumes() -> None:
    n, r, h = 64, 0.03, 0.1
    cyl = revolve_profile(np.array([[0, 0], [r, 0], [r, h], [0, h]]), segments=n)
    assert cyl.volume() == pytest.approx(_polygon_area(n, r) * h, rel=1e-6)
    outer = np.array([[0.0, 0.0], [r, 0.0], [r, h]])
    wall, floor = 0.004, 0.006
    inner = inner_curve(outer, wall=wall, top_z=h, floor_z=floor)
    np.testing.assert_allclose(inner[0], [r - wall, h])  # the rim, inside
    np.testing.assert_allclose(inner[-1], [0.0, floor])  # the cavity floor, on the axis
    cup = revolve_profile(shell_profile(outer, inner, rim_segments=8), segments=n)
    cavity = _polygon_area(n, r - wall) * (h - floor)
    rim = np.pi * (wall / 2) ** 2 / 2 * 2 * np.pi * (r - wall / 2)  # half torus on the rim
    assert cup.volume() == pytest.approx(_polygon_area(n, r) * h - cavity + rim, rel=0.01)


def test_rounded_box_between_inscribed_and_full_box() -> None:
    size, radius = (0.1, 0.06, 0.04), 0.01
    vol = rounded_box(size, radius=radius, segments=16).volume()
    exact = (  # box with all edges and corners rounded: Steiner formula for the inner box
        (0.08 * 0.04 * 0.02)
        + 2 * radius * (0.08 * 0.04 + 0.08 * 0.02 + 0.04 * 0.02)
        + np.pi * radius**2 * (0.08 + 0.04 + 0.02)
        + 4 / 3 * np.pi * radius**3
    )
    assert 0.97 * exact < vol <= exact
    assert vol < np.prod(size)


def _unit_box() -> tuple[np.ndarray, np.ndarray]:
    box = trimesh.creation.box(extents=(1.0, 1.0, 1.0))
    return np.asarray(box.vertices, dtype=np.float64), np.asarray(box.faces, dtype=np.int64)


def _shared_edge(faces: np.ndarray) -> tuple[int, int, int, int, int, int]:
    """A face t1 = (a, b, c) and its neighbour t2 holding b -> a, with d opposite."""
    t1 = 0
    a, b, c = faces[t1]
    for t2, f in enumerate(faces):
        for k in range(3):
            if f[k] == b and f[(k + 1) % 3] == a:
                return t1, t2, int(a), int(b), int(c), int(f[(k + 2) % 3])
    raise AssertionError("no neighbour")


def test_cap_sliver_flipped_away() -> None:
    verts, faces = _unit_box()
    t1, _, a, b, c, _ = _shared_edge(faces)
    p = 0.5 * (verts[a] + verts[b]) + 1e-10 * (verts[c] - 0.5 * (verts[a] + verts[b]))
    verts = np.vstack([verts, p])
    q = len(verts) - 1
    faces = np.vstack([np.delete(faces, t1, axis=0), [[a, q, c], [q, b, c], [a, b, q]]])
    assert _closed(faces) and triangle_heights(verts, faces).min() < 1e-9
    v2, f2 = remove_slivers(verts, faces, min_height=1e-7)
    assert _closed(f2) and triangle_heights(v2, f2).min() > 1e-7
    assert _volume(v2, f2) == pytest.approx(1.0, abs=1e-8)


def test_needle_sliver_collapsed() -> None:
    verts, faces = _unit_box()
    t1, t2, a, b, c, d = _shared_edge(faces)
    # a vertex 1e-9 m from a, splitting the edge a-b between t1 and t2
    q_pos = verts[a] + 1e-9 * (verts[b] - verts[a])
    verts = np.vstack([verts, q_pos])
    q = len(verts) - 1
    keep = np.delete(faces, [t1, t2], axis=0)
    faces = np.vstack([keep, [[a, q, c], [q, b, c], [b, q, d], [q, a, d]]])
    assert _closed(faces) and triangle_heights(verts, faces).min() < 1e-8
    v2, f2 = remove_slivers(verts, faces, min_height=1e-7)
    v2, f2 = canonical_order(v2, f2)
    assert _closed(f2) and len(f2) == 12 and len(v2) == 8
    assert _volume(v2, f2) == pytest.approx(1.0, abs=1e-8)
