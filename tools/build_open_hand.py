"""Build the open procedural right hand asset (deterministic) and print what it measured.

    python tools/build_open_hand.py [--out s2hgrasp/hand/assets/open_hand_right.npz]

An offline tool, not part of the installed package: it rebuilds the shipped asset from its
design (``s2hgrasp.hand.open_hand``: the digits' skeleton, the asset type and its conventions),
and needs scikit-image (``pip install -e .[dev]``). ``tests/hand/test_open_hand_asset.py``
checks that a rebuild is identical to the shipped file, and uses the checks below on it.

Geometry: a signed distance field made of a rounded palm slab (a planar core region offset by
its half thickness), thenar and hypothenar ellipsoids, and tapered round cones for the
phalanges, combined with a smooth minimum (palm with eminences, palm with digits: this makes
the webbing and the first web space) while different fingers meet only through the palm, so
the finger gaps stay open at the flat pose. The field is meshed by marching cubes
(scikit-image) and decimated with open3d's quadric decimation to about 1000 vertices, then
checked to be watertight, consistently outward-oriented and free of self-intersections.

Skinning (``weights``, (V, 16)): each vertex belongs to the digit chain (polyline wrist →
joints → tip) it is nearest to; along that chain its weights are a smooth partition across
the joints (smoothstep ramps a few mm wide around each joint centre, palm before the first
joint). The digit's weights fade to the palm where the vertex is about as close to another
chain (the Voronoi boundary between digits lies in the palm or in the webbing), so the
weights are continuous and a vertex never carries weight on two different digits: bending
one digit moves no vertex of another.

Shape (``shapedirs``, (V, 3, 10)): every component (listed in ``s2hgrasp.hand.open_hand``) is
a linear displacement field made by blending per-bone affine displacements (palm, 15 bones)
with smooth weights. The designed joint centres move with the same field, and
``J_regressor`` (rows: non-negative vertex weights on a ring around each joint, summing to 1)
reproduces them.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from s2hgrasp.cli import fail, main_wrapper
from s2hgrasp.hand.open_hand import (
    ASSET_PATH,
    JOINT_NAMES,
    MANO_ROOT_PARENT,
    NUM_BETAS,
    NUM_JOINTS,
    NUM_POSE_BASIS,
    PARENTS,
    SHAPE_COMPONENTS,
    TIP_ORDER,
    Digit,
    OpenHandAsset,
    default_digits,
    designed_joints,
    digit_of_joint,
)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


# ----------------------------------------------------------------------------- palm design


# Palm: points within half-thickness PALM_HALF_THICKNESS of a flat core polygon in the plane
# y = PALM_Y, listed (x, z) counter-clockwise seen from +y; cut flat at the wrist.
PALM_CORE = np.array(
    [
        [-0.014, -0.0200],
        [0.040, -0.0270],
        [0.078, -0.0285],
        [0.083, -0.0200],
        [0.086, 0.0000],
        [0.082, 0.0180],
        [0.076, 0.0275],
        [0.040, 0.0260],
        [-0.014, 0.0200],
    ]
)
PALM_Y = -0.001
PALM_HALF_THICKNESS = 0.0125
WRIST_CUT_X = -0.010
THENAR = (np.array([0.032, -0.0095, -0.0215]), np.array([0.027, 0.0105, 0.0165]))
HYPOTHENAR = (np.array([0.040, -0.0060, 0.0255]), np.array([0.030, 0.0090, 0.0120]))


# ----------------------------------------------------------------------------- SDF


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum of two distances with blend radius k (metres)."""
    h = np.clip(k - np.abs(a - b), 0.0, None) / k
    return np.minimum(a, b) - 0.25 * k * h * h


def _smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    return -_smin(-a, -b, k)


def _round_cone(
    points: np.ndarray, a: np.ndarray, b: np.ndarray, ra: float, rb: float, flatten: float
) -> np.ndarray:
    """Distance to the convex hull of spheres (a, ra) and (b, rb); y squeezed by ``flatten``.

    points: (N, 3). In the plane through the axis, the hull's side is the common tangent of
    the two circles; a point is measured to the side line where its projection onto the side
    falls between the tangent points, else to the nearer end sphere.
    """
    axis = b - a
    length = float(np.linalg.norm(axis))
    u = axis / length
    p = points - a
    if flatten != 1.0:
        p = p.copy()
        p[:, 1] /= flatten
    along = p @ u
    radial = np.linalg.norm(p - along[:, None] * u, axis=1)
    sin_phi = (ra - rb) / length
    cos_phi = np.sqrt(1.0 - sin_phi * sin_phi)
    s = along * cos_phi - radial * sin_phi  # coordinate along the side line
    side = along * sin_phi + radial * cos_phi - ra
    near_a = np.hypot(along, radial) - ra
    near_b = np.hypot(along - length, radial) - rb
    return np.where(s < 0.0, near_a, np.where(s > length * cos_phi, near_b, side))


