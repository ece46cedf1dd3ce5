"""A differentiable grasp energy on hand vertices, from what a user has at test time.

Guided sampling and test-time refinement (GraspTTA, Jiang et al. ICCV 2021;
DexGraspAnything, Zhong et al. CVPR 2025) move hand parameters down the gradient of a
physical energy. At test time there is no object mesh: the object is seen only through the
single-view cloud's object points (and the Global Perception completion, concatenated by the
caller) and the table plane. This module turns those points into an :class:`ObjectSurface`
(points with outward normals) and scores hands against it.

Terms (each (B, K): B scenes, K hands per scene; camera-frame metres):

- ``penetration``: Σ over hand vertices of their depth inside the object. A vertex v with
  nearest surface point p (normal n) is inside when (v − p)·n < 0; its depth is the
  point-to-plane distance −(v − p)·n (its gradient is −n: it pushes the vertex straight out,
  and unlike |v − p| it does not over-count between sparse samples). Partial-cloud rule: a
  vertex farther than ``max_depth`` (default 3 cm) from every object point is never inside:
  the back of the object is unobserved (the completion covers it only roughly), and a vertex
  there, seen "behind" the nearest observed point, is usually in free space. Optionally
  (``object_surface(max_wall=...)``) thin walls read inside only between their two faces.
- ``surface_pull``: the mean distance to the nearest object point of the contact vertices
  (palm and fingertip zones) that are within ``pull_radius`` of it (DexGraspAnything's
  contact term: draws nearly touching parts into contact, ignores the rest).
- ``fingertips`` (weight 0, off, by default): the mean distance to the object of the
  ``fingertip_count`` (3) nearest of the five fingertips, each fingertip's distance the least
  over its distal-phalanx zone and capped at ``pull_radius`` (farther fingertips feel no
  pull). ``surface_pull`` averages over every palm and fingertip vertex, so a palm resting on
  the object satisfies it with the fingers in the air; this term asks for the three-fingertip
  contact a stable grasp needs (the evaluation's "≥ 3 fingertips within 5 mm").
- ``squeeze`` (metres, 0, off, by default; a setting of ``penetration`` and ``surface_pull``,
  not a term of its own): palm and fingertip-zone vertices may be up to this deep inside the
  object before they count as penetrating, and the pull draws them to that depth (the target
  of a contact vertex at signed distance s is |s + squeeze|) rather than onto the surface: a
  soft finger pad pressing in. The protocol's simulation holds an object only where the hand
  presses into it, so this trades depth for holding (measured in the README).
- ``table``: Σ over vertices of their depth below the table plane raised by ``table_margin``.
- ``joint_limits``: the hand's anatomical box limits, Σ squared violation (rad²).
- ``self_penetration``: finger–finger collisions on the skeleton: points along the bones of
  different fingers closer than ``self_distance`` (default 1.5 cm, about one finger
  thickness: adjacent fingers of the flat hand are 2 cm apart), Σ (self_distance − d)²;
  pairs already closer than that in the rest pose are never counted.
- ``repulsion`` (weight 0, off, by default): between the K hands of ONE scene, so that its
  samples spread over different grasps (the repulsive kernel of Stein-style particle guidance,
  Corso et al. ICLR 2024, on the hands' poses). For grasps i, j of a scene, with wrists
  w = J0(β) + T (β held fixed: the term moves T and R, never the shape) and rotations R,
  k_ij = exp(−½ [(‖w_i − w_j‖ / s_w)² + (δ_ij / s_R)²]), δ_ij = ‖R_i − R_j‖_F / √2
  = 2 sin(θ_ij / 2) (θ_ij the angle of R_iᵀR_j; δ ≈ θ for small angles, and unlike θ it is
  smooth at 0), s_w = ``repulsion_wrist`` (3 cm), s_R = 2 sin(``repulsion_angle`` / 2) (30°).
  Grasp i's term is ½ Σ_{j≠i} k_ij, so the batch sum is Σ_{i<j} k_ij and its gradient moves
  each wrist away from its neighbours: ∂/∂w_i = −Σ_j k_ij (w_i − w_j) / s_w². Hands of
  different scenes never interact. Exactly coincident hands have a zero gradient (symmetry);
  sampled hands never coincide exactly.
- ``obstacles`` (with an obstacle surface, weight 1): the other things on the table near the
  object (a neighbouring object, a wall; ``s2hgrasp.capture.preprocess`` keeps their points)
  as a second point surface whose normals face the camera: the penetration term's sum of
  depths behind their seen faces moved ``obstacle_margin`` (5 mm) toward the camera (within
  ``max_depth``), with no pull, so that the hand does not reach into a neighbour while it
  grasps the object.

Signed distance here is to a point sample, so its magnitude is accurate to about the sample
spacing (a few mm for 2048 points on a hand-sized object). Measured against procedural meshes
(one view raycast from 0.48 m ∪ the unseen surface with 3 mm noise as a stand-in completion,
2048 points, queries within about 1 cm of the surface): on convex objects (apple, box, bottle,
banana) about 90 % of points more than 2 mm inside are read as inside (depth error about
2–3 mm) and about 5 % of points more than 2 mm outside as inside; on thin-walled mugs, bowls
and cups (3–5 mm walls, thinner than the sample spacing) about 40 % of outside points read as
inside, so guidance there errs toward pushing hands off the object.
"""

from __future__ import annotations

import dataclasses
import weakref

import torch
from torch import Tensor

from s2hgrasp.config import check_one_of
from s2hgrasp.geometry.knn import (
    PointGrid,
    build_point_grid,
    farthest_point_sample,
    gather_points,
    grid_nearest,
    knn_points,
)
from s2hgrasp.grasps import energy as synth_energy
from s2hgrasp.hand.lbs import axis_angle_to_matrix
from s2hgrasp.hand.params import BETAS, GLOBAL_ORIENT, HAND_DIM, HAND_POSE, TRANSL
from s2hgrasp.hand.zones import fingertip_labels

__all__ = [
    "ObjectSurface",
    "EnergyWeights",
    "EnergyTerms",
    "estimate_normals",
    "object_surface",
    "point_areas",
    "signed_distance",
    "winding_number",
    "penetration_energy",
    "surface_pull_energy",
    "fingertip_energy",
    "fingertip_positions",
    "table_energy",
    "joint_limit_energy",
    "self_penetration_energy",
    "repulsion_energy",
    "sheet_offsets",
    "grasp_energy",
    "pull_vertex_ids",
    "guidance_vertex_ids",
    "hand_wrists",
]

