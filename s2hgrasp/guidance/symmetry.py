"""The unseen back of an object from its seen front, by mirror symmetry.

A single view sees the front of the object; the energy of guidance must also know where the
back is, or a hand that reaches behind the object sinks into it unnoticed. Most objects that
stand on a table are mirror symmetric about some vertical plane (bottles, cans, cups, boxes,
fruit, most tools lying flat), and for a rotationally symmetric object every vertical plane
through its axis is one. Classical shape completion for grasping uses this prior (Bohg et al.,
"Mind the gap", ICRA 2011): reflect the observed points through a vertical plane behind them.

Here the plane contains the table normal n, passes through a centre c, and faces the camera:
its normal u is the horizontal part (perpendicular to n) of the ray from the camera to c. A
point p maps to p − 2((p − c)·u) u: its height above the table and its position across the
view are kept, its depth is reflected about c. Only c's depth along u matters.

By default (``GuidanceConfig.mirror_centre``) :func:`view_centre` estimates the centre from the
observed points alone under a vertical-cylinder assumption: for a cylinder of radius R seen from
the side, points spread evenly across the image width span 2R laterally and their mean lies
πR/4 in front of the axis, so c = mean + (π/4)·(half the lateral extent)·u. The alternative is
the centroid of a model's completion: within about 1 cm of the true centre on views like the
training cameras, but several centimetres too near the camera on views unlike them, where the
mirror then lies in front of the object's own front.

Measured with the shipped model on 17 scenes outside every benchmark split (``scripts/
score_example.py``'s duck, seven procedural objects of seeds 90001+ and nine pybullet meshes;
8 refined grasps each, learning rate 0.015, against the true meshes): observed points ∪ the
completion give depth 0.54 cm, volume 2.62 cm³, ≥ 3 fingertips 41%, displacement 4.94 cm;
observed ∪ mirrored (completion centroid as centre) 0.35 cm, 2.86 cm³, 74%, 5.55 cm; observed ∪
mirrored about :func:`view_centre` 0.36 cm, 3.14 cm³, 57%, 4.85 cm (unguided: 1.58 cm,
10.08 cm³, 55%, 0.99 cm: deep hands wedge the object, and refined ones that only touch it do
not hold it in the simulation).

:func:`silhouette_centre` is the other estimate from the observed points: on the 200 View-test
scenes of ``data/built/medium_cams`` it lies 1.3 cm from the true centre of mass on average,
where :func:`view_centre` lies 3.8 cm behind it (a camera above the object sees its top or inside,
which the cylinder rule counts as front). Yet refined hands held worse with it (README, "Why
refined hands do not hold"): a back that close to the front confuses the nearest-point inside
test, so ``view_centre`` stays the default.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

__all__ = [
    "CYLINDER_DEPTH",
    "SILHOUETTE_SHARE",
    "mirror_direction",
    "mirror_points",
    "silhouette_centre",
    "view_centre",
]

CYLINDER_DEPTH = math.pi / 4
"""Mean depth of a vertical cylinder's visible points in front of its axis, in radii."""


def _check(points: Tensor, plane: Tensor) -> Tensor:
    if not isinstance(points, Tensor) or points.ndim != 2 or points.shape[-1] != 3:
        shape = tuple(points.shape) if isinstance(points, Tensor) else type(points).__name__
        raise ValueError(f"points must be (N, 3), got {shape}")
    if len(points) == 0:
        raise ValueError("points must not be empty")
    if not bool(torch.isfinite(points).all()):
        raise ValueError("points must be finite")
    if plane.shape != (4,):
        raise ValueError(f"plane must be (4,) [n, d], got {tuple(plane.shape)}")
    n = plane[:3].to(points.dtype)
    norm = n.norm()
    if not bool(torch.isfinite(norm)) or float(norm) < 1e-9:
        raise ValueError("plane normal must be finite and non-zero")
    return n / norm


def _horizontal(at: Tensor, n: Tensor, viewpoint: Tensor | None) -> Tensor:
    """:func:`mirror_direction` for a unit normal ``n`` (inputs already checked)."""
    eye = torch.zeros(3, dtype=at.dtype, device=at.device) if viewpoint is None else viewpoint
    ray = at - eye.to(at)
    horizontal = ray - (ray @ n) * n
    length = horizontal.norm()
    if float(length) < 1e-6 * max(float(ray.norm()), 1e-12):
        raise ValueError("the camera looks straight down on the object: no mirror plane")
    return horizontal / length