def _ellipsoid(points: np.ndarray, centre: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """First-order distance estimate to an axis-aligned ellipsoid (exact on the surface)."""
    p = points - centre
    k0 = np.linalg.norm(p / radii, axis=1)
    k1 = np.linalg.norm(p / (radii * radii), axis=1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)


def _polygon_distance_2d(xz: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Distance from (N, 2) points to a filled convex polygon (0 inside)."""
    best = np.full(len(xz), np.inf)
    inside = np.ones(len(xz), dtype=bool)
    n = len(polygon)
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        e = b - a
        w = xz - a
        t = np.clip((w @ e) / (e @ e), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(w - t[:, None] * e, axis=1))
        # counter-clockwise in (x, z): inside is on the left of every edge
        inside &= (e[0] * w[:, 1] - e[1] * w[:, 0]) >= 0.0
    return np.where(inside, 0.0, best)


def _palm_core_distance(points: np.ndarray) -> np.ndarray:
    """Distance (N,) to the flat palm core region (the polygon in the plane y = PALM_Y)."""
    d2 = _polygon_distance_2d(points[:, [0, 2]], PALM_CORE)
    return np.hypot(d2, points[:, 1] - PALM_Y)


def hand_sdf(points: np.ndarray, digits: tuple[Digit, ...] | None = None) -> np.ndarray:
    """Signed distance estimate (N,) of the rest hand, negative inside; points: (N, 3) metres."""
    digits = default_digits() if digits is None else digits
    palm = _palm_core_distance(points) - PALM_HALF_THICKNESS
    palm = _smin(palm, _ellipsoid(points, *THENAR), 0.012)
    palm = _smin(palm, _ellipsoid(points, *HYPOTHENAR), 0.010)
    fingers = np.full(len(points), np.inf)
    thumb = np.full(len(points), np.inf)
    for d in digits:
        dist = np.full(len(points), np.inf)
        for k in range(3):
            cone = _round_cone(
                points,
                d.points[1 + k],
                # the last cone ends one tip radius short of the tip end, so the surface
                # reaches the tip end point
                d.points[2 + k]
                if k < 2
                else d.points[4] - d.radii[3] * _unit(d.points[4] - d.points[3]),
                d.radii[k],
                d.radii[k + 1],
                d.flatten,
            )
            dist = np.minimum(dist, cone)
        if d.name == "thumb":
            thumb = dist
        else:
            fingers = np.minimum(fingers, dist)
    hand = _smin(palm, fingers, 0.011)
    hand = _smin(hand, thumb, 0.014)
    return _smax(hand, WRIST_CUT_X - points[:, 0], 0.004)


def _grid_bounds(digits: tuple[Digit, ...], margin: float) -> tuple[np.ndarray, np.ndarray]:
    pts = [np.c_[PALM_CORE[:, 0], np.full(len(PALM_CORE), PALM_Y), PALM_CORE[:, 1]]]
    pad = [PALM_HALF_THICKNESS + 0.01]
    for d in digits:
        pts.append(d.points[1:])
        pad.append(float(d.radii.max()))
    allp = np.concatenate(pts)
    r = max(pad) + margin
    return allp.min(axis=0) - r, allp.max(axis=0) + r


def _sample_sdf(*, digits: tuple[Digit, ...], grid_step: float) -> tuple[np.ndarray, np.ndarray]:
    """The SDF on a regular grid (nx, ny, nz) and the grid origin (3,).

    Exact values are computed only in a band around the surface found on a grid four times
    coarser; elsewhere the coarse values, trilinearly interpolated, carry the right sign.
    """
    from scipy.ndimage import map_coordinates

    coarse = 4
    lo, hi = _grid_bounds(digits, margin=coarse * grid_step)
    shape = np.ceil((hi - lo) / (coarse * grid_step)).astype(int) * coarse + 1
    cax = [lo[i] + coarse * grid_step * np.arange(shape[i] // coarse + 1) for i in range(3)]
    cpts = np.stack(np.meshgrid(*cax, indexing="ij"), axis=-1).reshape(-1, 3)
    cvals = hand_sdf(cpts, digits).reshape([len(a) for a in cax])
    idx = np.stack(np.meshgrid(*[np.arange(n) for n in shape], indexing="ij"), axis=0)
    values = map_coordinates(cvals, idx.reshape(3, -1) / coarse, order=1).reshape(shape)
    band = np.abs(values) < 2.0 * coarse * grid_step
    fine = lo + grid_step * np.argwhere(band)
    values[band] = hand_sdf(fine, digits)
    return values, lo


def mesh_sdf(
    *, grid_step: float, target_vertices: int, digits: tuple[Digit, ...] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Mesh the rest hand: marching cubes on a ``grid_step`` grid, then isotropic decimation.

    Decimation collapses the shortest edge first (relative to a target length that is finer
    on the digits than on the palm, so joints get enough vertex rings to bend), keeping the
    surface manifold, then relaxes vertices tangentially and projects them back onto the
    field's zero level. Returns vertices (V, 3) float64 metres and faces (F, 3) int64,
    outward-oriented.
    """
    from skimage.measure import marching_cubes

    digits = default_digits() if digits is None else digits
    values, lo = _sample_sdf(digits=digits, grid_step=grid_step)
    verts, faces, _, _ = marching_cubes(values, level=0.0, spacing=(grid_step,) * 3)
    verts = verts.astype(np.float64) + lo
    faces = faces.astype(np.int64)
    if _signed_volume(verts, faces) < 0.0:
        faces = faces[:, ::-1].copy()

    def sizing(points: np.ndarray) -> np.ndarray:
        palm = skinning_weights(points, digits)[:, 0]
        return 1.0 + 0.6 * palm  # palm edges 1.6x longer than digit edges

    verts, faces = _collapse_shortest_edges(
        vertices=verts, faces=faces, target_vertices=target_vertices, sizing=sizing
    )
    for _ in range(6):
        verts = _relax_tangentially(vertices=verts, faces=faces, step=0.5)
        verts = _project_to_zero_level(verts, digits)
    return verts, faces


def _project_to_zero_level(points: np.ndarray, digits: tuple[Digit, ...]) -> np.ndarray:
    """Newton steps along the numerical gradient of the field, onto its zero level."""
    eps = 1e-5
    offsets = np.eye(3) * eps
    for _ in range(3):
        value = hand_sdf(points, digits)
        grad = np.stack(
            [
                (hand_sdf(points + o, digits) - hand_sdf(points - o, digits)) / (2 * eps)
                for o in offsets
            ],
            axis=1,
        )
        g2 = np.maximum((grad * grad).sum(axis=1, keepdims=True), 1e-12)
        points = points - value[:, None] * grad / g2
    return points


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    fn = np.cross(b - a, c - a)
    vn = np.zeros_like(vertices)
    for i in range(3):
        np.add.at(vn, faces[:, i], fn)
    return vn / np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-18)


def _relax_tangentially(*, vertices: np.ndarray, faces: np.ndarray, step: float) -> np.ndarray:
    """Move each vertex part-way to its neighbours' centroid, within its tangent plane."""
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    total = np.zeros_like(vertices)
    count = np.zeros(len(vertices))
    np.add.at(total, edges[:, 0], vertices[edges[:, 1]])
    np.add.at(count, edges[:, 0], 1.0)
    delta = total / count[:, None] - vertices
    n = _vertex_normals(vertices, faces)
    delta -= (delta * n).sum(axis=1, keepdims=True) * n
    return vertices + step * delta


def _min_normal_cosine(before: np.ndarray, after: np.ndarray) -> float:
    """Smallest cosine between matching face normals of triangles (k, 3, 3) before/after."""

    def normals(t: np.ndarray) -> np.ndarray:
        n = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
        return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-18)

    return float(np.einsum("ki,ki->k", normals(before), normals(after)).min())


