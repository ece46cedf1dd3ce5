"""Solid-modelling helpers for the procedural object families, on top of manifold3d.

Every helper returns a ``manifold3d.Manifold`` (a closed, oriented 2-manifold by
construction), so unions and differences of them stay watertight. The families in
``library.py`` combine:

- ``revolve_profile`` / ``solid_profile`` / ``shell_profile``: surfaces of revolution about z
  from an (r, z) outline (bottles, cups, bowls, bulbs);
- ``sweep_tube``: a tube of circular or elliptic section along a 3-D polyline, with a radius
  that may vary along it (mug handles, bananas, spouts);
- ``rounded_slab`` / ``rounded_box``: boxes with rounded vertical corners and edges, as the
  convex hull of corner rings (phones, staplers, handles);
- ``extrude_polygon``: a 2-D outline extruded along z (blades, wrenches);
- ``union`` / ``difference`` and rigid transforms with angles in radians;
- ``manifold_to_arrays``: float64 vertices / int64 faces in a canonical order, so that the same
  construction always gives byte-identical arrays.

Lengths are metres. manifold3d takes angles in degrees in ``rotate``/``revolve``; the helpers
here take radians and build the matrices themselves. manifold3d's default tessellation depends
on a minimum edge length of 1 unit (meaningless in metres), so every curved primitive here
takes an explicit segment count.
"""

from __future__ import annotations

import numpy as np
from manifold3d import CrossSection, Manifold, Mesh64, OpType


class GeometryError(RuntimeError):
    """A construction step produced an empty or invalid solid (a bug in a family)."""


def _check(solid: Manifold, what: str) -> Manifold:
    if solid.is_empty():
        raise GeometryError(f"{what} produced an empty solid (status {solid.status()})")
    return solid


def _ccw(polygon: np.ndarray) -> np.ndarray:
    """Return the polygon with counter-clockwise orientation (positive area)."""
    x, y = polygon[:, 0], polygon[:, 1]
    area2 = float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))
    return polygon if area2 > 0 else polygon[::-1]