def _view_centre(points: Tensor, n: Tensor, viewpoint: Tensor | None) -> Tensor:
    """:func:`view_centre` for a unit normal ``n`` (inputs already checked)."""
    mean = points.mean(0)
    u = _horizontal(mean, n, viewpoint)
    lateral = points @ torch.linalg.cross(n, u)
    half = 0.5 * (lateral.max() - lateral.min())
    return mean + CYLINDER_DEPTH * half * u


SILHOUETTE_SHARE = 0.1
"""Share of the half-width at each lateral end whose points make the silhouette band."""


def _silhouette_centre(points: Tensor, n: Tensor, viewpoint: Tensor | None) -> Tensor:
    """:func:`silhouette_centre` for a unit normal ``n`` (inputs already checked)."""
    eye = torch.zeros(3, dtype=points.dtype, device=points.device)
    if viewpoint is not None:
        eye = viewpoint.to(points)
    mean = points.mean(0)
    u = _horizontal(mean, n, viewpoint)
    lateral = points @ torch.linalg.cross(n, u)
    lo, hi = lateral.min(), lateral.max()
    half, mid = 0.5 * (hi - lo), 0.5 * (hi + lo)
    band = (lateral - mid).abs() >= (1.0 - SILHOUETTE_SHARE) * half
    centre = mean + ((points[band] @ u).mean() - mean @ u) * u
    # The rays that graze a round object of radius R at distance D touch it R²/D in front of
    # its centre along the ray; the horizontal part of that offset is R²·D_h/D².
    ray = centre - eye
    horizontal = (ray - (ray @ n) * n).norm()
    return centre + (half.square() * horizontal / ray.square().sum().clamp_min(1e-12)) * u


def silhouette_centre(points: Tensor, plane: Tensor, viewpoint: Tensor | None = None) -> Tensor:
    """(3,) the object's centre from its observed points (N, 3) alone, by its silhouette: the
    points at the two lateral ends of the view (the outer ``SILHOUETTE_SHARE`` of the
    half-width on each side) are near where the camera's rays graze the object, which for a
    round object is at the depth of its centre, up to the perspective offset R²/D that is
    added back. The band's points also include some of the front curving toward the camera:
    for a cylinder seen level they lie 0.29 R in front of the axis on average. Unlike
    :func:`view_centre` it does not assume that the visible points are a cylinder's side, so a
    top or an inside in view does not pull it back."""
    return _silhouette_centre(points, _check(points, plane), viewpoint)


def mirror_direction(at: Tensor, plane: Tensor, viewpoint: Tensor | None = None) -> Tensor:
    """(3,) unit u: the horizontal (⊥ the plane's normal) direction from ``viewpoint`` (default
    the camera-frame origin) to the point ``at`` (3,). Raises when the camera looks straight
    down on ``at`` (no horizontal direction)."""
    return _horizontal(at, _check(at.reshape(1, 3), plane), viewpoint)


def view_centre(points: Tensor, plane: Tensor, viewpoint: Tensor | None = None) -> Tensor:
    """(3,) the object's centre from its observed points (N, 3) alone (module docstring): their
    mean moved back along :func:`mirror_direction` by π/4 of half their lateral extent."""
    return _view_centre(points, _check(points, plane), viewpoint)


def mirror_points(
    points: Tensor,
    *,
    plane: Tensor,
    centre: Tensor | None = None,
    viewpoint: Tensor | None = None,
) -> Tensor:
    """The observed object points (N, 3) reflected through the vertical plane of the module
    docstring: (N, 3), same dtype. plane: (4,) table plane [n, d] (n need not be unit);
    centre: (3,) a point of the mirror plane (default :func:`view_centre`); viewpoint: (3,)
    camera position (default the origin, the camera frame's)."""
    n = _check(points, plane)
    if centre is None:
        centre = _view_centre(points, n, viewpoint)
    centre = centre.to(points)
    if centre.shape != (3,) or not bool(torch.isfinite(centre).all()):
        raise ValueError(f"centre must be a finite (3,), got {tuple(centre.shape)}")
    u = _horizontal(centre, n, viewpoint)
    return points - 2.0 * ((points - centre) @ u)[:, None] * u