def _collapse_shortest_edges(
    *, vertices: np.ndarray, faces: np.ndarray, target_vertices: int, sizing
) -> tuple[np.ndarray, np.ndarray]:
    """Edge-collapse decimation of a closed manifold mesh, shortest (relative) edge first.

    Each collapse merges an edge into its midpoint if the link condition holds (the two
    ends share exactly the two opposite vertices, so the result stays a 2-manifold) and no
    surrounding face turns by more than ~70°. ``sizing(points (N, 3)) -> (N,)`` scales the
    wanted edge length; an edge's priority is its length divided by the sizing at its middle.
    """
    import heapq

    pos = vertices.copy()
    tris = [tuple(int(i) for i in f) for f in faces]
    alive_face = [True] * len(tris)
    vfaces: list[set[int]] = [set() for _ in range(len(pos))]
    for fi, f in enumerate(tris):
        for v in f:
            vfaces[v].add(fi)
    alive = np.ones(len(pos), dtype=bool)
    n_alive = len(pos)
    scale = sizing(pos)

    def neighbours(v: int) -> set[int]:
        out: set[int] = set()
        for fi in vfaces[v]:
            out.update(tris[fi])
        out.discard(v)
        return out

    def priority(a: int, b: int) -> float:
        dx, dy, dz = (pos[a] - pos[b]).tolist()
        return math.sqrt(dx * dx + dy * dy + dz * dz) / (0.5 * (scale[a] + scale[b]))

    heap = []
    for f in tris:
        for a, b in ((f[0], f[1]), (f[1], f[2]), (f[2], f[0])):
            if a < b:
                heap.append((priority(a, b), a, b))
    heapq.heapify(heap)

    while n_alive > target_vertices and heap:
        pr, a, b = heapq.heappop(heap)
        if not (alive[a] and alive[b]) or b not in neighbours(a):
            continue
        if abs(pr - priority(a, b)) > 1e-12:
            continue
        shared = vfaces[a] & vfaces[b]
        if len(shared) != 2:
            continue
        opposite = {v for fi in shared for v in tris[fi]} - {a, b}
        if neighbours(a) & neighbours(b) != opposite:
            continue
        mid = 0.5 * (pos[a] + pos[b])
        ring = np.array([tris[fi] for fi in (vfaces[a] | vfaces[b]) - shared])
        before = pos[ring]  # (k, 3, 3)
        after = before.copy()
        after[(ring == a) | (ring == b)] = mid
        if _min_normal_cosine(before, after) < 0.35:
            continue
        for fi in shared:
            alive_face[fi] = False
            for v in tris[fi]:
                vfaces[v].discard(fi)
        for fi in vfaces[b]:
            tris[fi] = tuple(a if v == b else v for v in tris[fi])
            vfaces[a].add(fi)
        vfaces[b] = set()
        alive[b] = False
        n_alive -= 1
        pos[a] = mid
        scale[a] = 0.5 * (scale[a] + scale[b])
        for v in neighbours(a):
            heapq.heappush(heap, (priority(min(a, v), max(a, v)), min(a, v), max(a, v)))
    remap = -np.ones(len(pos), dtype=np.int64)
    remap[alive] = np.arange(int(alive.sum()))
    out_faces = np.array([tris[i] for i in range(len(tris)) if alive_face[i]], dtype=np.int64)
    return pos[alive], remap[out_faces]


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