# MANO joint order: 0 wrist, index 1-3, middle 4-6, pinky 7-9, ring 10-12, thumb 13-15;
# tips (keypoints 16-20): thumb, index, middle, ring, pinky.
FINGER_CHAINS: dict[str, tuple[int, ...]] = {
    "index": (1, 2, 3, 17),
    "middle": (4, 5, 6, 18),
    "pinky": (7, 8, 9, 20),
    "ring": (10, 11, 12, 19),
    "thumb": (13, 14, 15, 16),
}
PULL_ZONES: tuple[str, ...] = ("palm", "thumb_3", "index_3", "middle_3", "ring_3", "pinky_3")
# A query is inside where the winding number exceeds this. ½ is the surface of a closed
# sample; a single view ∪ a coarse completion is rarely closed, and on the measurement of
# object_surface's docstring 0.4 found 92 % of inside vertices (½: 88 %) for 2.2 % of outside
# ones read inside (½: 1.7 %).
WINDING_INSIDE = 0.4
INSIDE_RULES = ("winding", "both", "nearest")
_BONE_STEPS = (0.0, 0.25, 0.5, 0.75)  # skeleton points per bone (plus the fingertip)


@dataclasses.dataclass(frozen=True)
class ObjectSurface:
    """The object as a point sample with outward normals.

    points: (B, M, 3) float, camera-frame metres (observed ∪ completion points).
    normals: (B, M, 3) float, unit, pointing out of the object.
    grid: optional nearest-point lookup built on ``points`` (:func:`object_surface` builds
    one): queries cost O(candidates) instead of O(M); None searches all points.
    sheet_offset: (B, M) float or None; nonzero at points of a thin wall: the signed offset
    along the point's normal of the wall's other face (:func:`sheet_offsets`). There the
    inside is the slab between the two faces, whatever the normal's sign.
    areas: (B, M) float or None, m²: the surface area each point stands for; None: the
    nearest point's normal alone decides what is inside (``_Nearest.depth``). inside_rule, with
    areas: "winding", inside where the point set's generalized winding number
    (:func:`winding_number`) exceeds ``WINDING_INSIDE``, at the depth of the distance to the
    nearest point; "both", inside where the winding number says so and the nearest point's
    normal faces away, at the point-to-plane depth.
    """

    points: Tensor
    normals: Tensor
    grid: PointGrid | None = None
    sheet_offset: Tensor | None = None
    areas: Tensor | None = None
    inside_rule: str = "winding"

    def __post_init__(self) -> None:
        if self.points.ndim != 3 or self.points.shape[-1] != 3:
            raise ValueError(f"points must be (B, M, 3), got {tuple(self.points.shape)}")
        if self.normals.shape != self.points.shape:
            raise ValueError(
                f"normals {tuple(self.normals.shape)} must match points {tuple(self.points.shape)}"
            )
        check_one_of("inside", self.inside_rule, INSIDE_RULES)
        if self.areas is not None and self.areas.shape != self.points.shape[:2]:
            raise ValueError(
                f"areas {tuple(self.areas.shape)} must be {tuple(self.points.shape[:2])}"
            )


@dataclasses.dataclass
class EnergyWeights:
    """Weights and thresholds of :func:`grasp_energy` (plain floats, YAML-configurable).

    Term units: penetration and table are sums of depths over the scored vertices (m; a
    vertex subset scales them by about its share of the hand), surface_pull a mean distance
    (m), joint_limits rad², self_penetration m². The default weights only make each term's
    gradient per offending vertex or pair of order one (e.g. 100 · 2 · 5 mm for two fingers
    1 cm apart); they were not tuned against grasp metrics here.

    pull_radius: metres; contact vertices within it of the object are pulled onto it.
    table_margin: metres; vertices closer than this to the table (or below it) are penalised.
    squeeze: metres; palm and fingertip vertices are pulled to this depth inside the object and
    penetrate only beyond it (0: onto the surface, no allowance; module docstring).
    self_distance: metres; skeleton points of different fingers closer than this collide.
    max_depth: metres; vertices farther than this from every object point are never inside.
    repulsion: weight of the repulsion between the K hands of a scene (0: off, the default;
    its unit is the kernel's, 0..1 per pair). repulsion_wrist: metres, the kernel's wrist
    scale s_w; repulsion_angle: radians, the orientation angle that gives the kernel's
    rotation scale s_R = 2 sin(angle / 2) (module docstring).
    """

    penetration: float = 1.0
    surface_pull: float = 10.0
    table: float = 1.0
    joint_limits: float = 1.0
    self_penetration: float = 100.0
    pull_radius: float = 0.02
    table_margin: float = 0.0
    self_distance: float = 0.015
    max_depth: float = 0.03
    repulsion: float = 0.0
    repulsion_wrist: float = 0.03
    repulsion_angle: float = 0.5235987755982988  # 30°
    fingertips: float = 0.0
    fingertip_count: int = 3
    squeeze: float = 0.0
    obstacles: float = 1.0
    obstacle_margin: float = 0.005


@dataclasses.dataclass(frozen=True)
class EnergyTerms:
    """Every term of :func:`grasp_energy`, (B, K) each, and their weighted sum ``total``.
    repulsion and fingertips: zeros when their weight is 0 (then not computed, not added)."""

    penetration: Tensor
    surface_pull: Tensor
    table: Tensor
    joint_limits: Tensor
    self_penetration: Tensor
    total: Tensor
    repulsion: Tensor
    fingertips: Tensor | None = None  # zeros when its weight is 0 (then not computed)
    obstacles: Tensor | None = None  # zeros without obstacles or with weight 0 (not computed)


# ----------------------------------------------------------------------------------------------
# The object surface
# ----------------------------------------------------------------------------------------------


def _check_cloud(name: str, x: Tensor) -> None:
    if not isinstance(x, Tensor) or x.ndim != 3 or x.shape[-1] != 3:
        shape = tuple(x.shape) if isinstance(x, Tensor) else type(x).__name__
        raise ValueError(f"{name} must be (B, N, 3), got {shape}")


