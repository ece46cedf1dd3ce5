"""Nearest neighbours on point clouds: kNN, ball query, farthest point sampling, Chamfer distance,
and a candidate grid for many repeated nearest-point queries against one fixed cloud.

The one place in the project for these ops. Pure PyTorch, batched, CPU and
CUDA from the same code. Neighbour *indices* are computed without autograd (they are piecewise
constant); distances returned by ``knn_points`` and ``chamfer_distance`` are recomputed from the
gathered points, so their gradients with respect to both point sets are exact.

Speed notes (the reason this module exists instead of the common yanx27 PointNet++ ops):
``ball_query`` takes the k nearest with ``torch.topk`` on squared distances and masks by radius,
instead of sorting a (B, S, N) index tensor; ``farthest_point_sample`` keeps one (B, N) running
minimum and does O(1) small kernels per sample; ``gather_points`` is a flat ``index_select``
whose backward is an ``index_add`` (cheap on CPU), not a scatter through advanced indexing.
Neighbour searches rank by ``|p|² − 2 q·p``, formed by one ``bmm`` of ``[q, 1]`` with
``[−2p, |p|²]`` (no broadcast copy of ``|p|²``), and on the CPU they run over blocks of query
rows so that each (rows, N) block of distances stays in cache; k = 1 uses ``min`` (first index
on ties), not ``topk``. On the training step of ``configs/small_cpu.yaml`` these searches
(penetration, contact map, completion mask, Chamfer, ball query) were most of the time.
``reference_search()`` switches back to the former code paths (one whole (B, S, N) distance
matrix, then ``topk`` / ``argmin``; the former FPS loop), kept for tests and for the
before/after benchmark.

Ball-query semantics differ slightly from the CUDA op of PointNet++: it returns the k *nearest*
points within the radius (nearest first), not the first k in index order; slots with no point
inside the radius repeat the nearest point (which is the query itself when queries are drawn
from the cloud, as in set abstraction).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Iterator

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
    "PointGrid",
    "build_point_grid",
    "grid_nearest",
    "reference_search",
    "reference_active",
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


# Entries of one block of the (B, rows, N) distance matrix on the CPU (4 MiB of float32): small
# enough to stay in cache between the bmm that writes it and the reduction that reads it.
_BLOCK_ENTRIES = 1 << 20
# True inside ``reference_search()``: the former whole-matrix searches.
_use_reference = False


@contextlib.contextmanager
def reference_search() -> Iterator[None]:
    """Within the block, ``knn_points``, ``ball_query`` and ``chamfer_distance`` search with the
    former code path: the whole (B, S, N) matrix of ``_rank_distance`` / ``square_distance``,
    then ``topk`` or ``argmin``; ``farthest_point_sample`` runs its former loop. For the tests
    and the before/after benchmark; results are the same up to the order of exactly tied
    neighbours (FPS: identical)."""
    global _use_reference
    before = _use_reference
    _use_reference = True
    try:
        yield
    finally:
        _use_reference = before


def reference_active() -> bool:
    """True inside ``reference_search()``: callers with their own former code paths (the
    training losses) switch to them too."""
    return _use_reference


def _row_block(points: torch.Tensor, B: int, N: int, S: int) -> int:
    """Query rows per block: all of them on CUDA (one kernel), a cache-sized block on the CPU."""
    if points.device.type != "cpu":
        return max(S, 1)
    return max(1, min(S, _BLOCK_ENTRIES // max(B * N, 1)))


def _topk_padding(points: torch.Tensor, k: int, N: int) -> int:
    """Columns to append so that the CPU ``topk`` of k among N takes its partial-sort path
    (used when 64 k <= columns; about twice as fast as the selection it uses otherwise), when
    that costs at most a quarter more columns: 2000 -> 2048 for the ball query's k = 32."""
    if points.device.type != "cpu" or k == 1 or 64 * k <= N or 64 * k > 1.25 * N:
        return 0
    return 64 * k - N