def _dedupe(polygon: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    """Drop consecutive (and closing) duplicate points of a polygon."""
    keep = np.ones(len(polygon), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(polygon, axis=0), axis=1) > tol
    polygon = polygon[keep]
    if len(polygon) > 1 and np.linalg.norm(polygon[0] - polygon[-1]) <= tol:
        polygon = polygon[:-1]
    return polygon


def cross_section(polygon: np.ndarray) -> CrossSection:
    """A 2-D region from one simple polygon.

    polygon: (K, 2) float, either orientation, not closed (first != last).
    """
    polygon = _ccw(_dedupe(np.asarray(polygon, dtype=np.float64)))
    return CrossSection([np.ascontiguousarray(polygon)])


def revolve_profile(profile: np.ndarray, *, segments: int) -> Manifold:
    """Solid of revolution about the z axis.

    profile: (K, 2) float, a simple closed polygon in the (r, z) half-plane, r >= 0; points on
        r = 0 lie on the axis. segments: number of facets around the axis.
    """
    profile = np.asarray(profile, dtype=np.float64).copy()
    profile[:, 0] = np.maximum(profile[:, 0], 0.0)
    return _check(cross_section(profile).revolve(segments), "revolve")


def solid_profile(r: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Closed (r, z) polygon of a solid whose outer radius at height z[i] is r[i].

    r, z: (K,) float, z increasing. The polygon runs up the outside and closes along the axis.
    """
    outline = np.stack([np.asarray(r, dtype=np.float64), np.asarray(z, dtype=np.float64)], 1)
    return np.concatenate([[[0.0, z[0]]], outline, [[0.0, z[-1]]]])


def shell_profile(outer: np.ndarray, inner: np.ndarray, *, rim_segments: int = 6) -> np.ndarray:
    """Closed (r, z) polygon of an open vessel with a rounded rim.

    outer: (K, 2) float, the outside from the axis at the bottom up to the rim's outer edge.
    inner: (L, 2) float, the inside from the rim's inner edge down to the axis (cavity floor).
    The rim is a half circle joining outer[-1] and inner[0], bulging upwards.
    """
    outer = np.asarray(outer, dtype=np.float64)
    inner = np.asarray(inner, dtype=np.float64)
    a, b = outer[-1], inner[0]
    centre = 0.5 * (a + b)
    radius = 0.5 * float(np.linalg.norm(a - b))
    start = float(np.arctan2(*(a - centre)[::-1]))
    angles = start + np.linspace(0.0, np.pi, rim_segments + 1)[1:-1]
    rim = centre + radius * np.stack([np.cos(angles), np.sin(angles)], 1)
    return np.concatenate([outer, rim, inner])


def _rotation_minimizing_frames(path: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Tangents and two normals along a polyline by parallel transport (no twisting)."""
    seg = np.diff(path, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    tangents = np.empty_like(path)
    tangents[0], tangents[-1] = seg[0], seg[-1]
    mid = seg[:-1] + seg[1:]
    tangents[1:-1] = mid / np.linalg.norm(mid, axis=1, keepdims=True)
    helper = np.array([0.0, 0.0, 1.0])
    if abs(float(np.dot(helper, tangents[0]))) > 0.9:
        helper = np.array([0.0, 1.0, 0.0])
    normal = np.cross(tangents[0], helper)
    normal /= np.linalg.norm(normal)
    normals = np.empty_like(path)
    normals[0] = normal
    for i in range(1, len(path)):
        n = normals[i - 1] - np.dot(normals[i - 1], tangents[i]) * tangents[i]
        normals[i] = n / np.linalg.norm(n)
    binormals = np.cross(tangents, normals)
    return tangents, normals, binormals


def sweep_tube(
    path: np.ndarray,
    *,
    radius: float | np.ndarray,
    segments: int,
    aspect: float = 1.0,
    up: np.ndarray | None = None,
) -> Manifold:
    """A closed tube around a polyline, with flat end caps.

    path: (K, 3) float, K >= 2 points; consecutive points distinct, bends gentle compared with
        the radius (a sharper bend self-intersects, which the manifold check rejects).
    radius: scalar or (K,) float, the section's first semi-axis at each point.
    aspect: second semi-axis / first semi-axis (1 = circular section).
    up: optional (3,) direction the first semi-axis should face (projected per point);
        default: parallel transport from an arbitrary start normal.
    """
    path = np.asarray(path, dtype=np.float64)
    k = len(path)
    radii = np.broadcast_to(np.asarray(radius, dtype=np.float64), (k,))
    tangents, normals, binormals = _rotation_minimizing_frames(path)
    if up is not None:
        up = np.asarray(up, dtype=np.float64)
        normals = up - (tangents @ up)[:, None] * tangents
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
        binormals = np.cross(tangents, normals)
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    c, s = np.cos(angles), np.sin(angles)
    rings = (
        path[:, None, :]
        + radii[:, None, None] * c[None, :, None] * normals[:, None, :]
        + (aspect * radii)[:, None, None] * s[None, :, None] * binormals[:, None, :]
    )  # (K, S, 3)
    verts = np.concatenate([rings.reshape(-1, 3), path[[0, -1]]])
    start_cap, end_cap = k * segments, k * segments + 1
    ring = np.arange(segments)
    nxt = (ring + 1) % segments
    faces = []
    for i in range(k - 1):
        a, b = i * segments + ring, i * segments + nxt
        a2, b2 = a + segments, b + segments
        faces.append(np.stack([a, b, b2], 1))
        faces.append(np.stack([a, b2, a2], 1))
    faces.append(np.stack([np.full(segments, start_cap), nxt, ring], 1))
    last = (k - 1) * segments
    faces.append(np.stack([np.full(segments, end_cap), last + ring, last + nxt], 1))
    tris = np.concatenate(faces).astype(np.uint64)
    solid = Manifold(Mesh64(vert_properties=np.ascontiguousarray(verts), tri_verts=tris))
    solid = _check(solid, "sweep_tube")
    if solid.volume() < 0:  # ring orientation depends on the frame's handedness
        tris = tris[:, ::-1].copy()
        solid = _check(
            Manifold(Mesh64(vert_properties=np.ascontiguousarray(verts), tri_verts=tris)),
            "sweep_tube",
        )
    return solid


def rounded_slab(
    size: tuple[float, float, float],
    *,
    corner_radius: float,
    edge_radius: float,
    segments: int = 16,
    edge_segments: int = 4,
) -> Manifold:
    """Box centred at the origin with rounded vertical corners and rounded top/bottom edges.

    size: (x, y, z) extents in metres. corner_radius: radius of the four vertical corners in
    plan view; edge_radius (<= corner_radius, <= z/2): radius of the rounded horizontal edges.
    Built as the convex hull of one torus-like ring per corner.
    """
    sx, sy, sz = (0.5 * float(v) for v in size)
    rc = min(corner_radius, sx, sy)
    re = min(edge_radius, rc, sz)
    theta = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    phi = np.linspace(0.0, 0.5 * np.pi, edge_segments + 1)
    points = []
    for cx in (sx - rc, -(sx - rc)):
        for cy in (sy - rc, -(sy - rc)):
            for top in (1.0, -1.0):
                rho = (rc - re) + re * np.cos(phi)  # (P,)
                zz = top * ((sz - re) + re * np.sin(phi))
                px = cx + rho[:, None] * np.cos(theta)[None, :]
                py = cy + rho[:, None] * np.sin(theta)[None, :]
                pz = np.broadcast_to(zz[:, None], px.shape)
                points.append(np.stack([px, py, pz], -1).reshape(-1, 3))
    return _check(Manifold.hull_points(np.concatenate(points)), "rounded_slab")


def rounded_box(size: tuple[float, float, float], *, radius: float, segments: int = 12) -> Manifold:
    """Box centred at the origin with every edge rounded by ``radius``."""
    return rounded_slab(
        size,
        corner_radius=radius,
        edge_radius=radius,
        segments=segments,
        edge_segments=max(2, segments // 4),
    )


def ellipsoid(radii: tuple[float, float, float], *, segments: int) -> Manifold:
    """Ellipsoid centred at the origin with semi-axes ``radii`` (metres)."""
    return _check(Manifold.sphere(1.0, segments).scale(tuple(radii)), "sphere")


def cylinder(
    *, length: float, radius: float, segments: int, radius_top: float | None = None
) -> Manifold:
    """Cylinder (or frustum) along z, centred at the origin."""
    top = radius if radius_top is None else radius_top
    # Positional: manifold3d 3.x names this argument circular_segments, 4.x quality.
    solid = Manifold.cylinder(length, radius, top, segments, True)
    return _check(solid, "cylinder")


def extrude_polygon(
    polygon: np.ndarray | CrossSection, *, thickness: float, centered: bool = True
) -> Manifold:
    """A 2-D outline in the xy plane extruded along z by ``thickness`` (centred on z = 0)."""
    section = polygon if isinstance(polygon, CrossSection) else cross_section(polygon)
    solid = _check(section.extrude(thickness), "extrude")
    return solid.translate((0.0, 0.0, -0.5 * thickness)) if centered else solid


def hull(parts: list[Manifold]) -> Manifold:
    """Convex hull of several solids."""
    return _check(Manifold.batch_hull(parts), "hull")


def union(parts: list[Manifold]) -> Manifold:
    """Boolean union of several solids."""
    return _check(Manifold.batch_boolean(parts, OpType.Add), "union")


def difference(solid: Manifold, cutters: list[Manifold]) -> Manifold:
    """``solid`` minus every cutter."""
    return _check(Manifold.batch_boolean([solid, *cutters], OpType.Subtract), "difference")


def rotation_matrix(axis: str | np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about ``axis`` ("x", "y", "z" or a vector)."""
    if isinstance(axis, str):
        axis = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}[axis]
    u = np.asarray(axis, dtype=np.float64)
    u = u / np.linalg.norm(u)
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


def rotated(solid: Manifold, axis: str | np.ndarray, angle: float) -> Manifold:
    """``solid`` rotated by ``angle`` radians about ``axis`` through the origin."""
    matrix = np.zeros((3, 4))
    matrix[:, :3] = rotation_matrix(axis, angle)
    return solid.transform(matrix)


def canonical_order(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same mesh with unreferenced vertices dropped and everything in a canonical order.

    Vertices are sorted lexicographically (x, then y, then z), each face is rotated so that its
    smallest index comes first (orientation kept), and faces are sorted; so the arrays depend
    only on the geometry, not on manifold3d's internal (possibly parallel) ordering.
    """
    used = np.unique(faces)
    verts = np.asarray(vertices, dtype=np.float64)[used]
    faces = np.searchsorted(used, np.asarray(faces, dtype=np.int64))
    order = np.lexsort((verts[:, 2], verts[:, 1], verts[:, 0]))
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    verts = np.ascontiguousarray(verts[order])
    faces = rank[faces]
    shift = np.argmin(faces, axis=1)
    idx = (np.arange(3)[None, :] + shift[:, None]) % 3
    faces = np.take_along_axis(faces, idx, axis=1)
    faces = np.ascontiguousarray(faces[np.lexsort((faces[:, 2], faces[:, 1], faces[:, 0]))])
    return verts, faces


def manifold_to_arrays(solid: Manifold) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (V, 3) float64 and faces (F, 3) int64 of a solid, in ``canonical_order``."""
    mesh = _check(solid, "export").to_mesh64()
    verts = np.asarray(mesh.vert_properties, dtype=np.float64)[:, :3]
    return canonical_order(verts, np.asarray(mesh.tri_verts, dtype=np.int64))


def triangle_heights(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) smallest altitude of each triangle (2 * area / longest edge), metres."""
    tri = vertices[faces]
    longest = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2).max(axis=1)
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return area2 / np.maximum(longest, 1e-300)


def _flip_edge(faces: np.ndarray, t: int, vertices: np.ndarray) -> bool:
    """Flip the longest edge of triangle t with its neighbour; False when not allowed."""
    a_i, b_i, c_i = faces[t]
    tri = vertices[faces[t]]
    lengths = np.linalg.norm(tri[[1, 2, 0]] - tri, axis=1)  # edges ab, bc, ca
    k = int(np.argmax(lengths))
    a, b, c = np.roll(np.array([a_i, b_i, c_i]), -k)
    # the neighbour holds the directed edge b -> a
    has_b_a = ((faces == b) & (np.roll(faces, -1, axis=1) == a)).any(axis=1)
    (nbr,) = np.nonzero(has_b_a)
    if len(nbr) != 1:
        return False
    n = int(nbr[0])
    d = int(faces[n][~np.isin(faces[n], (a, b))][0])
    edge_cd = (np.isin(faces, (c, d)).sum(axis=1) == 2).any()
    if edge_cd or c == d:
        return False
    new = np.array([[a, d, c], [d, b, c]])
    normal_old = np.cross(vertices[b] - vertices[d], vertices[a] - vertices[d])  # of (d, b, a)
    for tri_new in new:
        p = vertices[tri_new]
        if np.dot(np.cross(p[1] - p[0], p[2] - p[0]), normal_old) <= 0:
            return False  # would fold over
    faces[t], faces[n] = new
    return True


def _collapse_edge(faces: np.ndarray, t: int, vertices: np.ndarray) -> np.ndarray | None:
    """Collapse the shortest edge of triangle t; the new faces, or None when not allowed."""
    tri = vertices[faces[t]]
    lengths = np.linalg.norm(tri[[1, 2, 0]] - tri, axis=1)
    k = int(np.argmin(lengths))
    u, v = int(faces[t][k]), int(faces[t][(k + 1) % 3])
    with_u = np.isin(faces, u).any(axis=1)
    with_v = np.isin(faces, v).any(axis=1)
    ring_u = set(np.unique(faces[with_u]).tolist()) - {u}
    ring_v = set(np.unique(faces[with_v]).tolist()) - {v}
    both = with_u & with_v
    opposite = set(np.unique(faces[both]).tolist()) - {u, v}
    if (ring_u & ring_v) != opposite or both.sum() != 2:
        return None  # link condition fails: collapsing would pinch the surface
    out = faces[~both].copy()
    out[out == v] = u
    return out


def remove_slivers(
    vertices: np.ndarray, faces: np.ndarray, *, min_height: float = 1e-7, max_steps: int = 200
) -> tuple[np.ndarray, np.ndarray]:
    """Remove needle and cap triangles (altitude < min_height) from a closed manifold mesh.

    Booleans leave a few such slivers where an intersection curve passes next to a vertex; code
    that drops "degenerate" faces (trimesh's ``process``) would then open the surface. A needle
    (an edge under 10 µm) is removed by collapsing that edge when the link condition holds; a
    cap (a vertex next to the opposite edge) by flipping that edge. The surface stays closed
    and consistently wound; vertices move by at most the collapsed edge length.
    vertices: (V, 3) float; faces: (F, 3) int. Returns new arrays (unreferenced vertices kept).
    """
    faces = np.array(faces, dtype=np.int64, copy=True)
    for _ in range(max_steps):
        heights = triangle_heights(vertices, faces)
        bad = np.nonzero(heights < min_height)[0]
        if not len(bad):
            break
        progressed = False
        for t in bad[np.argsort(heights[bad])]:
            tri = vertices[faces[t]]
            shortest = float(np.linalg.norm(tri[[1, 2, 0]] - tri, axis=1).min())
            if shortest < 1e-5:
                collapsed = _collapse_edge(faces, int(t), vertices)
                if collapsed is not None:
                    faces, progressed = collapsed, True
                    break
            if _flip_edge(faces, int(t), vertices):
                progressed = True
                break
        if not progressed:
            break
    return vertices, faces


def smoothstep(t: np.ndarray | float) -> np.ndarray:
    """3t² − 2t³ on [0, 1], clamped outside: a C¹ blend from 0 to 1."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def inner_curve(outer: np.ndarray, *, wall: float, top_z: float, floor_z: float) -> np.ndarray:
    """Inside of a vessel wall of thickness ``wall`` along an outer (r, z) curve.

    outer: (K, 2) float, the outer surface from bottom to rim, z (mostly) increasing.
    Each point is pushed ``wall`` along the curve's inward normal (left of the direction of
    travel; mitred at corners, so straight walls stay exactly ``wall`` thick); the result is
    cut to floor_z <= z <= top_z and closed onto the axis at floor_z.
    Returns (L, 2) from the rim (z = top_z) down to (0, floor_z), as ``shell_profile`` wants.
    """
    outer = np.asarray(outer, dtype=np.float64)
    seg = np.diff(outer, axis=0)
    seg_n = np.stack([-seg[:, 1], seg[:, 0]], 1) / np.linalg.norm(seg, axis=1, keepdims=True)
    normals = np.empty_like(outer)
    normals[0], normals[-1] = seg_n[0], seg_n[-1]
    mid = seg_n[:-1] + seg_n[1:]
    mid /= np.linalg.norm(mid, axis=1, keepdims=True)
    # mitre: at a corner the bisector must go 1 / cos(half angle) further to keep the wall
    normals[1:-1] = mid / np.clip(np.sum(mid * seg_n[1:], axis=1), 1.0 / 3.0, 1.0)[:, None]
    pts = outer + wall * normals
    z = pts[:, 1]

    def crossing(level: float, above: bool) -> int:
        hits = np.nonzero(z > level if above else z >= level)[0]
        return int(hits[0]) if len(hits) else len(z)

    lo = crossing(floor_z, above=False)
    hi = crossing(top_z, above=True)
    if lo >= hi:
        raise GeometryError("inner_curve: the floor lies above the rim")
    if lo == 0:  # the offset curve starts above the floor: its first point is the floor
        start, body = pts[0], pts[1:hi]
    else:
        a, b = pts[lo - 1], pts[lo]
        start = a + (b - a) * (floor_z - a[1]) / (b[1] - a[1])
        body = pts[lo:hi]
    if hi < len(pts):
        a, b = pts[hi - 1], pts[hi]
        end = a + (b - a) * (top_z - a[1]) / (b[1] - a[1])
        body = np.concatenate([body, [end]])
    curve = np.concatenate([[start], body])
    curve[:, 0] = np.maximum(curve[:, 0], 0.0)
    return np.concatenate([curve[::-1], [[0.0, float(start[1])]]])
