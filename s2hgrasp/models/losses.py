"""Loss terms of S2HGrasp (paper, sec. 3.2–3.3) and their weights.

All inputs are in the model's re-centred frame, metres; every term is a scalar averaged over the
batch. Symbols follow the paper:

- ``param_loss``: L_param = |Ĥ_0 − H_0|, L1 on the *normalized* 61-vector (mean over entries).
- ``vertex_loss``: L_V = ||V̂ − P^h||², squared distance per vertex between the hand posed by
  Ĥ_0 and by H_0, summed over xyz, averaged over vertices.
- ``cmap_loss``: L_cmap = Σ_i D(P_i^o) over object points with D ≤ τ, where
  D(P_i^o) = min_j ||V^p_j − P_i^o||² over the hand's contact vertices V^p. The set of points
  counted (the contact map) is taken from the *ground-truth* hand by default; with the predicted
  hand, a hand far from the object would have an empty contact map and zero loss (a degenerate
  minimum of the literal equation). ``mask_from="pred"`` gives the literal form.
- ``penetration_loss``: L_penetr = mean over object points inside the hand of the squared
  distance to the nearest hand vertex, in cm² (the one term not in m²: see its docstring).
  Inside test (GraspTTA / ContactOpt style, differentiable enough because the mask is
  piecewise constant): a point is inside when it lies behind the outward normal of its nearest
  hand vertex, ``(p − v) · n_v < 0``, and within ``max_dist`` of that vertex (far points are
  never inside a hand a few cm thick; the gate removes false positives behind concave parts of
  the mesh).
- ``plane_loss``: L_plane = Σ over hand vertices behind the table plane of their distance to it.
- ``completed_cloud``: P^C = {GSP points whose squared distance to the input object points is
  ≥ θ} ∪ input object points, the cloud on which L_cmap and L_penetr are computed.

Speed (the same values and gradients up to float round-off): the nearest-neighbour searches run
only from the points that can count. The hand losses keep the valid points inside the hand's
bounding box grown by their distance gate (``_near_box``: max_dist for L_penetr, τ for L_cmap),
so table points, dropped completion points and points far from the hand never enter a search;
on the CPU each sample is searched alone (no padding to the batch's largest count), elsewhere
the kept points are gathered to the front of each cloud (``_compact``) for one batched search.
L_cmap searches the predicted contact vertices only from the points of the contact map, the
completion mask searches only the object points near the completion, and the Chamfer distances
of L_GSP search with the larger cloud as rows. Inside ``knn.reference_search()`` (the "before"
path of ``scripts/bench_model.py --parts train``) the former full-cloud code runs.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import torch

from s2hgrasp.geometry import knn as _knn
from s2hgrasp.geometry.knn import chamfer_distance, gather_points, knn_points

M2_TO_CM2 = 1e4  # L_penetr is reported in cm² (penetration_loss)

__all__ = [
    "LossWeights",
    "S2HGraspLosses",
    "vertex_normals",
    "param_loss",
    "vertex_loss",
    "cmap_loss",
    "penetration_loss",
    "plane_loss",
    "plane_fit_loss",
    "completion_loss",
    "completed_cloud",
]


@dataclasses.dataclass
class LossWeights:
    """λ of each term. Defaults: the paper's View-S2HGD weights (sec. 5.1); Object-S2HGD uses
    ``penetration=20, param=250`` (configs/s2hgrasp_object.yaml). ``penetration`` weighs L_penetr
    in cm² (``penetration_loss``), so the paper's λ_pe applies unchanged. ``plane_fit`` weighs
    the supervision of the regressed table plane (not a paper term; the paper regresses the
    plane without stating its loss)."""

    gsp: float = 5.0
    gcp: float = 2.0
    param: float = 300.0
    vertex: float = 15.0
    cmap: float = 300.0
    penetration: float = 15.0
    plane: float = 1.0
    plane_fit: float = 1.0


@dataclasses.dataclass
class S2HGraspLosses:
    """Scalar loss terms (0-dim tensors) and their weighted sum ``total``.

    The same type in every mode: terms switched off (no Global Perception, GSP pre-training)
    are zero tensors.
    """

    total: torch.Tensor
    param: torch.Tensor
    vertex: torch.Tensor
    cmap: torch.Tensor
    penetration: torch.Tensor
    plane: torch.Tensor
    gsp: torch.Tensor
    gcp: torch.Tensor
    plane_fit: torch.Tensor

    def as_floats(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name).detach()) for f in dataclasses.fields(self)}


def vertex_normals(vertices: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    """Area-weighted outward vertex normals.

    vertices: (B, V, 3) float; faces: (F, 3) long, consistently oriented (counter-clockwise seen
    from outside). Returns (B, V, 3) unit normals (zero for vertices in no face).
    """
    v0, v1, v2 = (vertices[:, faces[:, i]] for i in range(3))  # (B, F, 3) each
    face_n = torch.cross(v1 - v0, v2 - v0, dim=-1)  # length = 2·area
    normals = torch.zeros_like(vertices)
    for i in range(3):
        normals.index_add_(1, faces[:, i], face_n)
    return torch.nn.functional.normalize(normals, dim=-1, eps=1e-12)


def _compact(points: torch.Tensor, mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The valid points of each cloud moved to the front, padded to the batch's largest count.

    points: (B, P, C) float; mask: (B, P) bool valid points.
    Returns (points (B, K, C), mask (B, K) bool), K = max(1, max valid count); valid points keep
    their order; padding rows repeat some invalid or valid row and are masked out. Differentiable
    in ``points`` (a gather).
    """
    counts = mask.sum(-1)  # (B,)
    K = min(max(int(counts.max()), 1), points.shape[1]) if mask.numel() else 0
    with torch.no_grad():
        order = torch.sort((~mask).to(torch.uint8), dim=1, stable=True).indices[:, :K]
        keep = torch.arange(K, device=mask.device) < counts.unsqueeze(-1)
    return gather_points(points, order), keep


