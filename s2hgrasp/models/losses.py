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
  distance to the nearest hand vertex. Inside test (GraspTTA / ContactOpt style, differentiable
  enough because the mask is piecewise constant): a point is inside when it lies behind the
  outward normal of its nearest hand vertex, ``(p − v) · n_v < 0``, and within ``max_dist`` of
  that vertex (far points are never inside a hand a few cm thick; the gate removes false
  positives behind concave parts of the mesh).
- ``plane_loss``: L_plane = Σ over hand vertices behind the table plane of their distance to it.
- ``completed_cloud``: P^C = {GSP points whose squared distance to the input object points is
  ≥ θ} ∪ input object points, the cloud on which L_cmap and L_penetr are computed.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import torch

from s2hgrasp.geometry.knn import chamfer_distance, gather_points, knn_points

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
    ``penetration=20, param=250`` (``LossWeights.object_split()``). ``plane_fit`` weighs the
    supervision of the regressed table plane (not a paper term; the paper regresses the plane
    without stating its loss)."""

    gsp: float = 5.0
    gcp: float = 2.0
    param: float = 300.0
    vertex: float = 15.0
    cmap: float = 300.0
    penetration: float = 15.0
    plane: float = 1.0
    plane_fit: float = 1.0

    @classmethod
    def object_split(cls) -> LossWeights:
        return cls(penetration=20.0, param=250.0)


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
    sample with none), m².
    """
    knn = knn_points(object_points, hand_vertices, 1)
    d = knn.dists[..., 0]  # (B, P)
    with torch.no_grad():
        idx = knn.idx[..., 0]
        v = gather_points(hand_vertices.detach(), idx)  # (B, P, 3)
        n = gather_points(hand_normals.detach(), idx)
        inside = ((object_points.detach() - v) * n).sum(-1) < 0
        inside &= (d.detach() < max_dist * max_dist) & object_mask
        count = inside.sum(-1).clamp_min(1)
    return ((d * inside).sum(-1) / count).mean()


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
    cd_coarse = chamfer_distance(coarse, target).distance
    cd_fine = chamfer_distance(fine, target).distance
    return (cd_coarse + cd_fine).mean()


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
        # Non-object input points are moved 1 km away so that they never "cover" anything.
        obj = torch.where(object_mask.unsqueeze(-1), points, torch.full_like(points, 1e3))
        d = knn_points(comp, obj, 1).dists[..., 0]  # (B, Nf)
        keep = d >= threshold * threshold
    return torch.cat([points, comp], dim=1), torch.cat([object_mask, keep], dim=1)