def estimate_normals(
    points: Tensor,
    *,
    k: int = 16,
    observed: Tensor | None = None,
    viewpoint: Tensor | None = None,
    confident_cos: float = 0.3,
    max_rounds: int = 128,
) -> Tensor:
    """Unit outward normals of a point sample by local PCA.

    points: (B, M, 3) float, metres; k: neighbours per point (itself included, clamped to M).
    observed: (B, M) bool or None, the points the camera saw (the single-view cloud's own
    object points, as opposed to completion points); viewpoint: (B, 3) or (3,) camera
    position, default the origin (the camera frame's). Returns (B, M, 3) unit normals (no
    gradient).

    Direction: the eigenvector of the smallest eigenvalue of the covariance of the k nearest
    neighbours. Orientation, in three steps:

    1. seeds. With ``observed``: observed points face the viewpoint (a surface seen from the
       camera faces it; right on concave parts too, e.g. the inside of a bowl seen through
       its opening), except those seen at a grazing angle (|cos| < 0.3 between the normal
       and the view ray), which are left to step 2. Points not observed, or all points
       without ``observed``: where the direction from the cloud's centroid to the point is
       clearly along or against the normal (|cos| > ``confident_cos``), the normal points
       away from the centroid (without ``observed``, the most confident point of each cloud
       is always a seed);
    2. the other points take the sign of their oriented neighbours, propagated over the kNN
       graph for up to ``max_rounds`` rounds. Only neighbours near the point's tangent plane
       (|cos| < 0.5 between the offset and the normal: not on the far face of a thin wall)
       with a nearly parallel normal (|n_i·n_j| > 0.5: not across a sharp edge) vote;
    3. points no vote reached fall back to the centroid rule.

    Failure cases: concave parts that no seed reaches through a smooth sheet, e.g. without
    ``observed``, or the hidden inner wall of a mug in the completion points. The centroid
    rule orients them confidently into the material, so a hand near them reads as inside.
    Walls thinner than the kNN neighbourhood (about 2 sample spacings) mix both faces in the
    PCA and give tilted normals of either sign.
    """
    _check_cloud("points", points)
    B, M, _ = points.shape
    if M < 3:
        raise ValueError(f"need at least 3 points to estimate normals, got {M}")
    if observed is not None and observed.shape != (B, M):
        raise ValueError(f"observed must be ({B}, {M}), got {tuple(observed.shape)}")
    k = max(3, min(k, M))
    with torch.no_grad():
        pts = points.detach()
        idx = knn_points(pts, pts, k).idx  # (B, M, k)
        nbr = gather_points(pts, idx)  # (B, M, k, 3)
        centred = nbr - nbr.mean(dim=2, keepdim=True)
        cov = centred.transpose(-1, -2) @ centred  # (B, M, 3, 3)
        normals = torch.linalg.eigh(cov.double()).eigenvectors[..., 0].to(pts.dtype)

        radial = torch.nn.functional.normalize(pts - pts.mean(dim=1, keepdim=True), dim=-1)
        cos = (normals * radial).sum(-1)  # (B, M)
        centroid_sign = torch.where(cos < 0, -1.0, 1.0).to(pts.dtype)
        if observed is not None:
            eye = torch.zeros(3, dtype=pts.dtype, device=pts.device)
            if viewpoint is not None:
                eye = viewpoint.to(dtype=pts.dtype, device=pts.device)
            eye = eye.expand(B, 3).unsqueeze(1)  # (B, 1, 3)
            towards = (normals * torch.nn.functional.normalize(eye - pts, dim=-1)).sum(-1)
            # A surface seen at a grazing angle gives no reliable side: leave it to the rest.
            obs = observed.to(device=pts.device, dtype=torch.bool)
            seen = obs & (towards.abs() > 0.3)
            sign = torch.where(seen, torch.where(towards < 0, -1.0, 1.0), centroid_sign)
            sign = sign.to(pts.dtype)
            resolved = seen | (~obs & (cos.abs() > confident_cos))
        else:
            sign = centroid_sign
            resolved = cos.abs() > confident_cos
            best = cos.abs().argmax(dim=1)  # (B,)
            resolved[torch.arange(B, device=pts.device), best] = True
        normals = normals * torch.where(resolved, sign, 1.0).unsqueeze(-1)
        offset = torch.nn.functional.normalize(nbr - pts.unsqueeze(2), dim=-1)
        same_sheet = (offset * normals.unsqueeze(2)).sum(-1).abs() < 0.5  # (B, M, k)
        for _ in range(max_rounds):
            if bool(resolved.all()):
                break
            oriented = normals * resolved.unsqueeze(-1).to(pts.dtype)
            agree = (gather_points(oriented, idx) * normals.unsqueeze(2)).sum(-1)  # (B, M, k)
            vote = (agree * (same_sheet & (agree.abs() > 0.5))).sum(-1)
            newly = ~resolved & (vote != 0)
            if not bool(newly.any()):
                break
            flip = torch.where(newly & (vote < 0), -1.0, 1.0).to(pts.dtype)
            normals = normals * flip.unsqueeze(-1)
            resolved = resolved | newly
        normals = normals * torch.where(resolved, 1.0, centroid_sign).unsqueeze(-1)
    return normals


def sheet_offsets(
    points: Tensor, normals: Tensor, *, k: int = 16, max_thickness: float = 0.01
) -> Tensor:
    """Thin walls: where a point's neighbourhood holds a second, parallel sheet.

    points, normals: (B, M, 3). Among the k nearest neighbours of p (normal n), those off
    p's tangent plane (|cos| ≥ 0.5 between p_j − p and n) with a parallel normal
    (|n·n_j| > 0.5) lie on the other face of a wall; their mean offset (p_j − p)·n, when
    shorter than ``max_thickness``, is returned (negative: the other face is behind p).
    Returns (B, M) float, 0 where there is no such sheet.

    Why: a wall thinner than about two sample spacings (mugs, bowls, cups: 3–5 mm) cannot be
    oriented from points (the PCA mixes the faces), and a query beside it may be nearest to a
    sample of the far face. Reading "inside" as "between the two faces" needs no sign.
    It mistakes a narrow air gap between two parts (a handle and its body) for a wall.
    """
    _check_cloud("points", points)
    M = points.shape[1]
    k = max(3, min(k, M))
    with torch.no_grad():
        pts, nrm = points.detach(), normals.detach()
        idx = knn_points(pts, pts, k).idx
        rel = gather_points(pts, idx) - pts.unsqueeze(2)  # (B, M, k, 3)
        along = (rel * nrm.unsqueeze(2)).sum(-1)  # (B, M, k)
        dist = rel.norm(dim=-1).clamp_min(1e-12)
        parallel = (gather_points(nrm, idx) * nrm.unsqueeze(2)).sum(-1).abs() > 0.5
        other = (along.abs() >= 0.5 * dist) & parallel & (along.abs() < max_thickness)
        count = other.sum(-1)
        offset = (along * other).sum(-1) / count.clamp_min(1)
        # Both sides crowded (a point between two sheets): no single wall, keep the normal rule.
        one_side = ((along > 0) & other).sum(-1) * ((along < 0) & other).sum(-1) == 0
        return torch.where((count > 0) & one_side, offset, torch.zeros_like(offset))