# Added to the reach of a box test so that float round-off in the distances never puts a point
# that the test dropped within the reach (metres; far above float32 error at scene scale).
_BOX_MARGIN = 1e-5


# Where the hand losses search sample by sample (``_per_sample``): on the CPU a loop over the
# batch costs little and saves the padding to the batch's largest count; on CUDA one padded
# batched search per loss (no host sync per sample).
_PER_SAMPLE_DEVICES = ("cpu",)


def _per_sample(points: torch.Tensor) -> bool:
    return points.device.type in _PER_SAMPLE_DEVICES


def _near_box(points: torch.Tensor, ref: torch.Tensor, reach: float) -> torch.Tensor:
    """Which points may lie within ``reach`` of some ``ref`` point (no gradient).

    points: (B, P, 3); ref: (B, R, 3), R >= 1; reach: metres.
    Returns (B, P) bool: inside the bounding box of ``ref`` grown by ``reach`` (+ a margin) on
    every side. A point outside is farther than ``reach`` from every ref point, so dropping it
    cannot change a nearest-distance test against ``reach``.
    """
    with torch.no_grad():
        r = ref.detach()
        grow = reach + _BOX_MARGIN
        lo = r.min(dim=1, keepdim=True).values - grow  # (B, 1, 3)
        hi = r.max(dim=1, keepdim=True).values + grow
        p = points.detach()
        return ((p >= lo) & (p <= hi)).all(dim=-1)


