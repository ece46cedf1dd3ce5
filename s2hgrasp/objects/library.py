"""The procedural object library: hand-graspable categories as seeded parametric families.

S2HGD (the paper's dataset, Sec. 4) places OakInk objects on a table; this library is its
open, license-free stand-in. Each category is a family of solids built with manifold3d
(``primitives.py``): the seed draws the dimensions and proportions within real-world ranges
(documented per family, in centimetres, in ``SIZE_RANGES_CM``) and switches shape details
(a waisted bottle, a Phillips or flat screwdriver tip...). Every result is a closed, oriented
2-manifold, so it is watertight with positive volume.

Canonical orientation (the object frame, docs/interfaces.md): metres, origin at the bounding-box
centre, z up. Vessels and bulbs stand upright; flat or long objects (cutlery, tools, pens,
phones, bananas) lie in their resting pose, long axis along x, thinnest extent along z (a
toothbrush lies bristles up, a pen has its clip on +y). Mugs and teapots have the handle on
+x, the teapot's spout on -x.

``CATEGORIES`` is append-only: category_id = index, and ids are stored in datasets.
Determinism: the generator is ``numpy.random.default_rng([crc32(category), seed])`` and the
arrays are put in a canonical order, so (category, seed) always gives byte-identical meshes.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable

import numpy as np
from manifold3d import CrossSection, Manifold

from s2hgrasp.objects.mesh import ObjectMesh
from s2hgrasp.objects.primitives import (
    canonical_order,
    cross_section,
    cylinder,
    difference,
    ellipsoid,
    extrude_polygon,
    hull,
    inner_curve,
    manifold_to_arrays,
    remove_slivers,
    revolve_profile,
    rotated,
    rounded_box,
    rounded_slab,
    shell_profile,
    smoothstep,
    solid_profile,
    sweep_tube,
    union,
)

CATEGORIES: tuple[str, ...] = (
    "apple",
    "banana",
    "bottle",
    "bowl",
    "box",
    "can",
    "cup",
    "donut",
    "flashlight",
    "frying_pan",
    "hammer",
    "knife",
    "light_bulb",
    "mouse",
    "mug",
    "pen",
    "phone",
    "scissors",
    "screwdriver",
    "stapler",
    "teapot",
    "toothbrush",
    "wine_glass",
    "wrench",
)

# Bounding-box extents (x, y, z) in cm that each family spans, (low, high) per axis of the
# canonical frame, measured over seeds 0-59 and rounded outwards by 1 mm (for reports and for
# callers that need a size prior). The tests check every mesh against independent real-world
# plausibility ranges, not against this table.
SIZE_RANGES_CM: dict[str, tuple[tuple[float, float], ...]] = {
    "apple": ((6.3, 9.4), (6.3, 9.4), (5.8, 9.5)),
    "banana": ((14.3, 20.5), (3.4, 5.4), (2.9, 3.9)),
    "bottle": ((5.9, 8.5), (5.9, 8.5), (18.2, 30.0)),
    "bowl": ((12.0, 19.7), (12.0, 19.7), (5.2, 9.2)),
    "box": ((6.9, 20.1), (5.0, 11.9), (2.9, 12.0)),
    "can": ((5.2, 6.9), (5.2, 6.9), (9.4, 16.1)),
    "cup": ((6.9, 9.0), (6.9, 9.0), (8.0, 12.3)),
    "donut": ((7.3, 10.1), (7.3, 10.1), (1.9, 3.2)),
    "flashlight": ((12.2, 25.1), (3.3, 6.4), (3.3, 6.4)),
    "frying_pan": ((33.8, 45.0), (19.9, 27.9), (4.3, 8.6)),
    "hammer": ((25.0, 32.1), (10.0, 13.2), (2.3, 3.1)),
    "knife": ((19.3, 31.0), (2.0, 4.3), (1.2, 1.9)),
    "light_bulb": ((5.3, 6.7), (5.3, 6.7), (9.9, 12.1)),
    "mouse": ((10.5, 13.1), (5.9, 7.3), (3.2, 4.4)),
    "mug": ((10.2, 12.9), (7.4, 9.3), (8.5, 11.3)),
    "pen": ((12.9, 14.9), (0.9, 1.4), (0.7, 1.3)),
    "phone": ((13.9, 16.4), (6.8, 7.9), (0.7, 1.2)),
    "scissors": ((13.0, 20.1), (5.6, 7.2), (0.5, 1.1)),
    "screwdriver": ((15.9, 26.2), (2.5, 3.5), (2.4, 3.5)),
    "stapler": ((13.2, 20.0), (3.4, 5.1), (4.4, 7.0)),
    "teapot": ((21.1, 25.8), (11.9, 15.7), (11.6, 15.3)),
    "toothbrush": ((16.9, 18.8), (1.1, 1.4), (1.6, 2.6)),
    "wine_glass": ((6.6, 8.9), (6.6, 8.9), (14.9, 21.5)),
    "wrench": ((12.0, 23.8), (2.4, 4.3), (0.3, 0.9)),
}

_REVOLVE = 48  # facets around an axis of revolution
_TUBE = 16  # facets around a swept tube
_SIMPLIFY_TOLERANCE = 1e-5  # metres
_MIN_HEIGHT = 1e-7  # metres: smallest triangle altitude kept


def _rng(category: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([zlib.crc32(category.encode()), seed])


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _z_to_x(solid: Manifold) -> Manifold:
    """Lay a solid built along z down along +x (rotation about y by +90 degrees)."""
    return rotated(solid, "y", 0.5 * np.pi)


def _arc(centre: tuple[float, float], radius: float, a0: float, a1: float, n: int) -> np.ndarray:
    t = np.linspace(a0, a1, n)
    return np.stack([centre[0] + radius * np.cos(t), centre[1] + radius * np.sin(t)], 1)


def _d_loop(
    *, x_in: float, x_out: float, reach: float, z_top: float, z_bottom: float, n: int = 28
) -> np.ndarray:
    """A handle path in the xz plane: out from x_in at z_top, round a half ellipse, back in.

    The straight ends are horizontal, so a tube along it ends in vertical caps at x = x_in.
    """
    zc, b = 0.5 * (z_top + z_bottom), 0.5 * (z_top - z_bottom)
    t = np.linspace(0.5 * np.pi, -0.5 * np.pi, n)
    arc = np.stack([x_out + reach * np.cos(t), np.zeros(n), zc + b * np.sin(t)], 1)
    lead = np.linspace(x_in, x_out, 4)[:-1]
    start = np.stack([lead, np.zeros(3), np.full(3, z_top)], 1)
    end = np.stack([lead[::-1], np.zeros(3), np.full(3, z_bottom)], 1)
    return np.concatenate([start, arc, end])


# --- families -------------------------------------------------------------------------------


def _apple(rng: np.random.Generator) -> Manifold:
    radius = _u(rng, 0.032, 0.046)
    half_h = radius * _u(rng, 0.82, 0.98)
    bulge = _u(rng, 0.04, 0.16)  # wider towards the top
    dimple_top, dimple_bottom = radius * _u(rng, 0.14, 0.22), radius * _u(rng, 0.06, 0.12)
    phi = np.linspace(-0.5 * np.pi, 0.5 * np.pi, 41)
    r = radius * np.cos(phi) * (1.0 + bulge * np.sin(phi))
    r[[0, -1]] = 0.0
    width = 0.35 * radius
    dip = np.exp(-((r / width) ** 2))
    z = half_h * np.sin(phi) - dimple_top * dip * (phi > 0) + dimple_bottom * dip * (phi < 0)
    body = revolve_profile(np.stack([r, z], 1), segments=_REVOLVE)
    lobes, phase = _u(rng, 0.0, 0.035), _u(rng, 0.0, 2 * np.pi)

    def lobed(p: np.ndarray) -> np.ndarray:
        weight = np.clip(-p[:, 2] / half_h, 0.0, 1.0)
        scale = 1.0 + lobes * weight * np.cos(5 * np.arctan2(p[:, 1], p[:, 0]) + phase)
        return np.stack([p[:, 0] * scale, p[:, 1] * scale, p[:, 2]], 1)

    body = body.warp_batch(lobed)
    tilt, azim = _u(rng, 0.0, 0.45), _u(rng, 0.0, 2 * np.pi)
    direction = np.array([np.sin(tilt) * np.cos(azim), np.sin(tilt) * np.sin(azim), np.cos(tilt)])
    base = np.array([0.0, 0.0, half_h - dimple_top - 0.004])
    length = dimple_top + _u(rng, 0.008, 0.018)
    stem = sweep_tube(
        np.stack([base, base + 0.5 * length * direction, base + length * direction]),
        radius=np.array([0.0022, 0.0018, 0.0016]),
        segments=8,
    )
    return union([body, stem])


def _banana(rng: np.random.Generator) -> Manifold:
    chord = _u(rng, 0.14, 0.20)
    sweep = _u(rng, 0.8, 1.3)  # radians of arc
    arc_r = chord / (2.0 * np.sin(0.5 * sweep))
    n = 44
    t = np.linspace(-0.5 * sweep, 0.5 * sweep, n)
    path = np.stack([arc_r * np.sin(t), arc_r * np.cos(t), np.zeros(n)], 1)
    s = np.linspace(0.0, 1.0, n)
    r_max = _u(rng, 0.015, 0.019)
    stem_from = 0.9
    body_s = np.clip(s / stem_from, 0.0, 1.0)
    radius = np.maximum(r_max * np.sin(np.pi * body_s) ** 0.55, 0.0045)
    radius[0] = 0.0035  # blunt blossom end
    return sweep_tube(path, radius=radius, segments=18, aspect=_u(rng, 0.9, 1.0), up=(0, 0, 1))


def _bottle(rng: np.random.Generator) -> Manifold:
    height = _u(rng, 0.18, 0.30)
    radius = _u(rng, 0.030, 0.042)
    neck_r = _u(rng, 0.011, 0.015)
    cap_r, cap_h = neck_r + 0.0015, _u(rng, 0.015, 0.022)
    neck_len, shoulder = _u(rng, 0.02, 0.04), _u(rng, 0.04, 0.08)
    body_top = height - cap_h - neck_len - shoulder
    fillet = 0.005
    a = np.linspace(0.0, 0.5 * np.pi, 6)
    bottom = np.stack([radius - fillet + fillet * np.sin(a), fillet - fillet * np.cos(a)], 1)
    zb = np.linspace(fillet, body_top, 16)[1:]
    waist = _u(rng, 0.0, 0.12) if rng.random() < 0.5 else 0.0
    zm = _u(rng, 0.35, 0.6) * body_top
    rb = radius * (1.0 - waist * np.exp(-(((zb - zm) / (0.12 * body_top)) ** 2)))
    ts = np.linspace(0.0, 1.0, 12)[1:]
    shoulder_pts = np.stack(
        [neck_r + (radius - neck_r) * 0.5 * (1 + np.cos(np.pi * ts)), body_top + shoulder * ts], 1
    )
    top = np.array(
        [
            [neck_r, height - cap_h],
            [cap_r, height - cap_h],
            [cap_r, height - 0.002],
            [cap_r - 0.002, height],
        ]
    )
    outline = np.concatenate([bottom, np.stack([rb, zb], 1), shoulder_pts, top])
    return revolve_profile(solid_profile(outline[:, 0], outline[:, 1]), segments=_REVOLVE)


def _bowl(rng: np.random.Generator) -> Manifold:
    radius = _u(rng, 0.06, 0.098)
    height = _u(rng, 0.05, 0.09)
    base_r = radius * _u(rng, 0.35, 0.5)
    wall = _u(rng, 0.003, 0.005)
    power = _u(rng, 0.6, 0.9)
    u = np.linspace(0.0, 1.0, 24)[1:]
    outer = np.concatenate(
        [
            [[0.0, 0.0], [base_r, 0.0]],
            np.stack(
                [base_r + (radius - base_r) * np.sin(0.5 * np.pi * u) ** power, height * u], 1
            ),
        ]
    )
    inner = inner_curve(outer, wall=wall, top_z=height, floor_z=wall)
    return revolve_profile(shell_profile(outer, inner), segments=_REVOLVE + 16)


def _box(rng: np.random.Generator) -> Manifold:
    x = _u(rng, 0.07, 0.20)
    y = _u(rng, 0.05, min(x, 0.12))
    z = _u(rng, 0.03, 0.12)
    return rounded_box((x, y, z), radius=_u(rng, 0.002, 0.005), segments=16)


def _can(rng: np.random.Generator) -> Manifold:
    radius = _u(rng, 0.0265, 0.034)
    height = _u(rng, 0.095, 0.16)
    profile = np.array(
        [
            [0.0, 0.008],
            [0.6 * radius, 0.005],
            [0.8 * radius, 0.0],
            [0.9 * radius, 0.0],
            [radius, 0.007],
            [radius, height - 0.012],
            [0.88 * radius, height - 0.003],
            [0.88 * radius, height],
            [0.82 * radius, height],
            [0.82 * radius, height - 0.004],
            [0.0, height - 0.004],
        ]
    )
    return revolve_profile(profile, segments=_REVOLVE)


def _cup(rng: np.random.Generator) -> Manifold:
    top_r = _u(rng, 0.035, 0.045)
    bottom_r = top_r * _u(rng, 0.65, 0.85)
    height = _u(rng, 0.08, 0.12)
    wall = _u(rng, 0.0018, 0.003)
    base = _u(rng, 0.003, 0.012)  # paper cup .. thick-bottomed tumbler
    z = np.linspace(0.003, height, 12)
    outer = np.concatenate(
        [
            [[0.0, 0.0], [bottom_r - 0.003, 0.0]],
            np.stack([bottom_r + (top_r - bottom_r) * z / height, z], 1),
        ]
    )
    inner = inner_curve(outer, wall=wall, top_z=height, floor_z=base)
    return revolve_profile(shell_profile(outer, inner), segments=_REVOLVE)


def _donut(rng: np.random.Generator) -> Manifold:
    ring = _u(rng, 0.024, 0.034)
    tube = _u(rng, 0.012, 0.017)
    flat = _u(rng, 0.75, 0.95)
    a = np.linspace(0.0, 2.0 * np.pi, 28, endpoint=False)
    profile = np.stack([ring + tube * np.cos(a), flat * tube * np.sin(a)], 1)
    return revolve_profile(profile, segments=_REVOLVE)


def _flashlight(rng: np.random.Generator) -> Manifold:
    length = _u(rng, 0.12, 0.25)
    body_r = _u(rng, 0.013, 0.02)
    head_r = min(body_r * _u(rng, 1.2, 1.6), 0.031)
    head_len, taper = _u(rng, 0.025, 0.045), _u(rng, 0.015, 0.03)
    z_taper = length - head_len - taper
    z = np.linspace(0.003, z_taper, 40)
    pitch = 0.004
    grip = (z > 0.15 * length) & (z < 0.5 * length)
    r = body_r * (1.0 - 0.04 * grip * (0.5 + 0.5 * np.cos(2 * np.pi * z / pitch)))
    tz = np.linspace(0.0, 1.0, 8)[1:]
    outline = np.concatenate(
        [
            [[body_r - 0.003, 0.0]],
            np.stack([r, z], 1),
            np.stack([body_r + (head_r - body_r) * smoothstep(tz), z_taper + taper * tz], 1),
            [[head_r, length - 0.002], [head_r - 0.002, length], [head_r - 0.004, length]],
            [[head_r - 0.004, length - 0.003]],  # recessed lens
        ]
    )
    profile = solid_profile(outline[:, 0], outline[:, 1])
    solid = _z_to_x(revolve_profile(profile, segments=_REVOLVE))
    switch = rounded_box((0.014, 0.008, 0.006), radius=0.002, segments=8)
    switch = switch.translate((0.6 * length, 0.0, body_r))
    return union([solid, switch])


def _frying_pan(rng: np.random.Generator) -> Manifold:
    radius = _u(rng, 0.10, 0.14)
    depth = _u(rng, 0.035, 0.06)
    base_r = radius * _u(rng, 0.72, 0.85)
    wall = 0.003
    u = np.linspace(0.0, 1.0, 12)
    outer = np.concatenate(
        [
            [[0.0, 0.0], [base_r - 0.006, 0.0]],
            np.stack([base_r + (radius - base_r) * u**1.3, 0.006 + (depth - 0.006) * u], 1),
        ]
    )
    inner = inner_curve(outer, wall=wall, top_z=depth, floor_z=0.004)
    pan = revolve_profile(solid_profile(outer[:, 0], outer[:, 1]), segments=_REVOLVE + 16)
    cavity = np.concatenate([[[inner[0, 0], depth + 0.01]], inner, [[0.0, depth + 0.01]]])
    # handle: horizontal where it meets the wall, then bent upwards by `pitch`
    length = _u(rng, 0.16, 0.21)
    pitch = _u(rng, 0.1, 0.3)
    width, thick = _u(rng, 0.011, 0.015), _u(rng, 0.6, 0.75)
    z0 = 0.55 * depth
    s = np.linspace(0.0, length, 30)
    angle = pitch * smoothstep((s - 0.02) / 0.04)
    ds = np.diff(s)
    x = np.concatenate([[0.0], np.cumsum(ds * np.cos(angle[1:]))])
    z = np.concatenate([[0.0], np.cumsum(ds * np.sin(angle[1:]))])
    x0 = float(np.interp(z0, outer[1:, 1], outer[1:, 0])) - 0.015
    path = np.stack([x0 + x, np.zeros_like(x), z0 + z], 1)
    radius_along = width * (1.0 + 0.2 * smoothstep((s - 0.05) / (length - 0.05)))
    handle = sweep_tube(path, radius=radius_along, segments=_TUBE, aspect=thick, up=(0, 1, 0))
    return difference(union([pan, handle]), [revolve_profile(cavity, segments=_REVOLVE + 16)])


def _hammer(rng: np.random.Generator) -> Manifold:
    length = _u(rng, 0.25, 0.32)
    grip_w, grip_t = _u(rng, 0.024, 0.030), _u(rng, 0.018, 0.024)
    head_len = _u(rng, 0.10, 0.13)
    face_r = _u(rng, 0.012, 0.015)
    head_x = 0.5 * length - face_r
    xs = np.linspace(-0.5 * length, head_x, 16)
    t = (xs - xs[0]) / (xs[-1] - xs[0])
    radius = 0.5 * grip_w * (1.08 - 0.25 * smoothstep((t - 0.35) / 0.5))
    handle = sweep_tube(
        np.stack([xs, np.zeros_like(xs), np.zeros_like(xs)], 1),
        radius=radius,
        segments=_TUBE,
        aspect=grip_t / grip_w,
        up=(0, 1, 0),
    )
    face_len = 0.45 * head_len
    face = cylinder(length=face_len - 0.004, radius=face_r, segments=28)
    face = face.translate((0.0, 0.0, 0.5 * (face_len - 0.004)))
    chamfer = cylinder(length=0.004, radius=face_r, radius_top=0.85 * face_r, segments=28)
    chamfer = chamfer.translate((0.0, 0.0, face_len - 0.002))
    face = rotated(union([face, chamfer]), "x", -0.5 * np.pi)  # along +y
    claw_len = head_len - face_len
    root = rotated(cylinder(length=0.002, radius=0.9 * face_r, segments=28), "x", -0.5 * np.pi)
    tip = rounded_box((1.2 * face_r, 0.003, 0.8 * face_r), radius=0.001, segments=8)
    claw = hull([root, tip.translate((0.4 * face_r, -claw_len, 0.0))])
    # the nail notch between the two tines: a V in the (y, z) plane, extruded along x
    notch = extrude_polygon(
        np.array(
            [[-claw_len - 0.002, 0.003], [-claw_len - 0.002, -0.003], [-claw_len + 0.03, 0.0]]
        ),
        thickness=4.0 * face_r,
    )
    notch = notch.transform(np.array([[0.0, 0, 1, 0], [1, 0, 0, 0], [0, 1, 0, 0]]))
    claw = difference(claw, [notch])
    head = union([face, claw]).translate((head_x, 0.0, 0.0))
    return union([handle, head])


def _knife(rng: np.random.Generator) -> Manifold:
    handle_len = _u(rng, 0.09, 0.12)
    handle_w, handle_t = _u(rng, 0.020, 0.026), _u(rng, 0.013, 0.018)
    blade_len, blade_h = _u(rng, 0.10, 0.20), _u(rng, 0.018, 0.040)
    blade_t = _u(rng, 0.0015, 0.0025)
    handle = rounded_slab(
        (handle_len, handle_w, handle_t),
        corner_radius=0.45 * handle_w,
        edge_radius=0.45 * handle_t,
        segments=20,
    ).translate((-0.5 * handle_len, 0.0, 0.0))
    spine_y = 0.5 * handle_w - 0.002
    heel = -0.015
    x = np.linspace(heel, blade_len, 30)
    belly = 0.55 * blade_len
    frac = np.clip((x - belly) / (blade_len - belly), 0.0, 1.0)
    edge = spine_y - blade_h * np.sqrt(1.0 - frac**2)
    drop = _u(rng, 0.0, 0.4) * blade_h
    spine = spine_y - drop * smoothstep((x - 0.7 * blade_len) / (0.3 * blade_len))
    tip = np.array([[blade_len, 0.5 * (spine[-1] + edge[-1])]])
    outline = np.concatenate(
        [np.stack([x[:-1], edge[:-1]], 1), tip, np.stack([x, spine], 1)[::-1][1:]]
    )
    blade = extrude_polygon(outline, thickness=blade_t)
    return union([handle, blade])


def _light_bulb(rng: np.random.Generator) -> Manifold:
    base_r = _u(rng, 0.0125, 0.0135)
    base_len = _u(rng, 0.022, 0.026)
    radius = _u(rng, 0.027, 0.033)
    height = _u(rng, 0.10, 0.12)
    zc = height - radius
    zt = np.linspace(0.007, base_len, 24)
    thread = base_r - 0.0008 * (0.5 - 0.5 * np.cos(2 * np.pi * (zt - 0.007) / 0.0036))
    zn = np.linspace(base_len, zc, 14)[1:]
    neck = base_r + (radius - base_r) * smoothstep((zn - base_len) / (zc - base_len)) ** 0.8
    phi = np.linspace(0.0, 0.5 * np.pi, 14)[1:]
    outline = np.concatenate(
        [
            [[0.004, 0.0], [0.005, 0.003], [0.009, 0.004], [0.9 * base_r, 0.006]],
            np.stack([thread, zt], 1),
            np.stack([neck, zn], 1),
            np.stack([radius * np.cos(phi), zc + radius * np.sin(phi)], 1),
        ]
    )
    outline[-1, 0] = 0.0
    profile = np.concatenate([[[0.0, 0.0]], outline])
    return revolve_profile(profile, segments=_REVOLVE)


def _mouse(rng: np.random.Generator) -> Manifold:
    length, width, height = _u(rng, 0.10, 0.122), _u(rng, 0.056, 0.066), _u(rng, 0.033, 0.042)
    hump = _u(rng, 0.15, 0.3)
    cut = 0.35
    c = height / (1.0 + cut + 0.5 * hump)
    a, b = 0.5 * length / np.sqrt(1 - cut**2), 0.5 * width / np.sqrt(1 - cut**2)
    body = ellipsoid((a, b, c), segments=40).trim_by_plane((0.0, 0.0, 1.0), -cut * c)
    taper = _u(rng, 0.05, 0.15)

    def shape(p: np.ndarray) -> np.ndarray:
        x, y, z = p[:, 0], p[:, 1], p[:, 2]
        zz = np.where(z > 0, z * (1.0 + hump * np.clip(-x / a + 0.5, 0.0, 1.5)), z)
        return np.stack([x, y * (1.0 - taper * x / a), zz], 1)

    body = body.warp_batch(shape)
    x_w = 0.5 * a
    z_top = c * np.sqrt(1 - 0.25)  # the body's top at x_w, where the warp leaves z as is
    slot = rounded_box((0.016, 0.008, 0.012), radius=0.002, segments=8)
    groove = rounded_box((a - x_w + 0.01, 0.0012, 0.006), radius=0.0005, segments=4)
    body = difference(
        body,
        [slot.translate((x_w, 0.0, z_top)), groove.translate((0.5 * (a + x_w), 0.0, z_top))],
    )
    wheel = rotated(cylinder(length=0.005, radius=0.0055, segments=20), "x", 0.5 * np.pi)
    return union([body, wheel.translate((x_w, 0.0, z_top - 0.004))])


def _mug(rng: np.random.Generator) -> Manifold:
    radius = _u(rng, 0.037, 0.045)
    height = _u(rng, 0.085, 0.11)
    top_r = radius * _u(rng, 1.0, 1.05)
    wall, base = _u(rng, 0.003, 0.005), _u(rng, 0.005, 0.008)
    fillet = 0.003
    a = np.linspace(0.0, 0.5 * np.pi, 5)
    z = np.linspace(fillet, height, 10)[1:]
    outer = np.concatenate(
        [
            [[0.0, 0.0]],
            np.stack([radius - fillet + fillet * np.sin(a), fillet - fillet * np.cos(a)], 1),
            np.stack([radius + (top_r - radius) * z / height, z], 1),
        ]
    )
    inner = inner_curve(outer, wall=wall, top_z=height, floor_z=base)
    body = revolve_profile(shell_profile(outer, inner), segments=_REVOLVE + 8)
    z_top = height - _u(rng, 0.012, 0.02)
    z_bottom = _u(rng, 0.015, 0.025)
    r_top = float(np.interp(z_top, outer[1:, 1], outer[1:, 0]))
    r_bottom = float(np.interp(z_bottom, outer[1:, 1], outer[1:, 0]))
    x_in = min(r_top, r_bottom) - 0.5 * wall
    x_out = max(r_top, r_bottom) + 0.006
    path = _d_loop(
        x_in=x_in, x_out=x_out, reach=_u(rng, 0.016, 0.026), z_top=z_top, z_bottom=z_bottom
    )
    handle = sweep_tube(
        path,
        radius=_u(rng, 0.005, 0.0075),
        segments=_TUBE,
        aspect=_u(rng, 0.55, 0.85),
        up=(0, 1, 0),
    )
    return union([body, handle])


def _pen(rng: np.random.Generator) -> Manifold:
    length = _u(rng, 0.13, 0.148)
    radius = _u(rng, 0.004, 0.0053)
    tip_len = _u(rng, 0.015, 0.025)
    zg = np.linspace(tip_len + 0.002, tip_len + 0.032, 8)
    grip = radius * (1.0 + 0.06 * np.sin(np.pi * (zg - zg[0]) / (zg[-1] - zg[0])))
    end = _arc((0.0, length - radius), radius, 0.0, 0.5 * np.pi, 8)
    outline = np.concatenate(
        [
            [[0.0004, 0.0], [0.45 * radius, 0.004], [0.9 * radius, tip_len]],
            np.stack([grip, zg], 1),
            end,
        ]
    )
    outline[-1, 0] = 0.0
    body = _z_to_x(revolve_profile(np.concatenate([[[0.0, 0.0]], outline]), segments=24))
    # the clip lies on the +y side: a pen rests on the table with its clip sideways
    clip = rounded_slab(
        (0.04, 0.0015, 0.003), corner_radius=0.0007, edge_radius=0.0007, segments=8, edge_segments=2
    )
    clip = clip.translate((length - 0.026, radius + 0.0012, 0.0))
    block = rounded_box((0.007, 0.004, 0.0045), radius=0.001, segments=8)
    block = block.translate((length - 0.009, radius, 0.0))
    return union([body, clip, block])


def _phone(rng: np.random.Generator) -> Manifold:
    length, width, thick = _u(rng, 0.14, 0.163), _u(rng, 0.068, 0.077), _u(rng, 0.0075, 0.0092)
    body = rounded_slab(
        (length, width, thick),
        corner_radius=_u(rng, 0.007, 0.011),
        edge_radius=_u(rng, 0.0018, 0.0032),
        segments=32,
        edge_segments=4,
    )
    buttons = [
        rounded_box((0.012, 0.002, 0.0028), radius=0.0008, segments=4).translate(
            (x, 0.5 * width, 0.0)
        )
        for x in (0.18 * length, 0.3 * length)
    ]
    cam = rounded_slab(
        (0.03, 0.028, 0.0024), corner_radius=0.006, edge_radius=0.0008, segments=16, edge_segments=2
    )
    cam = cam.translate((0.5 * length - 0.022, 0.5 * width - 0.02, -0.5 * thick))
    return union([body, cam, *buttons])


def _scissors(rng: np.random.Generator) -> Manifold:
    length = _u(rng, 0.13, 0.20)
    blade_len = length * _u(rng, 0.5, 0.58)
    handle_len = length - blade_len
    t_blade, t_handle = _u(rng, 0.0018, 0.0025), _u(rng, 0.005, 0.007)
    blade_w = _u(rng, 0.007, 0.011)
    x = np.linspace(-0.01, blade_len, 18)
    edge = -0.001 + 0.0015 * (x / blade_len)
    spine = edge + blade_w * (1.0 - np.clip(x / blade_len, 0, 1) ** 1.5) + 0.0004
    blade_2d = np.concatenate([np.stack([x, edge], 1), np.stack([x, spine], 1)[::-1][1:-1]])
    loop_ry = _u(rng, 0.0105, 0.0135)
    parts = []
    for side, loop_scale, z in ((1.0, 1.0, 0.5 * t_blade), (-1.0, 1.35, 1.45 * t_blade)):
        ry = loop_ry * loop_scale
        rx = 0.5 * min(0.5 * handle_len, 0.026 + 0.008 * (loop_scale - 1.0))
        centre = (-handle_len + rx, -side * (0.004 + ry))
        outer = CrossSection.circle(1.0, 32).scale((rx, ry))
        inner = CrossSection.circle(1.0, 32).scale((rx - 0.0035, ry - 0.0035))
        loop = (outer - inner).translate(centre)
        neck = CrossSection.batch_hull(
            [
                CrossSection.circle(0.006, 20),
                CrossSection.circle(0.004, 20).translate(
                    (centre[0] + rx - 0.002, centre[1] + side * (ry - 0.003))
                ),
            ]
        )
        blade = cross_section(blade_2d * np.array([1.0, side]))
        parts.append(extrude_polygon(blade + neck, thickness=t_blade).translate((0, 0, z)))
        parts.append(extrude_polygon(loop, thickness=t_handle).translate((0, 0, z)))
    pivot = cylinder(length=2.0 * t_blade + 0.0015, radius=0.004, segments=16)
    return union([*parts, pivot.translate((0.0, 0.0, t_blade))])


def _screwdriver(rng: np.random.Generator) -> Manifold:
    handle_len, handle_r = _u(rng, 0.08, 0.11), _u(rng, 0.013, 0.017)
    shaft_len, shaft_r = _u(rng, 0.06, 0.14), _u(rng, 0.0025, 0.004)
    back_r, back_h = 0.82 * handle_r, 0.006
    t = np.linspace(-0.5 * np.pi, 0.0, 6)
    back = np.stack([back_r * np.cos(t), back_h + back_h * np.sin(t)], 1)
    u = np.linspace(0.0, 1.0, 24)[1:]
    r = handle_r * (
        0.82 + 0.18 * np.sin(np.pi * np.clip(u / 0.6, 0, 1)) - 0.3 * smoothstep((u - 0.75) / 0.25)
    )
    outline = np.concatenate(
        [
            back,
            np.stack([r, back_h + u * (handle_len - back_h)], 1),
            [[1.8 * shaft_r, handle_len + 0.006], [0.0, handle_len + 0.006]],
        ]
    )
    outline[0, 0] = 0.0
    handle = revolve_profile(outline, segments=_REVOLVE)
    flutes = [
        cylinder(length=0.55 * handle_len, radius=0.22 * handle_r, segments=12).translate(
            (1.08 * handle_r * np.cos(a), 1.08 * handle_r * np.sin(a), 0.45 * handle_len)
        )
        for a in np.linspace(0.0, 2 * np.pi, 6, endpoint=False)
    ]
    handle = difference(handle, flutes)
    shaft = cylinder(length=shaft_len + 0.01, radius=shaft_r, segments=16)
    shaft = shaft.translate((0.0, 0.0, handle_len - 0.01 + 0.5 * (shaft_len + 0.01)))
    z_end = handle_len + shaft_len
    if rng.random() < 0.5:  # flat blade
        ring = cylinder(length=0.0005, radius=shaft_r, segments=16).translate((0, 0, z_end))
        edge = rounded_box((2.1 * shaft_r, 0.0007, 0.0006), radius=0.0002, segments=4)
        tip = hull([ring, edge.translate((0.0, 0.0, z_end + 0.012))])
    else:  # Phillips: a cone
        tip = cylinder(length=0.009, radius=shaft_r, radius_top=0.0006, segments=16)
        tip = tip.translate((0.0, 0.0, z_end + 0.0045))
    return _z_to_x(union([handle, shaft, tip]))


def _stapler(rng: np.random.Generator) -> Manifold:
    length, width, height = _u(rng, 0.13, 0.20), _u(rng, 0.035, 0.05), _u(rng, 0.045, 0.068)
    base = rounded_slab(
        (length, width, 0.010), corner_radius=0.3 * width, edge_radius=0.003, segments=20
    )
    base = base.translate((0.0, 0.0, 0.005))
    hinge = rounded_box((0.03, 0.8 * width, 0.03), radius=0.004, segments=8)
    hinge = hinge.translate((-0.5 * length + 0.016, 0.0, 0.016))
    arm_h = height - 0.016
    arm = rounded_slab(
        (0.95 * length, 0.85 * width, arm_h),
        corner_radius=0.35 * width,
        edge_radius=0.35 * arm_h,
        segments=20,
    )
    tilt = _u(rng, 0.0, 0.03)
    arm = rotated(arm.translate((0.475 * length, 0.0, 0.5 * arm_h)), "y", -tilt)
    arm = arm.translate((-0.5 * length + 0.001, 0.0, 0.016))
    return union([base, hinge, arm])


def _teapot(rng: np.random.Generator) -> Manifold:
    radius, body_h = _u(rng, 0.06, 0.078), _u(rng, 0.08, 0.11)
    lid_h = _u(rng, 0.015, 0.025)
    foot = 0.006
    ez = (body_h - foot) / (0.8 + np.sqrt(1 - 0.45**2))
    zc = foot + 0.8 * ez
    phi = np.linspace(-np.arccos(0.6), np.arccos(0.45), 26)
    body_pts = np.stack([radius * np.cos(phi), zc + ez * np.sin(phi)], 1)
    a = np.linspace(0.0, 0.5 * np.pi, 8)[1:]
    lid_r = 0.47 * radius
    lid = np.stack(
        [0.012 + (lid_r - 0.012) * np.cos(a), body_h + 0.002 + (lid_h - 0.002) * np.sin(a)], 1
    )
    knob = _arc((0.0, body_h + lid_h + 0.011), 0.009, -0.6, 0.5 * np.pi, 7)
    outline = np.concatenate(
        [
            [[0.55 * radius, 0.0]],
            body_pts,
            [[lid_r, body_h], [lid_r, body_h + 0.002]],
            lid,
            [[0.006, body_h + lid_h + 0.004]],
            knob,
        ]
    )
    outline[-1, 0] = 0.0
    body = revolve_profile(np.concatenate([[[0.0, 0.0]], outline]), segments=_REVOLVE)
    spout_len = _u(rng, 0.04, 0.06)
    p0 = np.array([-0.5 * radius, 0.0, 0.35 * body_h])
    p1 = np.array([-(radius + 0.3 * spout_len), 0.0, 0.3 * body_h])
    p2 = np.array([-(radius + spout_len), 0.0, body_h + _u(rng, -0.01, 0.01)])
    t = np.linspace(0.0, 1.0, 20)[:, None]
    path = (1 - t) ** 2 * p0 + 2 * (1 - t) * t * p1 + t**2 * p2
    spout = sweep_tube(path, radius=np.linspace(0.016, 0.0085, 20), segments=_TUBE, up=(0, 1, 0))

    def r_at(z: float) -> float:
        return float(np.interp(z, body_pts[:, 1], body_pts[:, 0]))

    z_top, z_bottom = 0.82 * body_h, 0.3 * body_h
    handle_path = _d_loop(
        x_in=min(r_at(z_top), r_at(z_bottom)) - 0.01,
        x_out=max(r_at(z_top), r_at(z_bottom)) + 0.004,
        reach=_u(rng, 0.028, 0.04),
        z_top=z_top,
        z_bottom=z_bottom,
    )
    handle = sweep_tube(handle_path, radius=0.0065, segments=_TUBE, aspect=0.75, up=(0, 1, 0))
    return union([body, spout, handle])


def _toothbrush(rng: np.random.Generator) -> Manifold:
    length = _u(rng, 0.17, 0.187)
    head_len = 0.028
    neck_x = length - head_len
    x = np.linspace(0.0, neck_x + 0.004, 28)
    bend = _u(rng, 0.002, 0.007)
    z = bend * smoothstep((x - 0.55 * neck_x) / (0.35 * neck_x))
    t = x / neck_x
    radius = 0.0035 + 0.0028 * np.sin(np.pi * np.clip(t / 0.8, 0.0, 1.0)) ** 0.7
    radius[0] = 0.004
    handle = sweep_tube(
        np.stack([x, np.zeros_like(x), z], 1),
        radius=radius,
        segments=_TUBE,
        aspect=0.75,
        up=(0, 1, 0),
    )
    head_w = _u(rng, 0.010, 0.0125)
    head = rounded_slab(
        (head_len, head_w, 0.0045), corner_radius=0.0045, edge_radius=0.0015, segments=16
    )
    head = head.translate((neck_x + 0.5 * head_len, 0.0, z[-1]))
    tuft_h = _u(rng, 0.009, 0.012)
    bristles = rounded_slab(
        (head_len - 0.003, head_w - 0.0017, tuft_h),
        corner_radius=0.003,
        edge_radius=0.0008,
        segments=12,
        edge_segments=2,
    )
    bristles = bristles.translate((neck_x + 0.5 * head_len, 0.0, z[-1] + 0.5 * tuft_h + 0.0015))
    return union([handle, head, bristles])


def _wine_glass(rng: np.random.Generator) -> Manifold:
    foot_r = _u(rng, 0.03, 0.04)
    stem_r = _u(rng, 0.0035, 0.005)
    stem_top = _u(rng, 0.06, 0.10)
    bowl_h = _u(rng, 0.085, 0.115)
    bowl_r = _u(rng, 0.033, 0.044)
    rim_ratio = _u(rng, 0.72, 0.95)
    wall = 0.0025
    height = stem_top + bowl_h
    u = np.linspace(0.0, 1.0, 30)
    u_max = _u(rng, 0.35, 0.55)
    g = np.where(
        u <= u_max,
        np.sin(0.5 * np.pi * np.clip(u / u_max, 0, 1)) ** 0.55,
        1.0 - (1.0 - rim_ratio) * (np.clip(u - u_max, 0, None) / (1 - u_max)) ** 1.6,
    )
    bowl = np.stack([stem_r + (bowl_r - stem_r) * g, stem_top + bowl_h * u], 1)
    outer = np.concatenate(
        [
            [[0.0, 0.0], [foot_r, 0.0], [foot_r, 0.0025], [2.2 * stem_r, 0.008], [stem_r, 0.016]],
            bowl,
        ]
    )
    inner = inner_curve(bowl, wall=wall, top_z=height, floor_z=stem_top + 0.008)
    return revolve_profile(shell_profile(outer, inner, rim_segments=4), segments=_REVOLVE)


def _wrench(rng: np.random.Generator) -> Manifold:
    length = _u(rng, 0.12, 0.24)
    nut = float(np.clip(length * _u(rng, 0.065, 0.085), 0.008, 0.019))
    open_r = 0.8 * nut + 0.006
    ring_r = 0.55 * nut + 0.005
    handle_w = _u(rng, 0.5, 0.65) * 2.0 * ring_r
    thick = float(np.clip(length * 0.03, 0.004, 0.0075))
    x_open, x_ring = 0.5 * length - open_r, -0.5 * length + ring_r
    handle = CrossSection.square((x_open - x_ring, handle_w), center=True).translate(
        (0.5 * (x_open + x_ring), 0.0)
    )
    shape = (
        handle
        + CrossSection.circle(open_r, 40).translate((x_open, 0.0))
        + CrossSection.circle(ring_r, 40).translate((x_ring, 0.0))
    )
    angle_deg = 15.0
    slot = CrossSection.square((2.0 * open_r, nut), center=True).translate((open_r, 0.0))
    slot = (slot + CrossSection.circle(0.5 * nut, 24)).rotate(angle_deg)
    a = np.linspace(0.0, 2 * np.pi, 12, endpoint=False) + np.pi / 12
    star = (
        np.stack([np.cos(a), np.sin(a)], 1)
        * (nut / np.sqrt(3.0))
        * np.where(np.arange(12) % 2 == 0, 1.0, 0.9)[:, None]
    )
    shape = shape - slot.translate((x_open, 0.0)) - cross_section(star + np.array([x_ring, 0.0]))
    return extrude_polygon(shape, thickness=thick)


_FAMILIES: dict[str, Callable[[np.random.Generator], Manifold]] = {
    "apple": _apple,
    "banana": _banana,
    "bottle": _bottle,
    "bowl": _bowl,
    "box": _box,
    "can": _can,
    "cup": _cup,
    "donut": _donut,
    "flashlight": _flashlight,
    "frying_pan": _frying_pan,
    "hammer": _hammer,
    "knife": _knife,
    "light_bulb": _light_bulb,
    "mouse": _mouse,
    "mug": _mug,
    "pen": _pen,
    "phone": _phone,
    "scissors": _scissors,
    "screwdriver": _screwdriver,
    "stapler": _stapler,
    "teapot": _teapot,
    "toothbrush": _toothbrush,
    "wine_glass": _wine_glass,
    "wrench": _wrench,
}
assert tuple(_FAMILIES) == CATEGORIES


def make_object(category: str, seed: int) -> ObjectMesh:
    """One procedural object: the family ``category`` drawn with ``seed``.

    category: a name in ``CATEGORIES``. seed: int >= 0; the same pair always gives
    byte-identical arrays. Returns an ``ObjectMesh`` centred on its bounding box, in metres,
    with ``object_id = f"{category}_{seed:04d}"`` and ``source = "procedural"``.
    """
    if category not in _FAMILIES:
        raise ValueError(f"unknown object category {category!r}; known: {', '.join(CATEGORIES)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    solid = _FAMILIES[category](_rng(category, int(seed)))
    if solid.genus() < 0 or len(solid.decompose()) != 1:
        raise RuntimeError(f"{category} seed {seed}: the parts did not fuse into one solid")
    # merge coplanar facets and edges within 10 µm, then remove the few slivers booleans leave
    verts, faces = manifold_to_arrays(solid.simplify(_SIMPLIFY_TOLERANCE))
    verts, faces = canonical_order(*remove_slivers(verts, faces, min_height=_MIN_HEIGHT))
    verts = verts - 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    return ObjectMesh(
        vertices=verts,
        faces=faces,
        category=category,
        category_id=CATEGORIES.index(category),
        object_id=f"{category}_{int(seed):04d}",
        source="procedural",
    )