def _nearest(
    query: torch.Tensor, points: torch.Tensor, k: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """The k smallest ``|p|² − 2 q·p`` per query (no autograd): (values, idx), both (B, S, k),
    ascending. query: (B, S, D); points: (B, N, D); 1 <= k <= N."""
    if _use_reference:
        d = _rank_distance(query, points)
        top = torch.topk(d, k, dim=-1, largest=False, sorted=True)
        return top.values, top.indices
    B, S, _ = query.shape
    N = points.shape[1]
    q_aug = torch.cat([query, torch.ones_like(query[..., :1])], dim=-1)  # (B, S, D+1)
    p_aug = torch.cat([-2 * points, (points * points).sum(-1, keepdim=True)], dim=-1)
    pad = _topk_padding(points, k, N)
    if pad:  # columns [0, +inf]: distance +inf, never among the k <= N nearest
        inf_col = torch.zeros_like(p_aug[:, :1]).expand(B, pad, p_aug.shape[-1]).clone()
        inf_col[..., -1] = float("inf")
        p_aug = torch.cat([p_aug, inf_col], dim=1)
    p_aug = p_aug.transpose(1, 2).contiguous()  # (B, D+1, N + pad)
    R = _row_block(points, B, N + pad, S)
    values = query.new_empty(B, S, k)
    idx = torch.empty(B, S, k, dtype=torch.long, device=query.device)
    for s in range(0, S, R):
        d = torch.bmm(q_aug[:, s : s + R], p_aug)  # (B, R, N)
        if k == 1:
            best = d.min(dim=-1, keepdim=True)  # the first index on ties
        else:
            best = torch.topk(d, k, dim=-1, largest=False, sorted=True)
        values[:, s : s + R] = best.values
        idx[:, s : s + R] = best.indices
    return values, idx


def _nearest_both(
    x: torch.Tensor, y: torch.Tensor, x_mask: torch.Tensor | None, y_mask: torch.Tensor | None
) -> tuple[torch.Tensor, torch.Tensor]:
    """Nearest valid y of every x and nearest valid x of every y (no autograd), by squared
    distance; an invalid point is never picked (all invalid: index 0).
    x: (B, N, D); y: (B, M, D); masks (B, N) / (B, M) bool or None.
    Returns (idx_xy (B, N) long, idx_yx (B, M) long), the first index on ties."""
    far = torch.finfo(x.dtype).max / 4
    if _use_reference:
        d = square_distance(x, y)  # (B, N, M)
        if y_mask is not None:
            d.masked_fill_(~y_mask.unsqueeze(1), far)
        idx_xy = d.argmin(dim=2)  # (B, N)
        if x_mask is not None:
            d.masked_fill_(~x_mask.unsqueeze(2), far)
        return idx_xy, d.argmin(dim=1)
    B, N, _ = x.shape
    M = y.shape[1]
    # [−2x, |x|², 1] · [y, 1, |y|²] = |x − y|², in one bmm.
    x_aug = torch.cat([-2 * x, (x * x).sum(-1, keepdim=True), torch.ones_like(x[..., :1])], -1)
    y_aug = torch.cat([y, torch.ones_like(y[..., :1]), (y * y).sum(-1, keepdim=True)], -1)
    y_aug = y_aug.transpose(1, 2).contiguous()  # (B, D+2, M)
    R = _row_block(y, B, M, N)
    idx_xy = torch.empty(B, N, dtype=torch.long, device=x.device)
    best_yx = torch.full((B, M), float("inf"), dtype=x.dtype, device=x.device)
    idx_yx = torch.zeros(B, M, dtype=torch.long, device=x.device)
    for s in range(0, N, R):
        d = torch.bmm(x_aug[:, s : s + R], y_aug).clamp_min_(0.0)  # (B, R, M)
        if y_mask is not None:
            d.masked_fill_(~y_mask.unsqueeze(1), far)
        idx_xy[:, s : s + R] = d.min(dim=2).indices
        if x_mask is not None:
            d.masked_fill_(~x_mask[:, s : s + R].unsqueeze(2), far)
        col = d.min(dim=1)  # (B, M): the best x of this block for every y
        better = col.values < best_yx  # strict: an earlier block keeps a tie
        best_yx = torch.where(better, col.values, best_yx)
        idx_yx = torch.where(better, col.indices + s, idx_yx)
    return idx_xy, idx_yx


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
        idx = _nearest(query.detach(), points.detach(), k)[1]  # (B, S, k)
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
        values, idx = _nearest(q, points.detach(), k_eff)
        outside = values + (q * q).sum(-1, keepdim=True) > radius * radius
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
    if _use_reference:
        return _former_fps(points, num_samples, start_idx)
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
        D = pts_t.shape[1]
        diff = torch.empty_like(pts_t)  # (B, D, N), reused by every iteration
        d = torch.empty_like(min_d)
        for i in range(num_samples):
            idx[:, i] = far
            centre = torch.gather(pts_t, 2, far.view(B, 1, 1).expand(B, D, 1))  # (B, D, 1)
            torch.sub(pts_t, centre, out=diff).square_()
            torch.sum(diff, dim=1, out=d)  # (B, N), the same sums as (pts_t − c)².sum(1)
            torch.minimum(min_d, d, out=min_d)
            # max(dim) returns the first maximal index like argmax, and is faster on the CPU.
            far = min_d.max(dim=-1).indices
    return idx


def _former_fps(
    points: torch.Tensor, num_samples: int, start_idx: torch.Tensor | None
) -> torch.Tensor:
    """The former loop of ``farthest_point_sample`` (advanced indexing, ``argmax``, new
    tensors every iteration), for ``reference_search``; the same indices."""
    B, N, _ = points.shape
    with torch.no_grad():
        pts = points.detach()
        pts_t = pts.transpose(1, 2).contiguous()
        idx = torch.empty(B, num_samples, dtype=torch.long, device=pts.device)
        if start_idx is None:
            far = torch.zeros(B, dtype=torch.long, device=pts.device)
        else:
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
    with torch.no_grad():
        idx_xy, idx_yx = _nearest_both(x.detach(), y.detach(), x_mask, y_mask)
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


@dataclasses.dataclass(frozen=True)
class PointGrid:
    """Candidate nearest points of a fixed cloud, tabulated on a regular grid of cubic cells.

    Built once (:func:`build_point_grid`), it answers nearest-point queries in O(c) per query
    (:func:`grid_nearest`) instead of O(N): the use is an optimizer that asks for the nearest
    object point of every hand vertex hundreds of times against the same cloud.

    lo: (B, 3) float, the grid's lower corner; cell: (B,) float, cell edge length;
    size: G, cells per axis; candidates: (B, G³, c) int32, indices of the c points nearest
    to each cell centre (flat cell index (i G + j) G + k for x, y, z cell indices i, j, k);
    candidate_points: (B · G³, 4, c) float, those points' x, y, z and squared norms, stored
    contiguously per cell (one row of c per component) so that a query reads one block and
    ranks its candidates with three fused multiply-adds along contiguous rows.
    """

    lo: torch.Tensor
    cell: torch.Tensor
    size: int
    candidates: torch.Tensor
    candidate_points: torch.Tensor


def build_point_grid(
    points: torch.Tensor,
    *,
    padding: float,
    size: int = 32,
    candidates: int = 32,
    chunk: int = 4096,
) -> PointGrid:
    """Tabulate the ``candidates`` nearest points of each cell centre of a G³ grid.

    points: (B, N, 3) float; padding: metres added around the cloud's bounding box (the grid
    is the cube of that padded box); size: G; candidates: c (clamped to N).

    Accuracy: the nearest point p* of a query q in a cell with centre x satisfies
    |x − p*| ≤ d₁(x) + √3 · cell, so the answer is exact whenever the c nearest points of x
    reach that far; otherwise, and for queries outside the grid (answered from the nearest
    border cell), it is the nearest among the candidates: a true point of the cloud, at a
    distance at least the true nearest distance.
    """
    _check_points("points", points)
    if size < 1 or candidates < 1 or padding < 0:
        raise ValueError(
            f"need size >= 1, candidates >= 1, padding >= 0; got {size}, {candidates}, {padding}"
        )
    B, N, _ = points.shape
    c = min(candidates, N)
    with torch.no_grad():
        pts = points.detach()
        lo_box = pts.min(dim=1).values - padding  # (B, 3)
        hi_box = pts.max(dim=1).values + padding
        cell = (hi_box - lo_box).max(dim=1).values / size  # (B,)
        lo = (lo_box + hi_box) / 2 - cell[:, None] * size / 2
        g = torch.arange(size, device=pts.device, dtype=pts.dtype) + 0.5
        ijk = torch.stack(torch.meshgrid(g, g, g, indexing="ij"), dim=-1).reshape(-1, 3)
        table = torch.empty(B, size**3, c, dtype=torch.int32, device=pts.device)
        for start in range(0, size**3, chunk):
            centres = lo[:, None] + ijk[None, start : start + chunk] * cell[:, None, None]
            d = _rank_distance(centres, pts)  # (B, chunk, N)
            idx = torch.topk(d, c, dim=-1, largest=False, sorted=False).indices
            table[:, start : start + chunk] = idx.to(torch.int32)
        cand = gather_points(pts, table.long())  # (B, G³, c, 3)
        cand = torch.cat([cand, cand.square().sum(-1, keepdim=True)], dim=-1)
        cand = cand.view(-1, c, 4).transpose(1, 2).contiguous()
    return PointGrid(lo=lo, cell=cell, size=size, candidates=table, candidate_points=cand)


def grid_nearest(grid: PointGrid, query: torch.Tensor, points: torch.Tensor) -> torch.Tensor:
    """Index of the nearest candidate point of each query (no gradient: indices).

    grid: built on ``points``; query: (B, S, 3) float; points: (B, N, 3), the cloud of the
    grid. Returns idx (B, S) long (see :func:`build_point_grid` for when it is exact).
    """
    _check_points("query", query)
    B, S, _ = query.shape
    if grid.candidates.shape[0] != B or points.shape[0] != B:
        raise ValueError(
            f"query has batch {B}, the grid {grid.candidates.shape[0]}, points {points.shape[0]}"
        )
    G = grid.size
    with torch.no_grad():
        q = query.detach()
        ijk = ((q - grid.lo[:, None]) / grid.cell[:, None, None]).floor().clamp_(0, G - 1).long()
        flat = (ijk[..., 0] * G + ijk[..., 1]) * G + ijk[..., 2]  # (B, S)
        flat = flat + torch.arange(B, device=q.device).unsqueeze(1) * G**3
        flat = flat.view(-1)
        cand = grid.candidate_points.index_select(0, flat)  # (B·S, 4, c)
        # |p|² − 2 p·q ranks the candidates by distance to q (|q|² is the same for all).
        q = q.reshape(B * S, 3)
        rank = torch.addcmul(cand[:, 3], cand[:, 0], q[:, 0:1], value=-2.0)
        rank = torch.addcmul(rank, cand[:, 1], q[:, 1:2], value=-2.0)
        rank = torch.addcmul(rank, cand[:, 2], q[:, 2:3], value=-2.0)
        best = rank.argmin(dim=1)  # (B·S,)
        c = grid.candidates.shape[-1]
        return grid.candidates.view(-1)[flat * c + best].view(B, S).long()