# ----------------------------------------------------------------------------- skinning


def _smoothstep(t: np.ndarray) -> np.ndarray:
    t = np.clip(t, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def _polyline_projection(points: np.ndarray, poly: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance (N,) from points (N, 3) to a polyline (K, 3) and arclength (N,) of the foot."""
    seg = np.diff(poly, axis=0)
    seg_len = np.linalg.norm(seg, axis=1)
    start = np.concatenate([[0.0], np.cumsum(seg_len)[:-1]])
    best_d = np.full(len(points), np.inf)
    best_s = np.zeros(len(points))
    for i in range(len(seg)):
        w = points - poly[i]
        t = np.clip((w @ seg[i]) / seg_len[i] ** 2, 0.0, 1.0)
        d = np.linalg.norm(w - t[:, None] * seg[i], axis=1)
        better = d < best_d
        best_d = np.where(better, d, best_d)
        best_s = np.where(better, start[i] + t * seg_len[i], best_s)
    return best_d, best_s


def chain_distances(
    vertices: np.ndarray, digits: tuple[Digit, ...] | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Distance and arclength (V, 5) of each vertex to each digit chain (tip order)."""
    digits = default_digits() if digits is None else digits
    out = [_polyline_projection(vertices, d.points) for d in digits]
    return np.stack([o[0] for o in out], axis=1), np.stack([o[1] for o in out], axis=1)


def _chain_radius(d: Digit, s: np.ndarray) -> np.ndarray:
    """Designed digit radius at arclength s along its chain (the first joint's before it)."""
    joint_s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(d.points, axis=0), axis=1))])
    return np.interp(s, joint_s[1:], d.radii)


def skinning_weights(vertices: np.ndarray, digits: tuple[Digit, ...] | None = None) -> np.ndarray:
    """LBS weights (V, 16) of rest vertices (V, 3); rows sum to 1, one digit per vertex.

    Along the nearest chain the weights ramp smoothly across each joint (half-width
    ``Digit.blend``). The digit's share fades to the palm (joint 0) for vertices farther from
    the chain's axis than the digit's radius (webbing, the skin between knuckles) and it is
    zero on the Voronoi boundary with the second-nearest chain, so weights are continuous.
    """
    digits = default_digits() if digits is None else digits
    dist, arclen = chain_distances(vertices, digits)
    order = np.argsort(dist, axis=1, kind="stable")
    rows = np.arange(len(vertices))
    nearest, second = order[:, 0], order[:, 1]
    ratio = dist[rows, nearest] / (dist[rows, nearest] + dist[rows, second])
    weights = np.zeros((len(vertices), NUM_JOINTS))
    for c, d in enumerate(digits):
        sel = nearest == c
        s = arclen[sel, c]
        width = 0.012 if d.name == "thumb" else 0.006
        beyond = dist[sel, c] - 1.05 * _chain_radius(d, s)
        joint_s = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(d.points, axis=0), axis=1))]
        )
        # the Voronoi fade is wide around the first joint (webbing crotches, whose mesh
        # edges bridge two digits) and narrow from mid-phalanx on
        proximal = 1.0 - _smoothstep((s - joint_s[1]) / (0.6 * (joint_s[2] - joint_s[1])))
        fade = 0.08 + 0.20 * proximal
        g = (1.0 - _smoothstep(beyond / width)) * _smoothstep((0.5 - ratio[sel]) / fade)
        ramps = [
            _smoothstep((s - joint_s[1 + k] + d.blend[k]) / (2.0 * d.blend[k])) for k in range(3)
        ]
        along = [1.0 - ramps[0], ramps[0] - ramps[1], ramps[1] - ramps[2], ramps[2]]
        weights[sel, 0] = 1.0 - g * (1.0 - along[0])
        for k, j in enumerate(d.joint_ids):
            weights[sel, j] = g * along[1 + k]
    return weights