def object_surface(
    points: Tensor,
    *,
    k: int = 16,
    max_points: int | None = 2048,
    generator: torch.Generator | None = None,
    grid_padding: float | None = 0.04,
    grid_size: int = 32,
    grid_candidates: int = 32,
    observed: Tensor | None = None,
    viewpoint: Tensor | None = None,
    max_wall: float | None = None,
    inside: str = "nearest",
    completion_offset: float = 0.0,
) -> ObjectSurface:
    """The :class:`ObjectSurface` of object points.

    points: (B, M, 3) float, camera-frame metres: observed object points ∪ completion points.
    max_points: subsample to at most this many points (None keeps all): farthest point
    sampling from index 0 by default (deterministic, even coverage), or a random subset drawn
    with ``generator`` when one is given (faster, reproducible for a seeded generator).
    k: neighbours for :func:`estimate_normals`; observed: (B, M) bool, the points the camera
    saw (not completion points), and viewpoint: (B, 3) or (3,) the camera position (default
    the camera-frame origin): with them the observed normals face the camera, which orients
    concave visible parts right (see :func:`estimate_normals`). Give them when you can.
    completion_offset: metres; points not ``observed`` (completion points) are moved this far
    along their outward normals after the normals are estimated: a completion is uncertain to
    about a centimetre and, from a small training set, tends to be smaller than the object,
    so a positive offset keeps hands off the surface it may have drawn inside the object.
    inside: how a query is found inside the object. "nearest" (default): the nearest point's
    normal faces away from the query. "winding": the generalized winding number of the
    oriented points (:func:`winding_number`, with :func:`point_areas`) exceeds
    ``WINDING_INSIDE`` (0.4). "both": the two agree (the depth is then point-to-plane).
    Measured on hand vertices within 4 cm of the surfaces of twelve objects (sampled and refined
    grasps of the small model on the duck, three procedural objects and
    eight of pybullet's meshes, ``scripts/score_example.py``'s scenes; a single view from
    0.48 m ∪ the model's completion, 1024 points; inside = more than 2 mm deep in the true
    mesh): "nearest" finds 76 % of inside vertices and reads 9.4 % of outside ones as
    inside; "winding" 92 % and 2.2 %. The nearest point's normal fails deep in the object
    (the nearest sample is often a noisy completion point with a tilted normal); the
    winding number sums every point's vote. An open sheet (a wall seen from one side with
    no completion behind it) reads as a thin wall: outside on both sides. Yet "nearest" stays
    the default: refined with the winding test, hands end deeper in the true object (on the
    duck and three of pybullet's meshes, 8 grasps each, mean depth 1.73 cm against 1.20 cm
    for "nearest"; more grasps touch with three fingertips, 97 % against 91 %). The small
    model's completion is off the true surface by more than 2 mm at 75–94 % of its points,
    and on several objects mostly inside it; the winding test trusts that shrunken surface,
    while the nearest rule's false "inside" reads keep hands farther out. With a better
    completion the winding test should be the better choice.
    max_wall: metres or None (default): mark thin walls up to this thick
    (:func:`sheet_offsets`) and read inside there as "between the faces". Off by default:
    on procedural mugs, bowls and cups (3–5 mm walls, 2048 points) it cut the share of
    outside points read as inside from about 40 % to about 20 %, but with a noisy
    completion (σ = 3 mm) on convex objects it halved the share of inside points detected.
    grid_padding: metres; builds a ``grid_size``³ nearest-point lookup over the points'
    bounding box padded by this much (None: no lookup, every query searches all points).
    Queries within the padded box get their exact nearest point but for rare cases (see
    :func:`s2hgrasp.geometry.knn.build_point_grid`); farther queries get a point at least as
    far as the nearest. Keep it above ``max_depth`` and ``pull_radius`` (both count only
    vertices closer than that to the object), so the energy terms are unaffected.
    grid_candidates: points tabulated per cell (more: exact more often in coarse cells).
    """
    _check_cloud("points", points)
    B, M, _ = points.shape
    if observed is not None and observed.shape != (B, M):
        raise ValueError(f"observed must be ({B}, {M}), got {tuple(observed.shape)}")
    if max_points is not None and M > max_points:
        if generator is None:
            idx = farthest_point_sample(points, max_points)
        else:
            gen_device = generator.device
            idx = torch.stack(
                [
                    torch.randperm(M, generator=generator, device=gen_device)[:max_points]
                    for _ in range(B)
                ]
            ).to(points.device)
        points = gather_points(points, idx)
        if observed is not None:
            observed = torch.gather(observed.to(idx.device), 1, idx)
    points = points.detach()
    normals = estimate_normals(points, k=k, observed=observed, viewpoint=viewpoint)
    if completion_offset != 0.0:
        if observed is None:
            raise ValueError("completion_offset needs observed (which points are completion)")
        unseen = (~observed.to(device=points.device, dtype=torch.bool)).to(points.dtype)
        points = points + completion_offset * unseen[..., None] * normals
    grid = None
    if grid_padding is not None:
        grid = build_point_grid(
            points, padding=grid_padding, size=grid_size, candidates=grid_candidates
        )
    offset = None
    if max_wall is not None:
        offset = sheet_offsets(points, normals, k=k, max_thickness=max_wall)
    check_one_of("inside", inside, INSIDE_RULES)
    areas = None if inside == "nearest" else point_areas(points)
    return ObjectSurface(
        points=points,
        normals=normals,
        grid=grid,
        sheet_offset=offset,
        areas=areas,
        inside_rule=inside if areas is not None else "winding",
    )


def point_areas(points: Tensor, *, k: int = 8) -> Tensor:
    """(B, M) the surface area each point of (B, M, 3) points stands for, m²: π r²/k with r
    its distance to its k-th nearest other point (k points share the disc of radius r on a
    locally uniform sample). No gradient."""
    _check_cloud("points", points)
    M = points.shape[1]
    k = max(1, min(k, M - 1))
    with torch.no_grad():
        d2 = knn_points(points.detach(), points.detach(), k + 1).dists[..., -1]
        return torch.pi * d2 / k


_WINDING_CHUNK_VALUES = 1 << 17  # values per (B, chunk, M) intermediate of winding_number


