"""Nearest neighbours on point clouds: kNN, ball query, farthest point sampling, Chamfer distance.

The one place in the project for these ops (STYLE.md, item 7). Pure PyTorch, batched, CPU and
CUDA from the same code. Neighbour *indices* are computed without autograd (they are piecewise
constant); distances returned by ``knn_points`` and ``chamfer_distance`` are recomputed from the
gathered points, so their gradients with respect to both point sets are exact.

Speed notes (the reason this module exists instead of the common yanx27 PointNet++ ops):
``ball_query`` takes the k nearest with ``torch.topk`` on squared distances and masks by radius,
instead of sorting a (B, S, N) index tensor; ``farthest_point_sample`` keeps one (B, N) running
minimum and does O(1) small kernels per sample; ``gather_points`` is a flat ``index_select``
whose backward is an ``index_add`` (cheap on CPU), not a scatter through advanced indexing.

Ball-query semantics differ slightly from the CUDA op of PointNet++: it returns the k *nearest*
points within the radius (nearest first), not the first k in index order; slots with no point
inside the radius repeat the nearest point (which is the query itself when queries are drawn
from the cloud, as in set abstraction).
"""

from __future__ import annotations

import dataclasses

import torch

__all__ = [
    "KNNResult",
    "ChamferResult",
    "square_distance",
    "gather_points",
    "knn_points",
    "ball_query",
    "farthest_point_sample",
    "chamfer_distance",
]


@dataclasses.dataclass
class KNNResult:
    """k nearest neighbours of each query point.

    dists: (B, S, k) float, squared Euclidean distances, ascending along the last axis.
    idx: (B, S, k) long, indices into the searched points.
    """

    dists: torch.Tensor
    idx: torch.Tensor


@dataclasses.dataclass
class ChamferResult:
    """Chamfer distance between two batched point sets.

    distance: (B,) float, ``mean_x d(x, Y) + mean_y d(y, X)`` (squared distances by default).
    x_to_y: (B, N) float, per-point distance of each x to its nearest y.
    y_to_x: (B, M) float, per-point distance of each y to its nearest x.
    """

    distance: torch.Tensor
    x_to_y: torch.Tensor
    y_to_x: torch.Tensor


def _check_points(name: str, x: torch.Tensor) -> None:
    if x.dim() != 3:
        raise ValueError(f"{name} must be (B, N, D), got shape {tuple(x.shape)}")


def square_distance(src: torch.Tensor, dst: torch.Tensor) -> torch.Tensor:
    """All pairwise squared distances.

    src: (B, N, D) float; dst: (B, M, D) float, same batch size and D.
    Returns (B, N, M) float, clamped at 0 (the expansion ``|a|² + |b|² − 2ab`` can go slightly
    negative in floating point). Fast but not for gradients of nearly coincident points; use
    the distances of ``knn_points`` when gradients matter.
    """
    _check_points("src", src)
    _check_points("dst", dst)
    if src.shape[0] != dst.shape[0] or src.shape[2] != dst.shape[2]:
        raise ValueError(
            f"src {tuple(src.shape)} and dst {tuple(dst.shape)} differ in batch size or dimension"
        )
    d = torch.baddbmm(
        (src * src).sum(-1, keepdim=True),
        src,
        dst.transpose(1, 2),
        alpha=-2.0,
    )
    d = d + (dst * dst).sum(-1).unsqueeze(1)
    return d.clamp_min_(0.0)