# ----------------------------------------------------------------------------- shape


@dataclass(frozen=True)
class _Component:
    """Per-unit change of one shape component: palm map and per-bone axial/radial/spin rates."""

    palm: np.ndarray  # (3, 3) linear map of the palm about the wrist (origin)
    stretch: np.ndarray  # (16,) axial strain of the bone of each joint
    radial: np.ndarray  # (16,) radial strain about the bone's axis
    spin: np.ndarray  # (16, 3) linearised rotation vector (rad) of the bone


def _components() -> list[_Component]:
    def comp(*, palm=(0.0, 0.0, 0.0), stretch=None, radial=None, spin=None) -> _Component:
        return _Component(
            palm=np.diag(palm).astype(float),
            stretch=np.zeros(NUM_JOINTS) if stretch is None else stretch,
            radial=np.zeros(NUM_JOINTS) if radial is None else radial,
            spin=np.zeros((NUM_JOINTS, 3)) if spin is None else spin,
        )

    def per_joint(values: dict[tuple[int, ...], float]) -> np.ndarray:
        out = np.zeros(NUM_JOINTS)
        for ids, value in values.items():
            out[list(ids)] = value
        return out

    fingers = tuple(range(1, 13))
    thumb_spin = np.zeros((NUM_JOINTS, 3))
    # abduction: rotate the thumb away from the index (toward -z) about the palm normal axis
    thumb_spin[13:16] = 0.045 * np.array([0.0, 1.0, 0.0])
    return [
        comp(
            palm=(0.05, 0.05, 0.05),
            stretch=per_joint({tuple(range(1, 16)): 0.05}),
            radial=per_joint({tuple(range(1, 16)): 0.05}),
        ),
        comp(palm=(0.0, 0.0, 0.04)),
        comp(palm=(0.045, 0.0, 0.0)),
        comp(stretch=per_joint({fingers: 0.05})),
        comp(radial=per_joint({fingers: 0.04, (14, 15): 0.04})),
        comp(stretch=per_joint({(14, 15): 0.05, (13,): 0.025})),
        comp(spin=thumb_spin),
        comp(stretch=per_joint({(1, 2, 3): 0.03, (10, 11, 12): -0.03})),
        comp(stretch=per_joint({(7, 8, 9): 0.05})),
        comp(palm=(0.0, 0.06, 0.0)),
    ]