def winding_number(query: Tensor, surface: ObjectSurface, *, chunk: int | None = None) -> Tensor:
    """Generalized winding number of an oriented point set at each query (Barill et al.,
    "Fast winding numbers for soups and clouds", SIGGRAPH 2018), by direct summation:

        w(q) = Σ_i a_i (p_i − q)·n_i / (4π |p_i − q|³)

    about 1 inside a closed, outward-oriented sample and 0 outside, ½ on the surface.
    |p_i − q| is floored at the point's own disc radius √(a_i/π), so a query next to a
    sample does not blow up. query: (B, Q, 3) float, metres; surface: with ``areas``.
    Returns (B, Q), no gradient. Queries are taken ``chunk`` at a time (default: as many as
    keep each (B, chunk, M) intermediate near 2¹⁷ values, which stays in a core's cache; the
    sum is the bottleneck of the winding-number inside test, and cache-sized chunks of one
    coordinate at a time run it 3–6 times faster than whole (B, Q, M, 3) offsets).
    """
    _check_cloud("query", query)
    if surface.areas is None:
        raise ValueError("winding_number needs surface.areas (object_surface(inside='winding'))")
    p, n, a = surface.points, surface.normals, surface.areas
    B, M, _ = p.shape
    if query.shape[0] != B:
        raise ValueError(f"query has {query.shape[0]} scenes, the surface {B}")
    if chunk is None:
        chunk = max(16, _WINDING_CHUNK_VALUES // max(1, B * M))
    floor2 = (a / torch.pi)[:, None, :]  # (B, 1, M)
    weight = (a / (4.0 * torch.pi))[:, None, :]
    p_c = [p[..., i][:, None, :] for i in range(3)]  # (B, 1, M) each
    n_c = [n[..., i][:, None, :] for i in range(3)]
    out = []
    with torch.no_grad():
        q_all = query.detach().to(p.dtype)
        for start in range(0, q_all.shape[1], chunk):
            q = q_all[:, start : start + chunk]  # (B, C, 3)
            # The offsets themselves, not |p|² + |q|² − 2 p·q: that form cancels in float32
            # near the samples, where 1/r³ magnifies the error.
            d = [p_c[i] - q[..., i : i + 1] for i in range(3)]  # (B, C, M) each
            dot = d[0] * n_c[0] + d[1] * n_c[1] + d[2] * n_c[2]  # (p − q)·n
            r2 = torch.maximum(d[0].square() + d[1].square() + d[2].square(), floor2)
            out.append((weight * dot / (r2 * r2.sqrt())).sum(-1))
    return torch.cat(out, dim=1).to(query.dtype)


@dataclasses.dataclass(frozen=True)
class _Nearest:
    """Nearest surface point of each query: offset q − p (differentiable in q), normal of p."""

    offset: Tensor  # (B, Q, 3)
    normal: Tensor  # (B, Q, 3)
    sheet: Tensor | None  # (B, Q) sheet offset of p (0: not a thin wall)
    inside: Tensor | None = None  # (B, Q) bool from the winding number, or None
    rule: str = "winding"  # ObjectSurface.inside_rule

    @property
    def distance(self) -> Tensor:
        # The epsilon keeps the gradient finite for a query exactly on a sample.
        return (self.offset.square().sum(-1) + 1e-12).sqrt()

    @property
    def height(self) -> Tensor:
        """(v − p)·n: signed point-to-plane distance, negative behind the surface."""
        return (self.offset * self.normal).sum(-1)

    @property
    def depth(self) -> Tensor:
        """(B, Q) depth inside the object, 0 outside. With the winding-number test: the
        distance to the nearest point where inside. Else −height behind an ordinary sample;
        at a thin wall, the distance to the nearer face when between the two, else 0."""
        if self.inside is not None:
            if self.rule == "both":
                depth = torch.relu(-self.height)
            else:
                depth = self.distance
            return torch.where(self.inside, depth, torch.zeros_like(depth))
        h = self.height
        depth = torch.relu(-h)
        if self.sheet is None:
            return depth
        lo, hi = self.sheet.clamp(max=0.0), self.sheet.clamp(min=0.0)
        slab = torch.relu(torch.minimum(h - lo, hi - h))
        return torch.where(self.sheet != 0, slab, depth)


def _nearest(query: Tensor, surface: ObjectSurface, *, with_inside: bool = True) -> _Nearest:
    """with_inside: False skips the winding number (for callers that use only distances)."""
    if query.shape[0] != surface.points.shape[0]:
        raise ValueError(
            f"query has {query.shape[0]} scenes, the surface {surface.points.shape[0]}"
        )
    if surface.grid is not None:
        idx = grid_nearest(surface.grid, query, surface.points)  # (B, Q)
    else:
        idx = knn_points(query, surface.points, 1).idx[..., 0]
    p = gather_points(surface.points, idx)
    n = gather_points(surface.normals, idx)
    sheet = None
    if surface.sheet_offset is not None:
        sheet = torch.gather(surface.sheet_offset.detach(), 1, idx)
    inside = None
    if with_inside and surface.areas is not None:
        inside = winding_number(query, surface) > WINDING_INSIDE
    return _Nearest(
        offset=query - p.detach(),
        normal=n.detach(),
        sheet=sheet,
        inside=inside,
        rule=surface.inside_rule,
    )


def signed_distance(query: Tensor, surface: ObjectSurface) -> Tensor:
    """Signed distance to the sampled surface.

    query: (B, Q, 3) float, metres. Returns (B, Q): distance to the nearest surface point,
    negative inside, the sign from that point's normal ((q − p)·n < 0 means inside; at a
    thin wall of ``surface.sheet_offset``, between its two faces means inside).
    Differentiable in query.
    """
    _check_cloud("query", query)
    near = _nearest(query, surface)
    sign = torch.where(near.depth.detach() > 0, -1.0, 1.0).to(query.dtype)
    return sign * near.distance


# ----------------------------------------------------------------------------------------------
# Energy terms: vertices (B, K, V, 3) -> (B, K)
# ----------------------------------------------------------------------------------------------


def _check_vertices(vertices: Tensor) -> tuple[int, int, int]:
    if not isinstance(vertices, Tensor) or vertices.ndim != 4 or vertices.shape[-1] != 3:
        shape = tuple(vertices.shape) if isinstance(vertices, Tensor) else type(vertices).__name__
        raise ValueError(f"vertices must be (B, K, V, 3), got {shape}")
    B, K, V, _ = vertices.shape
    return B, K, V


def _penetration(near: _Nearest, max_depth: float, distance: Tensor | None = None) -> Tensor:
    """(B, Q) depth of each query inside the object (0 outside), see the module docstring.
    distance: ``near.distance`` when the caller has it already."""
    depth = near.depth
    distance = near.distance if distance is None else distance
    valid = distance.detach() < max_depth
    return depth * valid


def penetration_energy(
    vertices: Tensor, surface: ObjectSurface, *, max_depth: float = 0.03
) -> Tensor:
    """Σ over vertices of their depth inside the object (metres).

    vertices: (B, K, V, 3) float, camera-frame metres; surface: B scenes.
    max_depth: metres; a vertex farther than this from every object point is not inside.
    Returns (B, K). A subsample of the vertices scales the sum by about its share of V.
    """
    B, K, V = _check_vertices(vertices)
    near = _nearest(vertices.reshape(B, K * V, 3), surface)
    return _penetration(near, max_depth).view(B, K, V).sum(-1)


def obstacle_depths(
    vertices: Tensor, obstacles: ObjectSurface, *, weights: EnergyWeights
) -> Tensor:
    """(B, K, V) how far each vertex lies behind the seen face of an obstacle moved
    ``weights.obstacle_margin`` toward the camera (0 in front of it; a vertex farther than
    ``weights.max_depth`` from every obstacle point is not inside): the margin keeps hands
    off what the camera saw of a neighbour by about its points' spacing.
    vertices: (B, K, V, 3); obstacles: B scenes."""
    B, K, V = _check_vertices(vertices)
    near = _nearest(vertices.reshape(B, K * V, 3), obstacles)
    depth = torch.relu(weights.obstacle_margin - near.height)
    valid = near.distance.detach() < weights.max_depth
    return (depth * valid).view(B, K, V)


def _pull(distance: Tensor, radius: float) -> Tensor:
    """distance: (B, K, C) -> (B, K) mean over entries within radius (0 when none)."""
    near = (distance.detach() < radius).to(distance.dtype)
    return (distance * near).sum(-1) / near.sum(-1).clamp_min(1.0)


def surface_pull_energy(
    vertices: Tensor, surface: ObjectSurface, *, contact_ids: Tensor, radius: float = 0.02
) -> Tensor:
    """Mean distance to the object of the contact vertices within ``radius`` of it (metres).

    vertices: (B, K, V, 3) float; contact_ids: (C,) long indices into the V axis of
    ``vertices`` (e.g. :func:`pull_vertex_ids`); radius: metres. Returns (B, K); 0 for a hand
    with no contact vertex within radius.
    """
    B, K, _ = _check_vertices(vertices)
    contact = vertices[:, :, contact_ids]  # (B, K, C, 3)
    C = contact.shape[2]
    near = _nearest(contact.reshape(B, K * C, 3), surface, with_inside=False)
    return _pull(near.distance.view(B, K, C), radius)


def fingertip_energy(
    distance: Tensor, finger: Tensor, *, count: int = 3, radius: float = 0.03
) -> Tensor:
    """Mean distance to the object of the ``count`` nearest fingertips (metres).

    distance: (B, K, V) each scored vertex's distance to the object; finger: (V,) long, the
    fingertip 0..4 of each vertex (its distal-phalanx zone, :func:`fingertip_positions`) or −1;
    count: how many fingertips (1..5); radius: metres, distances are capped here (a fingertip
    farther than this is not pulled). A fingertip's distance is the least over its vertices.
    Returns (B, K).
    """
    if distance.ndim != 3 or finger.shape != distance.shape[-1:]:
        raise ValueError(
            f"distance must be (B, K, V) and finger (V,), got {tuple(distance.shape)} and "
            f"{tuple(finger.shape)}"
        )
    if not 1 <= count <= 5:
        raise ValueError(f"fingertip count must be in 1..5, got {count}")
    capped = distance.clamp_max(radius)
    per_finger = []
    for f in range(5):  # five zones: a loop over fingers, not vertices
        ids = torch.nonzero(finger == f).flatten()
        if ids.numel() == 0:
            raise ValueError(f"no scored vertex of fingertip {f}")
        per_finger.append(capped.index_select(-1, ids).amin(-1))
    nearest = torch.stack(per_finger, -1).topk(count, dim=-1, largest=False).values
    return nearest.mean(-1)


def fingertip_positions(hand, vertex_ids: Tensor | None) -> Tensor:
    """(V',) long: the fingertip 0..4 of each scored vertex (``vertex_ids``, None: all), −1
    for the vertices of no distal-phalanx zone (:func:`s2hgrasp.hand.zones.fingertip_labels`,
    the metrics' labels; computed once per hand)."""
    cache = _hand_cache(hand)
    if "fingertip_labels" not in cache:
        labels = fingertip_labels(zones=hand.contact_zones, num_vertices=hand.num_vertices)
        cache["fingertip_labels"] = torch.from_numpy(labels)
    labels = cache["fingertip_labels"]
    return labels if vertex_ids is None else labels[vertex_ids.cpu()]


def table_energy(vertices: Tensor, plane: Tensor, *, margin: float = 0.0) -> Tensor:
    """Σ over vertices of their depth below the table plane raised by ``margin`` (metres).

    vertices: (B, K, V, 3) float; plane: (B, 4) [n, d] with n·x + d = 0, n unit, pointing up
    (away from the table); margin: metres. Returns (B, K).
    """
    B, K, V = _check_vertices(vertices)
    if plane.shape != (B, 4):
        raise ValueError(f"plane must be ({B}, 4), got {tuple(plane.shape)}")
    flat = vertices.reshape(B * K, V, 3)
    planes = plane.repeat_interleave(K, dim=0)  # (B·K, 4)
    return synth_energy.table_energy(vertices=flat, plane=planes, margin=margin).view(B, K)


def joint_limit_energy(hand_pose: Tensor, limits) -> Tensor:
    """Σ squared violation of the anatomical joint limits (rad²).

    hand_pose: (B, K, 45) axis-angle; limits: ``hand.joint_limits``
    (:class:`s2hgrasp.hand.limits.JointLimits`). Returns (B, K); 0 inside the limits.
    """
    if hand_pose.ndim != 3 or hand_pose.shape[-1] != 45:
        raise ValueError(f"hand_pose must be (B, K, 45), got {tuple(hand_pose.shape)}")
    B, K, _ = hand_pose.shape
    return limits.penalty(hand_pose.reshape(B * K, 45)).view(B, K)


@dataclasses.dataclass(frozen=True)
class _Skeleton:
    """Points along the finger bones and the cross-finger pairs to test."""

    weights: Tensor  # (S, 21): point s = Σ_j weights[s, j] keypoint_j (two nonzeros a row)
    pair_i: Tensor  # (Q,) long
    pair_j: Tensor  # (Q,) long
    pair_weights: Tensor  # (Q, 21): weights[pair_i] − weights[pair_j], the pair's offset map


_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _hand_cache(hand) -> dict:
    try:
        return _CACHE.setdefault(hand, {})
    except TypeError:  # not weak-referenceable: no caching
        return {}


def _skeleton_points(joints: Tensor, sk: _Skeleton) -> Tensor:
    """joints (N, 21, 3) -> (N, S, 3). A matrix product: its backward is one more, where
    gathering the bone ends would scatter-add."""
    return torch.matmul(sk.weights, joints)


def _skeleton(hand, *, distance: float, device: torch.device, dtype: torch.dtype) -> _Skeleton:
    cache = _hand_cache(hand)
    key = ("skeleton", distance, device, dtype)
    if key in cache:
        return cache[key]
    bone_a, bone_b, ts, finger = [], [], [], []
    for f, chain in enumerate(FINGER_CHAINS.values()):
        for parent, child in zip(chain[:-1], chain[1:], strict=True):
            for t in _BONE_STEPS:
                bone_a.append(parent)
                bone_b.append(child)
                ts.append(t)
                finger.append(f)
        bone_a.append(chain[-2])  # the fingertip itself
        bone_b.append(chain[-1])
        ts.append(1.0)
        finger.append(f)
    S = len(ts)
    w = torch.zeros(S, 21, dtype=dtype, device=device)
    rows = torch.arange(S, device=device)
    t = torch.tensor(ts, dtype=dtype, device=device)
    w[rows, torch.tensor(bone_a, device=device)] += 1 - t
    w[rows, torch.tensor(bone_b, device=device)] += t
    sk = _Skeleton(
        weights=w,
        pair_i=torch.zeros(0, dtype=torch.long, device=device),
        pair_j=torch.zeros(0, dtype=torch.long, device=device),
        pair_weights=torch.zeros(0, 21, dtype=dtype, device=device),
    )
    with torch.no_grad():
        rest = hand.forward_vector(torch.zeros(1, HAND_DIM, device=hand.device, dtype=hand.dtype))
        pts = _skeleton_points(rest.joints.to(device=device, dtype=dtype), sk)[0]
    fid = torch.tensor(finger, device=device)
    i, j = torch.triu_indices(len(ts), len(ts), offset=1, device=device)
    keep = (fid[i] != fid[j]) & ((pts[i] - pts[j]).norm(dim=-1) >= distance)
    i, j = i[keep], j[keep]
    sk = dataclasses.replace(sk, pair_i=i, pair_j=j, pair_weights=w[i] - w[j])
    cache[key] = sk
    return sk


def self_penetration_energy(
    joints: Tensor, vertices: Tensor | None, hand, *, distance: float = 0.015
) -> Tensor:
    """Finger–finger collisions: Σ (distance − d)² over skeleton points of different fingers.

    joints: (B, K, 21, 3) keypoints (16 MANO joints, then 5 tips); vertices: (B, K, V, 3) or
    None, not used by the skeleton test (accepted so that callers can pass the posed hand);
    hand: the hand layer (for its rest pose); distance: metres, the closest two fingers'
    bone axes may come (about one finger thickness). Points are taken at 0, ¼, ½, ¾ of each
    phalanx and at the fingertip; pairs closer than ``distance`` in the rest pose are
    skipped. Returns (B, K) in m².
    """
    del vertices
    if joints.ndim != 4 or joints.shape[-2:] != (21, 3):
        raise ValueError(f"joints must be (B, K, 21, 3), got {tuple(joints.shape)}")
    B, K = joints.shape[:2]
    sk = _skeleton(hand, distance=distance, device=joints.device, dtype=joints.dtype)
    # The offset of every pair is linear in the keypoints: one matrix product (Q, 21) x (21, 3)
    # per hand, whose backward is another, instead of gathering Q pairs of points (the same
    # sum as grasps.energy.self_penetration_energy with spheres of radius distance / 2).
    diff = torch.matmul(sk.pair_weights, joints.reshape(B * K, 21, 3))  # (B·K, Q, 3)
    gap = (diff.square().sum(-1) + 1e-12).sqrt()
    return torch.relu(distance - gap).square().sum(-1).view(B, K)


def repulsion_energy(
    wrist: Tensor, global_orient: Tensor, *, wrist_scale: float, angle_scale: float
) -> Tensor:
    """Repulsion between the K hands of each scene (module docstring).

    wrist: (B, K, 3) float wrist-joint positions, metres; global_orient: (B, K, 3) axis-angle
    orientations; wrist_scale: metres (s_w); angle_scale: radians (s_R = 2 sin(angle / 2)).
    Returns (B, K): ½ Σ_{j≠i} k_ij per hand, differentiable in both inputs; 0 for K = 1.
    """
    if wrist.ndim != 3 or wrist.shape[-1] != 3 or global_orient.shape != wrist.shape:
        raise ValueError(
            f"wrist and global_orient must be (B, K, 3), got {tuple(wrist.shape)} and "
            f"{tuple(global_orient.shape)}"
        )
    if not (wrist_scale > 0 and 0 < angle_scale <= torch.pi):
        raise ValueError("repulsion scales must be > 0 (the angle at most π)")
    B, K, _ = wrist.shape
    R = axis_angle_to_matrix(global_orient)  # (B, K, 3, 3)
    d2 = (wrist.unsqueeze(2) - wrist.unsqueeze(1)).square().sum(-1)  # (B, K, K)
    trace = torch.einsum("bkij,blij->bkl", R, R)  # tr(R_kᵀ R_l)
    delta2 = (3.0 - trace).clamp_min(0.0)  # ‖R_k − R_l‖²_F / 2 = 4 sin²(θ / 2)
    s_rot = 2.0 * torch.sin(torch.as_tensor(angle_scale / 2.0, dtype=wrist.dtype))
    kernel = torch.exp(-0.5 * (d2 / wrist_scale**2 + delta2 / s_rot**2))
    off = ~torch.eye(K, dtype=torch.bool, device=wrist.device)
    return 0.5 * (kernel * off).sum(-1)


def hand_wrists(H: Tensor, hand) -> Tensor:
    """(B, K, 3) wrist-joint positions of (B, K, 61) hands: J0(β) + T (global rotation turns the
    hand about its wrist), differentiable in T, β detached."""
    B, K, _ = H.shape
    betas = H[..., BETAS].detach().reshape(B * K, -1)
    return hand.rest_joints(betas)[:, 0].view(B, K, 3) + H[..., TRANSL]


def hand_repulsion(H: Tensor, hand, *, weights: EnergyWeights) -> Tensor:
    """:func:`repulsion_energy` of (B, K, 61) hands: wrist J0(β) + T (β detached), R."""
    return repulsion_energy(
        hand_wrists(H, hand),
        H[..., GLOBAL_ORIENT],
        wrist_scale=weights.repulsion_wrist,
        angle_scale=weights.repulsion_angle,
    )


# ----------------------------------------------------------------------------------------------
# Vertex sets and the full energy
# ----------------------------------------------------------------------------------------------


def pull_vertex_ids(hand) -> Tensor:
    """(C,) long sorted ids of the pulled contact vertices: the palm and fingertip zones."""
    zones = hand.contact_zones
    return torch.unique(torch.cat([zones[name] for name in PULL_ZONES]))


def guidance_vertex_ids(hand, *, num_samples: int = 400) -> Tensor:
    """(V',) long sorted vertex ids for fast guidance: a farthest-point subsample of the rest
    hand (``num_samples`` vertices, deterministic) ∪ every contact-zone vertex."""
    cache = _hand_cache(hand)
    key = ("vertex_ids", num_samples)
    if key not in cache:
        with torch.no_grad():
            rest = hand.forward_vector(
                torch.zeros(1, HAND_DIM, device=hand.device, dtype=hand.dtype)
            ).vertices
            n = min(num_samples, rest.shape[1])
            fps = farthest_point_sample(rest, n)[0]
        cache[key] = torch.unique(torch.cat([fps, hand.contact_vertex_ids]))
    return cache[key]


def grasp_energy(
    H: Tensor,
    *,
    hand,
    surface: ObjectSurface,
    plane: Tensor,
    weights: EnergyWeights,
    vertex_ids: Tensor | None = None,
    obstacles: ObjectSurface | None = None,
) -> EnergyTerms:
    """Energy of K hands per scene against the scene's object surface and table.

    H: (B, K, 61) camera-frame hand parameters [betas | hand_pose | global_orient | transl];
    hand: the hand layer; surface: B scenes; plane: (B, 4) table plane, n up;
    vertex_ids: (V',) long subset of hand vertices to score (None: all; see
    :func:`guidance_vertex_ids`); pulled contact vertices outside the subset are not pulled.
    obstacles: the other things on the table (B scenes, normals facing the camera), or None:
    their term is the penetration term's sum of depths, weighted ``weights.obstacles``, with
    nothing pulled onto them.
    The K hands of a scene interact only through ``repulsion`` (when its weight is not 0).
    Returns :class:`EnergyTerms`, (B, K) each, differentiable in H.
    """
    if not isinstance(H, Tensor) or H.ndim != 3 or H.shape[-1] != HAND_DIM:
        shape = tuple(H.shape) if isinstance(H, Tensor) else type(H).__name__
        raise ValueError(f"H must be (B, K, {HAND_DIM}), got {shape}")
    B, K, _ = H.shape
    if surface.points.shape[0] != B:
        raise ValueError(f"H has {B} scenes, the surface {surface.points.shape[0]}")
    pull_ids = pull_vertex_ids(hand).to(H.device)
    if vertex_ids is not None:
        vertex_ids = vertex_ids.to(H.device)
    # Only the scored vertices are skinned.
    flat = H.reshape(B * K, HAND_DIM)
    if vertex_ids is None:
        out = hand.forward_vector(flat)
    else:
        out = hand.forward_vector(flat, vertex_ids=vertex_ids)
    verts = out.vertices
    if vertex_ids is not None:
        contact_pos = torch.nonzero(torch.isin(vertex_ids, pull_ids)).flatten()
    else:
        contact_pos = pull_ids
    V = verts.shape[1]
    verts = verts.reshape(B, K, V, 3)
    joints = out.joints.view(B, K, 21, 3)

    # One nearest-point search serves penetration and pull.
    near = _nearest(verts.reshape(B, K * V, 3), surface)
    dist = near.distance
    depth = _penetration(near, weights.max_depth, dist).view(B, K, V)
    pull_dist = dist.view(B, K, V).index_select(2, contact_pos)
    if weights.squeeze > 0:  # contact vertices press this far in (soft finger pads)
        tolerance = torch.zeros(V, dtype=depth.dtype, device=depth.device)
        tolerance[contact_pos] = weights.squeeze
        inside = depth.index_select(2, contact_pos).detach() > 0
        signed = torch.where(inside, -pull_dist, pull_dist)
        pull_dist = (signed + weights.squeeze).abs()
        depth = torch.relu(depth - tolerance)
    penetration = depth.sum(-1)
    surface_pull = _pull(pull_dist, weights.pull_radius)
    table = table_energy(verts, plane, margin=weights.table_margin)
    joint_limits = joint_limit_energy(H[..., HAND_POSE], hand.joint_limits)
    self_pen = self_penetration_energy(joints, verts, hand, distance=weights.self_distance)
    total = (
        weights.penetration * penetration
        + weights.surface_pull * surface_pull
        + weights.table * table
        + weights.joint_limits * joint_limits
        + weights.self_penetration * self_pen
    )
    fingertips = torch.zeros_like(total)
    if weights.fingertips != 0:  # off: not computed, so the total is bit for bit the same
        finger = fingertip_positions(hand, vertex_ids).to(H.device)
        fingertips = fingertip_energy(
            dist.view(B, K, V),
            finger,
            count=weights.fingertip_count,
            radius=weights.pull_radius,
        )
        total = total + weights.fingertips * fingertips
    repulsion = torch.zeros_like(total)
    if weights.repulsion != 0:  # off: not computed, so the total is bit for bit the same
        repulsion = hand_repulsion(H, hand, weights=weights)
        total = total + weights.repulsion * repulsion
    obstacle = torch.zeros_like(total)
    if obstacles is not None and weights.obstacles != 0:  # else the total is bit for bit the same
        if obstacles.points.shape[0] != B:
            raise ValueError(f"H has {B} scenes, the obstacles {obstacles.points.shape[0]}")
        obstacle = obstacle_depths(verts, obstacles, weights=weights).sum(-1)
        total = total + weights.obstacles * obstacle
    return EnergyTerms(
        penetration=penetration,
        surface_pull=surface_pull,
        table=table,
        joint_limits=joint_limits,
        self_penetration=self_pen,
        total=total,
        repulsion=repulsion,
        fingertips=fingertips,
        obstacles=obstacle,
    )