def _rank_distance(query: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """``|p|² − 2 q·p``: the squared distance minus ``|q|²``, enough to rank neighbours.

    One fused ``baddbmm`` pass over the (B, S, N) output instead of three; add ``|q|²`` back
    to the few selected entries only.
    """
    return torch.baddbmm(
        (points * points).sum(-1).unsqueeze(1), query, points.transpose(1, 2), alpha=-2.0
    )


def gather_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """Pick rows of a batched point/feature tensor by index.

    points: (B, N, C) float; idx: (B, ...) long with values in [0, N).
    Returns (B, ..., C): ``out[b, ...] = points[b, idx[b, ...]]``.
    """
    _check_points("points", points)
    B, N, C = points.shape
    if idx.shape[0] != B:
        raise ValueError(f"idx batch size {idx.shape[0]} != points batch size {B}")
    offset = torch.arange(B, device=idx.device).view(B, *([1] * (idx.dim() - 1))) * N
    flat = (idx + offset).reshape(-1)
    out = torch.index_select(points.reshape(B * N, C), 0, flat)
    return out.view(*idx.shape, C)


def knn_points(query: torch.Tensor, points: torch.Tensor, k: int) -> KNNResult:
    """The k nearest ``points`` of every query point.

    query: (B, S, D) float; points: (B, N, D) float; 1 <= k <= N.
    Returns ``KNNResult`` with squared distances (differentiable in both inputs) and indices.
    """
    _check_points("query", query)
    _check_points("points", points)
    N = points.shape[1]
    if not 1 <= k <= N:
        raise ValueError(f"k must be in [1, {N}], got {k}")
    with torch.no_grad():
        d = _rank_distance(query.detach(), points.detach())
        idx = torch.topk(d, k, dim=-1, largest=False, sorted=True).indices  # (B, S, k)
    nbr = gather_points(points, idx)  # (B, S, k, D)
    dists = (nbr - query.unsqueeze(2)).pow(2).sum(-1)
    return KNNResult(dists=dists, idx=idx)


def ball_query(query: torch.Tensor, points: torch.Tensor, radius: float, k: int) -> torch.Tensor:
    """Up to k nearest ``points`` within ``radius`` of each query, padded with the nearest.

    query: (B, S, 3) float metres; points: (B, N, 3) float metres; radius in metres; k >= 1.
    Returns idx (B, S, k) long: neighbours sorted by distance; slots past the last in-radius
    neighbour hold the nearest neighbour's index (so every entry is a valid index).
    """
    _check_points("query", query)
    _check_points("points", points)
    if radius <= 0:
        raise ValueError(f"radius must be positive, got {radius}")
    N = points.shape[1]
    k_eff = min(k, N)
    if k < 1:
        raise ValueError(f"k must be >= 1, got {k}")
    with torch.no_grad():
        q = query.detach()
        d = _rank_distance(q, points.detach())
        top = torch.topk(d, k_eff, dim=-1, largest=False, sorted=True)
        idx = top.indices
        outside = top.values + (q * q).sum(-1, keepdim=True) > radius * radius
        idx = torch.where(outside, idx[..., :1].expand_as(idx), idx)
        if k_eff < k:
            idx = torch.cat([idx, idx[..., :1].expand(*idx.shape[:-1], k - k_eff)], dim=-1)
    return idx


def farthest_point_sample(
    points: torch.Tensor,
    num_samples: int,
    start_idx: torch.Tensor | None = None,
) -> torch.Tensor:
    """Iterative farthest point sampling.

    points: (B, N, D) float; num_samples: S with 1 <= S <= N.
    start_idx: (B,) long first pick per cloud; None starts at index 0 (deterministic; pass a
    random start for training-time augmentation).
    Returns idx (B, S) long; ``idx[:, 0] == start_idx`` and each next pick maximises the
    distance to the already picked set (ties go to the lowest index, as ``argmax`` does).
    """
    _check_points("points", points)
    B, N, _ = points.shape
    if not 1 <= num_samples <= N:
        raise ValueError(f"num_samples must be in [1, {N}], got {num_samples}")
    with torch.no_grad():
        pts = points.detach()
        pts_t = pts.transpose(1, 2).contiguous()  # (B, D, N): contiguous rows per coordinate
        idx = torch.empty(B, num_samples, dtype=torch.long, device=pts.device)
        if start_idx is None:
            far = torch.zeros(B, dtype=torch.long, device=pts.device)
        else:
            if start_idx.shape != (B,):
                raise ValueError(f"start_idx must be ({B},), got {tuple(start_idx.shape)}")
            far = start_idx.to(device=pts.device, dtype=torch.long)
        min_d = torch.full((B, N), float("inf"), dtype=pts.dtype, device=pts.device)
        batch = torch.arange(B, device=pts.device)
        for i in range(num_samples):
            idx[:, i] = far
            centre = pts[batch, far].unsqueeze(-1)  # (B, D, 1)
            d = (pts_t - centre).square_().sum(1)  # (B, N)
            torch.minimum(min_d, d, out=min_d)
            far = torch.argmax(min_d, dim=-1)
    return idx


def chamfer_distance(
    x: torch.Tensor,
    y: torch.Tensor,
    x_mask: torch.Tensor | None = None,
    y_mask: torch.Tensor | None = None,
    squared: bool = True,
) -> ChamferResult:
    """Symmetric Chamfer distance, differentiable in both point sets.

    x: (B, N, 3) float; y: (B, M, 3) float.
    x_mask: (B, N) bool valid points of x (None: all); y_mask likewise for y. Invalid points are
    neither matched nor averaged; every cloud must keep at least one valid point.
    squared: True gives mean squared distances (CD-L2, PCN's training loss); False the mean of
    Euclidean distances (CD-L1).
    """
    _check_points("x", x)
    _check_points("y", y)
    far = torch.finfo(x.dtype).max / 4
    with torch.no_grad():
        d = square_distance(x.detach(), y.detach())  # (B, N, M)
        if y_mask is not None:
            d.masked_fill_(~y_mask.unsqueeze(1), far)
        idx_xy = d.argmin(dim=2)  # (B, N)
        if x_mask is not None:
            d.masked_fill_(~x_mask.unsqueeze(2), far)
        idx_yx = d.argmin(dim=1)  # (B, M)
    x_to_y = (x - gather_points(y, idx_xy)).pow(2).sum(-1)
    y_to_x = (y - gather_points(x, idx_yx)).pow(2).sum(-1)
    if not squared:
        # sqrt has an infinite slope at 0; the epsilon keeps coincident points finite.
        x_to_y = (x_to_y + 1e-12).sqrt()
        y_to_x = (y_to_x + 1e-12).sqrt()

    def masked_mean(v: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        if mask is None:
            return v.mean(-1)
        m = mask.to(v.dtype)
        return (v * m).sum(-1) / m.sum(-1).clamp_min(1.0)

    distance = masked_mean(x_to_y, x_mask) + masked_mean(y_to_x, y_mask)
    return ChamferResult(distance=distance, x_to_y=x_to_y, y_to_x=y_to_x)