def _skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def _bone_affines(
    component: _Component, digits: tuple[Digit, ...]
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-handle affine displacement Δ_b(x) = M_b x + c_b for one component.

    Returns M (16, 3, 3), c (16, 3), joint displacements (16, 3) and tip-end displacements
    (5, 3). Handle 0 is the palm; handle j > 0 is the bone that joint j drives. Each bone maps
    its proximal joint where its parent maps it, so the field is continuous along a chain.
    """
    mats = np.zeros((NUM_JOINTS, 3, 3))
    offs = np.zeros((NUM_JOINTS, 3))
    d_joints = np.zeros((NUM_JOINTS, 3))
    d_tips = np.zeros((len(digits), 3))
    mats[0] = component.palm
    for c, d in enumerate(digits):
        disp = component.palm @ d.points[1]
        for k, j in enumerate(d.joint_ids):
            p, q = d.points[1 + k], d.points[2 + k]
            u = _unit(q - p)
            uu = np.outer(u, u)
            m = component.stretch[j] * uu + component.radial[j] * (np.eye(3) - uu)
            m = m + _skew(component.spin[j])
            mats[j] = m
            offs[j] = disp - m @ p
            d_joints[j] = disp
            disp = disp + m @ (q - p)
        d_tips[c] = disp
    return mats, offs, d_joints, d_tips


def _handle_distances(points: np.ndarray, digits: tuple[Digit, ...]) -> np.ndarray:
    """(N, 16) distance of each point to each shape handle (palm core, then bones)."""
    out = np.zeros((len(points), NUM_JOINTS))
    out[:, 0] = _palm_core_distance(points)
    for d in digits:
        for k, j in enumerate(d.joint_ids):
            out[:, j] = _polyline_projection(points, d.points[1 + k : 3 + k])[0]
    return out


SHAPE_BLEND_TEMPERATURE = 0.002  # metres; softmin width of the shape-handle blend


def shape_basis(vertices: np.ndarray, digits: tuple[Digit, ...] | None = None) -> np.ndarray:
    """Linear displacement fields (V, 3, 10) at rest vertices (V, 3); v(β) = v + B · β."""
    digits = default_digits() if digits is None else digits
    dist = _handle_distances(vertices, digits)
    logits = -(dist - dist.min(axis=1, keepdims=True)) / SHAPE_BLEND_TEMPERATURE
    blend = np.exp(logits)
    blend /= blend.sum(axis=1, keepdims=True)
    basis = np.zeros((len(vertices), 3, NUM_BETAS))
    for k, comp in enumerate(_components()):
        mats, offs, _, _ = _bone_affines(comp, digits)
        per_handle = np.einsum("hij,vj->vhi", mats, vertices) + offs[None]  # (V, 16, 3)
        basis[:, :, k] = np.einsum("vh,vhi->vi", blend, per_handle)
    return basis


def joint_shape_displacements(digits: tuple[Digit, ...] | None = None) -> np.ndarray:
    """(16, 3, 10): how the designed joint centres move per unit of each β component."""
    digits = default_digits() if digits is None else digits
    return np.stack([_bone_affines(c, digits)[2] for c in _components()], axis=-1)


# ----------------------------------------------------------------------------- regressor


def _ring_weights(rel: np.ndarray) -> np.ndarray:
    """Weights (n,) >= 0 summing to 1, nearest uniform, with sum w_i rel_i ~ 0; rel: (n, 3)."""
    from scipy.optimize import lsq_linear

    n = len(rel)
    mu = 0.1
    a = np.concatenate([rel.T / 0.001, np.sqrt(mu) * np.eye(n), 10.0 * np.ones((1, n))], axis=0)
    b = np.concatenate([np.zeros(3), np.full(n, np.sqrt(mu) / n), [10.0]])
    w = lsq_linear(a, b, bounds=(0.0, 1.0), method="bvls").x
    return w / w.sum()


def joint_regressor(
    vertices: np.ndarray, joints: np.ndarray, digits: tuple[Digit, ...] | None = None
) -> np.ndarray:
    """Dense (16, V) regressor: each row non-negative weights on a vertex ring around a joint.

    The ring is the vertices in a thin slab through the joint, perpendicular to its bone,
    within reach of the joint; the weights are the ones nearest uniform whose weighted mean
    is the designed joint centre.
    """
    digits = default_digits() if digits is None else digits
    regressor = np.zeros((NUM_JOINTS, len(vertices)))
    directions = np.zeros((NUM_JOINTS, 3))
    reach = np.zeros(NUM_JOINTS)
    directions[0], reach[0] = (1.0, 0.0, 0.0), 0.04
    for d in digits:
        for k, j in enumerate(d.joint_ids):
            directions[j] = _unit(d.points[2 + k] - d.points[1 + k])
            reach[j] = 1.6 * d.radii[k] + (0.006 if k == 0 else 0.0)
    for j in range(NUM_JOINTS):
        rel = vertices - joints[j]
        along = rel @ directions[j]
        radial = np.linalg.norm(rel - along[:, None] * directions[j], axis=1)
        for slab in (0.003, 0.005, 0.008, 0.012, 0.016, 0.02):
            ids = np.flatnonzero((np.abs(along) < slab) & (radial < reach[j]))
            if len(ids) < 8:
                continue
            w = _ring_weights(rel[ids])
            if np.linalg.norm(w @ rel[ids]) < 1e-5:
                break
        else:
            raise OpenHandBuildError(f"no vertex ring encloses joint {JOINT_NAMES[j]}")
        regressor[j, ids] = w
    return regressor


# ----------------------------------------------------------------------------- checks


class OpenHandBuildError(RuntimeError):
    """The built hand failed one of its build-time checks."""


def kintree_table() -> np.ndarray:
    parents = np.array([MANO_ROOT_PARENT if p < 0 else p for p in PARENTS], dtype=np.int64)
    return np.stack([parents, np.arange(NUM_JOINTS, dtype=np.int64)])


@dataclass(frozen=True)
class MeshCheck:
    """Closedness and orientation of a triangle mesh."""

    num_vertices: int
    num_faces: int
    watertight: bool  # every edge shared by exactly two faces
    winding_consistent: bool
    volume: float  # signed, cubic metres; > 0 when outward-oriented
    self_intersecting: bool


def check_mesh(
    *, vertices: np.ndarray, faces: np.ndarray, self_intersection: bool = True
) -> MeshCheck:
    """vertices: (V, 3) metres; faces: (F, 3). The self-intersection test (open3d) is optional."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    intersecting = False
    if self_intersection:
        import open3d as o3d

        o3 = o3d.geometry.TriangleMesh(
            o3d.utility.Vector3dVector(np.asarray(vertices, dtype=np.float64)),
            o3d.utility.Vector3iVector(np.asarray(faces, dtype=np.int32)),
        )
        intersecting = bool(o3.is_self_intersecting())
    return MeshCheck(
        num_vertices=len(vertices),
        num_faces=len(faces),
        watertight=bool(mesh.is_watertight),
        winding_consistent=bool(mesh.is_winding_consistent),
        volume=_signed_volume(np.asarray(vertices, dtype=np.float64), np.asarray(faces)),
        self_intersecting=intersecting,
    )


def face_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Unit normals (..., F, 3) of faces (F, 3) on vertices (..., V, 3)."""
    a, b, c = (vertices[..., faces[:, i], :] for i in range(3))
    n = np.cross(b - a, c - a)
    return n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-18)


def count_inverted_faces(
    *,
    rest: np.ndarray,
    deformed: np.ndarray,
    faces: np.ndarray,
    vertex_rotations: np.ndarray | None = None,
) -> int:
    """Faces whose deformed normal points against the rest normal carried along.

    rest, deformed: (V, 3); faces: (F, 3); vertex_rotations: (V, 3, 3) the rotation the
    skinning applied around each vertex (None: identity, for shape changes). A face counts
    as inverted when its normal makes more than 90° with the rotated rest normal.
    """
    expected = face_normals(rest, faces)
    if vertex_rotations is not None:
        face_rot = vertex_rotations[faces].mean(axis=1)  # (F, 3, 3)
        expected = np.einsum("fij,fj->fi", face_rot, expected)
    dots = np.einsum("fi,fi->f", expected, face_normals(deformed, faces))
    return int((dots < 0.0).sum())


# ----------------------------------------------------------------------------- measuring


@dataclass(frozen=True)
class HandDimensions:
    """Anthropometric measures of a rest-pose hand, metres (angle in degrees)."""

    hand_length: float  # wrist joint to the middle fingertip
    palm_width: float  # breadth across the MCP row, thumb excluded
    palm_length: float  # wrist joint to the middle MCP
    middle_finger_length: float  # middle MCP to its tip
    thumb_length: float  # thumb CMC to its tip
    finger_thickness: float  # mean radius of the four middle phalanges
    thumb_spread_deg: float  # angle between thumb (CMC→tip) and index (MCP→tip) in the palm plane
    index_ring_ratio: float  # (index MCP→tip) / (ring MCP→tip)
    pinky_length: float  # pinky MCP to its tip
    palm_thickness: float  # extent along the palm normal at the palm's centre
    volume: float  # cubic metres


def measure_hand(*, vertices: np.ndarray, asset: OpenHandAsset) -> HandDimensions:
    """Measure a rest-pose (θ = 0, no global rotation) hand; vertices: (V, 3) metres."""
    joints = asset.J_regressor @ vertices
    tips = vertices[asset.tip_vertex_ids]  # thumb, index, middle, ring, pinky
    w = asset.weights
    not_thumb = w[:, 13:16].sum(axis=1) < 0.01
    mcp_x = joints[[1, 4, 7, 10], 0].mean()
    row = not_thumb & (np.abs(vertices[:, 0] - mcp_x) < 0.004)
    palm_mid = 0.5 * (joints[0] + joints[4])
    radii = []
    for pip, dip in ((2, 3), (5, 6), (11, 12), (8, 9)):
        sel = w[:, pip] > 0.9
        u = _unit(joints[dip] - joints[pip])
        rel = vertices[sel] - joints[pip]
        radii.append(np.linalg.norm(rel - np.outer(rel @ u, u), axis=1).mean())
    plane = np.array([1.0, 0.0, 1.0])
    thumb_dir = _unit((tips[0] - joints[13]) * plane)
    index_dir = _unit((tips[1] - joints[1]) * plane)
    return HandDimensions(
        hand_length=float(np.linalg.norm(tips[2] - joints[0])),
        palm_width=float(np.ptp(vertices[row, 2])),
        palm_length=float(np.linalg.norm(joints[4] - joints[0])),
        middle_finger_length=float(np.linalg.norm(tips[2] - joints[4])),
        thumb_length=float(np.linalg.norm(tips[0] - joints[13])),
        finger_thickness=float(np.mean(radii)),
        thumb_spread_deg=float(np.degrees(np.arccos(np.clip(thumb_dir @ index_dir, -1, 1)))),
        index_ring_ratio=float(
            np.linalg.norm(tips[1] - joints[1]) / np.linalg.norm(tips[3] - joints[10])
        ),
        pinky_length=float(np.linalg.norm(tips[4] - joints[7])),
        palm_thickness=_thickness_along_y(vertices=vertices, faces=asset.f, at=palm_mid),
        volume=_signed_volume(vertices, asset.f),
    )


def _thickness_along_y(*, vertices: np.ndarray, faces: np.ndarray, at: np.ndarray) -> float:
    """Length of the chord of the mesh along the y axis through the point ``at`` (3,)."""
    import trimesh

    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    origin = np.array([[at[0], -1.0, at[2]]])
    hits, _, _ = mesh.ray.intersects_location(origin, np.array([[0.0, 1.0, 0.0]]))
    return float(np.ptp(hits[:, 1])) if len(hits) >= 2 else 0.0


# ----------------------------------------------------------------------------- build


@dataclass(frozen=True)
class OpenHandBuild:
    """A built asset with what the build measured."""

    asset: OpenHandAsset
    mesh: MeshCheck
    dimensions: HandDimensions
    dimensions_scale_minus3: HandDimensions
    dimensions_scale_plus3: HandDimensions
    regressor_error: float  # max |J_regressor @ v_template − designed joints|, metres
    build_seconds: float


def build_open_hand(*, grid_step: float = 0.002, target_vertices: int = 1500) -> OpenHandBuild:
    """Build the open hand from its design and check it; raises OpenHandBuildError."""
    start = time.perf_counter()
    digits = default_digits()
    vertices, faces = mesh_sdf(grid_step=grid_step, target_vertices=target_vertices, digits=digits)
    mesh = check_mesh(vertices=vertices, faces=faces)
    joints = designed_joints(digits)
    weights = skinning_weights(vertices, digits)
    regressor = joint_regressor(vertices, joints, digits)
    tips = np.array(
        [int(np.argmin(np.linalg.norm(vertices - d.points[4], axis=1))) for d in digits]
    )
    asset = OpenHandAsset(
        v_template=vertices,
        shapedirs=shape_basis(vertices, digits),
        posedirs=np.zeros((len(vertices), 3, NUM_POSE_BASIS)),
        J_regressor=regressor,
        weights=weights,
        kintree_table=kintree_table(),
        f=faces,
        tip_vertex_ids=tips.astype(np.int64),
        shape_component_names=np.array([n for n, _ in SHAPE_COMPONENTS]),
        shape_component_descriptions=np.array([d for _, d in SHAPE_COMPONENTS]),
        hand_name=np.array("open"),
    )
    reg_err = float(np.linalg.norm(regressor @ vertices - joints, axis=1).max())

    def dims(beta0: float) -> HandDimensions:
        betas = np.zeros(NUM_BETAS)
        betas[0] = beta0
        return measure_hand(vertices=vertices + asset.shapedirs @ betas, asset=asset)

    build = OpenHandBuild(
        asset=asset,
        mesh=mesh,
        dimensions=dims(0.0),
        dimensions_scale_minus3=dims(-3.0),
        dimensions_scale_plus3=dims(3.0),
        regressor_error=reg_err,
        build_seconds=time.perf_counter() - start,
    )
    _assert_build(build)
    return build


def _assert_build(build: OpenHandBuild) -> None:
    m, d, a = build.mesh, build.dimensions, build.asset
    problems = []
    if not (m.watertight and m.winding_consistent and m.volume > 0 and not m.self_intersecting):
        problems.append(f"mesh not closed/oriented/clean: {m}")
    if not 700 <= m.num_vertices <= 2000:
        problems.append(f"{m.num_vertices} vertices, want 700-2000")
    if not 0.17 <= d.hand_length <= 0.20:
        problems.append(f"hand length {d.hand_length:.4f} m, want 0.17-0.20")
    if not 0.075 <= d.palm_width <= 0.09:
        problems.append(f"palm width {d.palm_width:.4f} m, want 0.075-0.09")
    if build.regressor_error > 1e-3:
        problems.append(f"regressed joints {build.regressor_error * 1e3:.2f} mm off the design")
    if not np.allclose(a.weights.sum(axis=1), 1.0) or a.weights.min() < 0:
        problems.append("skinning weights are not a partition of unity")
    digit = digit_of_joint()
    for c in range(5):
        on_c = a.weights[:, digit == c].sum(axis=1) > 0
        on_other = a.weights[:, (digit != c) & (digit >= 0)].sum(axis=1) > 0
        if np.any(on_c & on_other):
            problems.append(f"vertices weighted on digit {TIP_ORDER[c]} and another digit")
    if problems:
        raise OpenHandBuildError("open hand build failed: " + "; ".join(problems))


# ----------------------------------------------------------------------------- command line


@main_wrapper("build_open_hand.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ASSET_PATH, help="output .npz path")
    args = parser.parse_args(argv)
    if args.out.suffix != ".npz":
        fail(f"--out must end in .npz, got {args.out}")
    try:
        build = build_open_hand()
    except OpenHandBuildError as exc:  # a failed check, not bad input: status 1
        print(f"build_open_hand.py: error: {exc}", file=sys.stderr)
        return 1
    build.asset.save(args.out)
    m = build.mesh
    print(f"wrote {args.out}")
    print(
        f"vertices {m.num_vertices}  faces {m.num_faces}  volume {m.volume * 1e6:.1f} cm3  "
        f"watertight {m.watertight}  self-intersecting {m.self_intersecting}"
    )
    print(f"regressed joints vs design: max {build.regressor_error * 1e3:.3f} mm")
    print("              hand length (cm)  palm width (cm)")
    for name, d in (
        ("beta0 = -3", build.dimensions_scale_minus3),
        ("beta  =  0", build.dimensions),
        ("beta0 = +3", build.dimensions_scale_plus3),
    ):
        print(f"  {name}   {d.hand_length * 100:14.2f}  {d.palm_width * 100:15.2f}")
    print(f"build time {build.build_seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
