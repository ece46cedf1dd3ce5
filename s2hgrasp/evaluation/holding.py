"""Why grasps hold or not: contact geometry of scored grasps against the true object (analysis).

Used by ``scripts/diagnose_holding.py`` on the per-grasp records of ``scripts/eval.py``; it
reads the true meshes, so it is for understanding results, never for a generator.

- :func:`contact_balance`: ‖Σ nᵢ‖ / count over a hand's contacts, nᵢ the outward normal of the
  surface at contact i: 0 when the contacts surround the object, 1 when they are all on one
  side. A hand fixed in space holds an object in the protocol's simulation only by pressing on
  it from opposite sides, so a low balance is what holding needs.
- :func:`unseen_fingertips`: for each fingertip near the object, whether the nearest surface
  point is one the camera did not see.
- :func:`supports_from_below`: whether a contact lies where the surface faces down, so that
  gravity presses the object onto the hand (a hand fixed in space holds that way without
  pressing in).
- :func:`thumb_opposes`: whether the thumb's contacts face the other digits' and the palm's
  from the opposite side of the object (a pinch, the other way to hold without support).
- :func:`random_directions` and :func:`shift_agreement`: how far one grasp's simulation
  displacement survives a small rigid shift of the hand (``scripts/diagnose_sim_noise.py``):
  whether a single grasp holds can hinge on a fraction of a millimetre, which bounds what any
  ranking of grasps from an estimated object can achieve.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree

__all__ = [
    "HELD_CM",
    "ShiftAgreement",
    "SurfaceSample",
    "contact_balance",
    "random_directions",
    "shift_agreement",
    "supports_from_below",
    "thumb_opposes",
    "unseen_fingertips",
]

# A grasp "keeps" the object when the simulation moves it less than this (cm): the threshold
# of the README's holding tables.
HELD_CM = 2.0


class SurfaceSample:
    """Points on a surface with outward unit normals, and a nearest-point query.

    points, normals: (P, 3) float; hidden: (P,) bool or None, the points no camera saw.
    """

    def __init__(
        self, points: np.ndarray, normals: np.ndarray, hidden: np.ndarray | None = None
    ) -> None:
        points = np.asarray(points, dtype=np.float64)
        normals = np.asarray(normals, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or normals.shape != points.shape:
            raise ValueError(
                f"points and normals must both be (P, 3), got {points.shape}, {normals.shape}"
            )
        if len(points) == 0:
            raise ValueError("a surface sample needs at least one point")
        self.points, self.normals = points, normals
        self.hidden = None if hidden is None else np.asarray(hidden, dtype=bool)
        self.tree = cKDTree(points)

    def nearest(self, query: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """query (Q, 3) -> (distance (Q,), signed height (Q,), index (Q,)): the height is
        (q − p)·n of the nearest point p, negative behind (inside) the surface."""
        q = np.asarray(query, dtype=np.float64)
        dist, idx = self.tree.query(q)
        height = ((q - self.points[idx]) * self.normals[idx]).sum(-1)
        return dist, height, idx


def _contacts(
    vertices: np.ndarray, surface: SurfaceSample, contact: float, radius: float
) -> tuple[np.ndarray, np.ndarray]:
    """(touching (V,) bool, nearest index (V,)): vertices less than ``contact`` metres above
    the surface (or inside it) and within ``radius`` of it."""
    dist, height, idx = surface.nearest(vertices)
    return (height < contact) & (dist < radius), idx


def contact_balance(
    vertices: np.ndarray, surface: SurfaceSample, *, contact: float = 0.002, radius: float = 0.01
) -> float:
    """‖Σ nᵢ‖ / count over the hand's contact vertices: those less than ``contact`` metres
    above the surface (or inside it) and within ``radius`` of it; nᵢ the outward normal of the
    nearest surface point. 1.0 (one-sided) when the hand has no contact. vertices: (V, 3)."""
    touching, idx = _contacts(vertices, surface, contact, radius)
    if not touching.any():
        return 1.0
    return float(np.linalg.norm(surface.normals[idx[touching]].sum(0)) / touching.sum())


def unseen_fingertips(
    vertices: np.ndarray,
    surface: SurfaceSample,
    fingertip_of_vertex: np.ndarray,
    *,
    near: float = 0.03,
) -> tuple[int, int]:
    """(fingertips near the object whose nearest surface point is unseen, fingertips near the
    object). A fingertip's position is its vertex of least signed height; it is near when
    that height is within ``near`` metres of the surface. vertices: (V, 3);
    fingertip_of_vertex: (V,) 0..4 for fingertip vertices, −1 elsewhere."""
    if surface.hidden is None:
        raise ValueError("unseen_fingertips needs a surface sample with its hidden mask")
    _, height, idx = surface.nearest(vertices)
    unseen = total = 0
    for f in range(5):
        ids = np.flatnonzero(fingertip_of_vertex == f)
        if len(ids) == 0:
            continue
        best = ids[np.argmin(height[ids])]
        if abs(height[best]) < near:
            total += 1
            unseen += int(surface.hidden[idx[best]])
    return unseen, total


def supports_from_below(
    vertices: np.ndarray,
    surface: SurfaceSample,
    up: np.ndarray,
    *,
    contact: float = 0.002,
    radius: float = 0.01,
    facing_down: float = 0.3,
) -> bool:
    """Whether a contact vertex (as in :func:`contact_balance`) touches the surface where its
    outward normal n faces down: n·up < −``facing_down`` (0.3: more than about 17° below the
    horizontal). up: (3,) the direction opposite to gravity (the table normal)."""
    up = np.asarray(up, dtype=np.float64)
    up = up / np.linalg.norm(up)
    touching, idx = _contacts(vertices, surface, contact, radius)
    return bool((surface.normals[idx[touching]] @ up < -facing_down).any())


def thumb_opposes(
    vertices: np.ndarray,
    surface: SurfaceSample,
    zone_of_vertex: np.ndarray,
    *,
    contact: float = 0.002,
    radius: float = 0.01,
    max_cos: float = -0.3,
) -> bool:
    """Whether the thumb's contacts oppose the rest of the hand's: the mean outward normal of
    the surface at the thumb's contact vertices and the mean at the other digits' and the
    palm's make an angle whose cosine is below ``max_cos`` (−0.3: more than about 107°).
    zone_of_vertex: (V,) int, 1 for thumb vertices, 0 for the other digits and the palm, −1
    for vertices of neither (see ``s2hgrasp.hand.zones``). False when either side has no
    contact."""
    zone = np.asarray(zone_of_vertex)
    touching, idx = _contacts(vertices, surface, contact, radius)
    means = []
    for side in (1, 0):
        k = touching & (zone == side)
        if not k.any():
            return False
        m = surface.normals[idx[k]].sum(0)
        norm = np.linalg.norm(m)
        if norm < 1e-12:  # contacts all round on one side of the split: no direction
            return False
        means.append(m / norm)
    return bool(means[0] @ means[1] < max_cos)


def random_directions(count: int, rng: np.random.Generator) -> np.ndarray:
    """(count, 3) unit vectors uniform on the sphere (normalised Gaussian draws)."""
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    d = rng.normal(size=(count, 3))
    norm = np.linalg.norm(d, axis=1, keepdims=True)
    while np.any(norm < 1e-12):  # a zero draw has no direction: draw those again
        bad = norm[:, 0] < 1e-12
        d[bad] = rng.normal(size=(int(bad.sum()), 3))
        norm = np.linalg.norm(d, axis=1, keepdims=True)
    return d / norm


@dataclasses.dataclass(frozen=True)
class ShiftAgreement:
    """How the displacements of the same grasps compare before and after a shift.

    rank_correlation: Spearman's ρ between the two (NaN when either is constant or fewer than
    two grasps); agreement: share of grasps that keep the object (< ``held_cm``) both times or
    neither; held_before / held_after: share that keep it; still_held: share of those that kept
    it before that still keep it after (NaN when none did).
    """

    rank_correlation: float
    agreement: float
    held_before: float
    held_after: float
    still_held: float


def shift_agreement(
    before: np.ndarray, after: np.ndarray, *, held_cm: float = HELD_CM
) -> ShiftAgreement:
    """Compare displacements (cm) of the same grasps before and after a change (1-D arrays of
    one length, at least one grasp)."""
    from scipy.stats import rankdata

    from s2hgrasp.evaluation.report import correlation

    a, b = np.asarray(before, dtype=np.float64), np.asarray(after, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1 or len(a) == 0:
        raise ValueError(
            f"shift_agreement needs two non-empty 1-D arrays of one length, got {a.shape}, "
            f"{b.shape}"
        )
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("shift_agreement: displacements must be finite")
    ha, hb = a < held_cm, b < held_cm
    return ShiftAgreement(
        rank_correlation=correlation(rankdata(a), rankdata(b)),
        agreement=float(np.mean(ha == hb)),
        held_before=float(ha.mean()),
        held_after=float(hb.mean()),
        still_held=float(hb[ha].mean()) if ha.any() else float("nan"),
    )