def param_loss(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """pred, target: (B, 61) normalized parameters -> L1 mean."""
    return (pred - target).abs().mean()


def vertex_loss(pred_vertices: torch.Tensor, gt_vertices: torch.Tensor) -> torch.Tensor:
    """pred_vertices, gt_vertices: (B, V, 3) metres -> mean squared vertex distance (m²)."""
    return (pred_vertices - gt_vertices).pow(2).sum(-1).mean()


def cmap_loss(
    *,
    pred_contact: torch.Tensor,
    gt_contact: torch.Tensor,
    object_points: torch.Tensor,
    object_mask: torch.Tensor,
    threshold: float,
    mask_from: Literal["gt", "pred"] = "gt",
) -> torch.Tensor:
    """L_cmap (module docstring).

    pred_contact, gt_contact: (B, Kc, 3) contact vertices of the predicted / GT hand.
    object_points: (B, P, 3) the completed cloud P^C; object_mask: (B, P) bool valid points.
    threshold: τ in metres (a point is in the contact map when D ≤ τ²).
    Returns the per-sample sum over the contact map, averaged over the batch (m²).
    """
    if mask_from not in ("gt", "pred"):
        raise ValueError(f"mask_from must be 'gt' or 'pred', got {mask_from!r}")
    if _knn.reference_active() or object_points.shape[1] == 0:
        return _former_cmap_loss(
            pred_contact=pred_contact,
            gt_contact=gt_contact,
            object_points=object_points,
            object_mask=object_mask,
            threshold=threshold,
            mask_from=mask_from,
        )
    ref_contact = gt_contact if mask_from == "gt" else pred_contact
    # Only valid points within τ of the reference hand's box can be in the contact map.
    near = _near_box(object_points, ref_contact, threshold) & object_mask
    if _per_sample(object_points):
        return _cmap_per_sample(
            pred_contact=pred_contact,
            gt_contact=gt_contact,
            object_points=object_points,
            near=near,
            threshold=threshold,
            mask_from=mask_from,
        )
    points, valid = _compact(object_points, near)  # (B, K, 3)
    if mask_from == "pred":
        d_pred = knn_points(points, pred_contact, 1).dists[..., 0]  # (B, K)
        in_map = (d_pred.detach() <= threshold * threshold) & valid
        return (d_pred * in_map).sum(-1).mean()
    with torch.no_grad():
        d_ref = knn_points(points, gt_contact, 1).dists[..., 0]
        in_map = (d_ref <= threshold * threshold) & valid
    # Only the contact map's points add to the sum: search the predicted hand from those alone.
    points, in_map = _compact(points, in_map)
    d_pred = knn_points(points, pred_contact, 1).dists[..., 0]
    return (d_pred * in_map).sum(-1).mean()


def _cmap_per_sample(
    *,
    pred_contact: torch.Tensor,
    gt_contact: torch.Tensor,
    object_points: torch.Tensor,
    near: torch.Tensor,
    threshold: float,
    mask_from: str,
) -> torch.Tensor:
    """``cmap_loss`` with one search per sample over its ``near`` points (B, P) bool, no padding.
    With the GT map, the GT contact vertices searched are those within τ of the near points'
    box: the nearest vertex of a point of the map lies within τ of it."""
    terms = []
    for b in range(object_points.shape[0]):
        rows = near[b].nonzero().squeeze(1)
        pts = object_points[b].index_select(0, rows).unsqueeze(0)  # (1, n, 3)
        pred = pred_contact[b : b + 1]
        zero = pred[:, :0].sum()
        if len(rows) == 0:
            terms.append(zero)
            continue
        if mask_from == "pred":
            d_pred = knn_points(pts, pred, 1).dists[..., 0]  # (1, n)
            terms.append((d_pred * (d_pred.detach() <= threshold * threshold)).sum())
            continue
        with torch.no_grad():
            cols = _near_box(gt_contact[b : b + 1], pts, threshold)[0].nonzero().squeeze(1)
            if len(cols) == 0:
                terms.append(zero)
                continue
            gt = gt_contact[b].index_select(0, cols).unsqueeze(0)
            d_ref = knn_points(pts, gt, 1).dists[0, :, 0]  # (n,)
            in_map = (d_ref <= threshold * threshold).nonzero().squeeze(1)
        if len(in_map) == 0:
            terms.append(zero)
            continue
        d_pred = knn_points(pts.index_select(1, in_map), pred, 1).dists
        terms.append(d_pred.sum())
    return torch.stack(terms).mean()


def _former_cmap_loss(
    *,
    pred_contact: torch.Tensor,
    gt_contact: torch.Tensor,
    object_points: torch.Tensor,
    object_mask: torch.Tensor,
    threshold: float,
    mask_from: str,
) -> torch.Tensor:
    """``cmap_loss`` as first written (searches over the whole cloud, then masks), kept for
    ``knn.reference_search()`` and the tests."""
    d_pred = knn_points(object_points, pred_contact, 1).dists[..., 0]  # (B, P)
    if mask_from == "gt":
        with torch.no_grad():
            d_ref = knn_points(object_points, gt_contact, 1).dists[..., 0]
    elif mask_from == "pred":
        d_ref = d_pred.detach()
    else:
        raise ValueError(f"mask_from must be 'gt' or 'pred', got {mask_from!r}")
    in_map = (d_ref <= threshold * threshold) & object_mask
    return (d_pred * in_map).sum(-1).mean()


def penetration_loss(
    *,
    hand_vertices: torch.Tensor,
    hand_normals: torch.Tensor,
    object_points: torch.Tensor,
    object_mask: torch.Tensor,
    max_dist: float,
) -> torch.Tensor:
    """L_penetr (module docstring).

    hand_vertices, hand_normals: (B, V, 3) posed vertices and their outward unit normals.
    object_points: (B, P, 3); object_mask: (B, P) bool valid points; max_dist: metres.
    Returns the batch mean of the per-sample mean squared distance of the inside points (0 for a
    sample with none), cm²: in m² a 1 cm penetration gives 1e-4, and the paper's λ_pe = 15 made
    the term about 1e-5 of the total loss.
    """
    if _knn.reference_active() or object_points.shape[1] == 0:
        return _former_penetration_loss(
            hand_vertices=hand_vertices,
            hand_normals=hand_normals,
            object_points=object_points,
            object_mask=object_mask,
            max_dist=max_dist,
        )
    # A point counts only within max_dist of a hand vertex: drop the table points and the
    # points outside the hand's box grown by max_dist before the search.
    near = _near_box(object_points, hand_vertices, max_dist) & object_mask
    if not _per_sample(object_points):
        points, valid = _compact(object_points, near)  # (B, K, 3)
        return _former_penetration_loss(
            hand_vertices=hand_vertices,
            hand_normals=hand_normals,
            object_points=points,
            object_mask=valid,
            max_dist=max_dist,
        )
    # One search per sample over its own near points and near vertices (no padding to the
    # batch's largest count). The nearest vertex of a counted point p lies within max_dist of p,
    # so inside the box of the near points grown by max_dist: the search keeps it, and keeps
    # the first index on ties, since the vertex subset keeps the vertex order.
    terms = []
    for b in range(object_points.shape[0]):
        rows = near[b].nonzero().squeeze(1)
        pts = object_points[b].index_select(0, rows).unsqueeze(0)  # (1, n, 3)
        cols = rows[:0]
        if len(rows):
            cols = _near_box(hand_vertices[b : b + 1], pts, max_dist)[0].nonzero().squeeze(1)
        if len(cols) == 0:  # no point within max_dist of the hand
            terms.append(hand_vertices[b, :0].sum())
            continue
        terms.append(
            _former_penetration_loss(
                hand_vertices=hand_vertices[b].index_select(0, cols).unsqueeze(0),
                hand_normals=hand_normals[b].index_select(0, cols).unsqueeze(0),
                object_points=pts,
                object_mask=torch.ones_like(rows, dtype=torch.bool).unsqueeze(0),
                max_dist=max_dist,
            )
        )
    return torch.stack(terms).mean()


def _former_penetration_loss(
    *,
    hand_vertices: torch.Tensor,
    hand_normals: torch.Tensor,
    object_points: torch.Tensor,
    object_mask: torch.Tensor,
    max_dist: float,
) -> torch.Tensor:
    """``penetration_loss`` as first written (a search from every point of the cloud, then the
    mask), kept for ``knn.reference_search()`` and the tests; ``penetration_loss`` runs it on
    the compacted cloud."""
    knn = knn_points(object_points, hand_vertices, 1)
    d = knn.dists[..., 0]  # (B, P)
    with torch.no_grad():
        idx = knn.idx[..., 0]
        v = gather_points(hand_vertices.detach(), idx)  # (B, P, 3)
        n = gather_points(hand_normals.detach(), idx)
        inside = ((object_points.detach() - v) * n).sum(-1) < 0
        inside &= (d.detach() < max_dist * max_dist) & object_mask
        count = inside.sum(-1).clamp_min(1)
    return M2_TO_CM2 * ((d * inside).sum(-1) / count).mean()


def plane_loss(*, hand_vertices: torch.Tensor, plane: torch.Tensor) -> torch.Tensor:
    """L_plane: hand_vertices (B, V, 3); plane (B, 4) = [n (unit, pointing away from the
    table), d]. Sum over vertices of max(0, −(n·v + d)), averaged over the batch (metres)."""
    signed = (hand_vertices * plane[:, None, :3]).sum(-1) + plane[:, None, 3]
    return torch.relu(-signed).sum(-1).mean()


def plane_fit_loss(pred_plane: torch.Tensor, gt_plane: torch.Tensor) -> torch.Tensor:
    """Supervision of the regressed plane: pred, gt (B, 4) [n, d] -> mean of
    ``(1 − n̂·n) + |d̂ − d| / 0.1 m`` (both parts are about 1 for a plane 90° or 10 cm off)."""
    cos = (pred_plane[:, :3] * gt_plane[:, :3]).sum(-1)
    return ((1 - cos) + (pred_plane[:, 3] - gt_plane[:, 3]).abs() / 0.1).mean()


def completion_loss(
    *, coarse: torch.Tensor, fine: torch.Tensor, target: torch.Tensor
) -> torch.Tensor:
    """L_GSP = CD(coarse, target) + CD(fine, target), squared Chamfer (m²), batch mean.

    coarse: (B, Nc, 3); fine: (B, Nf, 3); target: (B, M, 3) full object surface points.
    """
    if _knn.reference_active():
        cd_coarse = chamfer_distance(coarse, target).distance
        cd_fine = chamfer_distance(fine, target).distance
        return (cd_coarse + cd_fine).mean()
    # CD is symmetric: with the larger cloud as x the CPU search is ~25% faster (the nearest x
    # of every y is reduced over longer row blocks); the sum of the two means is the same.
    cd_coarse = _chamfer_larger_first(coarse, target)
    cd_fine = _chamfer_larger_first(fine, target)
    return (cd_coarse + cd_fine).mean()


def _chamfer_larger_first(x: torch.Tensor, y: torch.Tensor) -> torch.Tensor:
    """``chamfer_distance(x, y).distance`` (B,), searched with the larger cloud as rows."""
    if x.shape[1] >= y.shape[1]:
        return chamfer_distance(x, y).distance
    res = chamfer_distance(y, x)
    # distance = mean(y→x) + mean(x→y); add in the order of chamfer_distance(x, y).
    return res.y_to_x.mean(-1) + res.x_to_y.mean(-1)


def completed_cloud(
    *,
    points: torch.Tensor,
    object_mask: torch.Tensor,
    completion: torch.Tensor | None,
    threshold: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """P^C of the paper, as fixed-size tensors with a validity mask.

    points: (B, N, 3) input scene cloud; object_mask: (B, N) bool, True on object points.
    completion: (B, Nf, 3) GSP fine points (detached here: the hand losses do not move the
    completion), or None (no Global Perception): P^C is the input object points alone.
    threshold: θ in metres; completion points whose nearest input object point is within θ are
    dropped (the input already covers them). The paper writes the test on squared distances,
    ``D ≥ θ``; here θ is a length and the test is ``D ≥ θ²``.
    Returns (cloud (B, N [+ Nf], 3), mask (B, N [+ Nf]) bool).
    """
    if completion is None:
        return points, object_mask
    comp = completion.detach()
    with torch.no_grad():
        if not _knn.reference_active() and _per_sample(points):
            keep = _coverage_per_sample(points, object_mask, comp, threshold)
            return torch.cat([points, comp], dim=1), torch.cat([object_mask, keep], dim=1)
        obj, obj_mask = points, object_mask
        if not _knn.reference_active() and points.shape[1] > 0:
            obj, obj_mask = _compact(points, object_mask)  # search the object points only
        # Non-object input points are moved 1 km away so that they never "cover" anything.
        obj = torch.where(obj_mask.unsqueeze(-1), obj, torch.full_like(obj, 1e3))
        d = knn_points(comp, obj, 1).dists[..., 0]  # (B, Nf)
        keep = d >= threshold * threshold
    return torch.cat([points, comp], dim=1), torch.cat([object_mask, keep], dim=1)


def _coverage_per_sample(
    points: torch.Tensor, object_mask: torch.Tensor, comp: torch.Tensor, threshold: float
) -> torch.Tensor:
    """The ``keep`` mask of ``completed_cloud`` (B, Nf) bool, one search per sample (no
    gradient). A completion point within θ of an object point o lies in the object points' box
    grown by θ, and o in the box of those completion points grown by θ: only these points enter
    the search; every other completion point is kept."""
    keep = torch.ones(comp.shape[:2], dtype=torch.bool, device=comp.device)
    for b in range(points.shape[0]):
        obj = points[b, object_mask[b]].unsqueeze(0)  # (1, n, 3)
        if obj.shape[1] == 0:
            continue
        rows = _near_box(comp[b : b + 1], obj, threshold)[0].nonzero().squeeze(1)
        if len(rows) == 0:
            continue
        cand = comp[b].index_select(0, rows).unsqueeze(0)  # (1, m, 3)
        obj = obj[:, _near_box(obj, cand, threshold)[0]]
        if obj.shape[1] == 0:
            continue
        d = knn_points(cand, obj, 1).dists[0, :, 0]  # (m,)
        keep[b, rows] = d >= threshold * threshold
    return keep
