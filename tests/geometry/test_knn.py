"""knn / ball query / FPS / Chamfer against slow, obviously-correct references (pytorch3d style)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from s2hgrasp.geometry.knn import (
    ball_query,
    chamfer_distance,
    farthest_point_sample,
    gather_points,
    knn_points,
    square_distance,
)


def _clouds(B: int, S: int, N: int, seed: int = 0, dtype: torch.dtype = torch.float64):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.rand(B, S, 3, generator=g, dtype=dtype) * 0.2,
        torch.rand(B, N, 3, generator=g, dtype=dtype) * 0.2,
    )


def test_square_distance_matches_loops():
    q, p = _clouds(2, 5, 7)
    d = square_distance(q, p)
    for b in range(2):
        for i in range(5):
            for j in range(7):
                assert d[b, i, j].item() == pytest.approx(
                    ((q[b, i] - p[b, j]) ** 2).sum().item(), abs=1e-12
                )


def test_gather_points_matches_indexing_and_gradient():
    g = torch.Generator().manual_seed(3)
    x = torch.randn(3, 10, 4, generator=g, dtype=torch.float64, requires_grad=True)
    idx = torch.randint(10, (3, 6, 2), generator=g)
    out = gather_points(x, idx)
    ref = torch.stack([x[b][idx[b]] for b in range(3)])
    torch.testing.assert_close(out, ref)
    w = torch.randn_like(out)
    (gx,) = torch.autograd.grad((out * w).sum(), x)
    (gr,) = torch.autograd.grad((ref * w).sum(), x)
    torch.testing.assert_close(gx, gr)


def test_knn_matches_ckdtree_and_gradients():
    q, p = _clouds(3, 40, 200, seed=1)
    k = 8
    res = knn_points(q, p, k)
    for b in range(3):
        dist, idx = cKDTree(p[b].numpy()).query(q[b].numpy(), k=k)
        np.testing.assert_array_equal(res.idx[b].numpy(), idx)
        np.testing.assert_allclose(res.dists[b].numpy(), dist**2, rtol=1e-10, atol=1e-14)
    # Gradients of the distances w.r.t. both clouds vs. the loop reference.
    q.requires_grad_(True)
    p.requires_grad_(True)
    res = knn_points(q, p, k)
    w = torch.rand_like(res.dists)
    gq, gp = torch.autograd.grad((res.dists * w).sum(), (q, p))
    ref = torch.zeros(())
    for b in range(3):
        for i in range(40):
            for j in range(k):
                ref = ref + w[b, i, j] * ((q[b, i] - p[b, res.idx[b, i, j]]) ** 2).sum()
    rq, rp = torch.autograd.grad(ref, (q, p))
    torch.testing.assert_close(gq, rq)
    torch.testing.assert_close(gp, rp)


def test_ball_query_matches_ckdtree_and_grouped_feature_gradients():
    q, p = _clouds(2, 30, 300, seed=2)
    radius, k = 0.04, 16
    idx = ball_query(q, p, radius, k)
    assert idx.shape == (2, 30, k)
    for b in range(2):
        tree = cKDTree(p[b].numpy())
        for i in range(30):
            inside = sorted(tree.query_ball_point(q[b, i].numpy(), radius))
            d_inside = ((p[b, inside] - q[b, i]) ** 2).sum(-1).numpy()
            nearest_first = [inside[j] for j in np.argsort(d_inside, kind="stable")]
            got = idx[b, i].tolist()
            if len(inside) >= k:
                # The k nearest of the points inside the ball.
                assert set(got) == set(nearest_first[:k])
            else:
                assert set(got[: len(inside)]) == set(inside)
                nearest = int(tree.query(q[b, i].numpy(), k=1)[1])
                assert all(j == nearest for j in got[len(inside) :])
    # A query far from every point: all slots hold its nearest neighbour.
    far = torch.full((1, 1, 3), 5.0, dtype=torch.float64)
    idx_far = ball_query(far, p[:1], radius, 4)
    nearest = int(cKDTree(p[0].numpy()).query(far[0, 0].numpy())[1])
    assert idx_far.tolist() == [[[nearest] * 4]]
    # Gradients of grouped features (as in set abstraction) vs. a loop.
    feats = torch.randn(2, 300, 5, dtype=torch.float64, requires_grad=True)
    grouped = gather_points(feats, idx)  # (2, 30, k, 5)
    w = torch.randn_like(grouped)
    (g,) = torch.autograd.grad((grouped.amax(dim=2) * w[:, :, 0]).sum(), feats)
    ref = torch.zeros(())
    for b in range(2):
        for i in range(30):
            ref = ref + (feats[b, idx[b, i]].amax(dim=0) * w[b, i, 0]).sum()
    (gr,) = torch.autograd.grad(ref, feats)
    torch.testing.assert_close(g, gr)


def test_ball_query_pads_when_k_exceeds_n():
    q, p = _clouds(1, 3, 5, seed=4)
    idx = ball_query(q, p, 10.0, 8)  # every point inside
    assert idx.shape == (1, 3, 8)
    for i in range(3):
        assert set(idx[0, i, :5].tolist()) == set(range(5))


def _fps_reference(x: np.ndarray, s: int) -> list[int]:
    picked = [0]
    d = ((x - x[0]) ** 2).sum(-1)
    for _ in range(s - 1):
        nxt = int(np.argmax(d))
        picked.append(nxt)
        d = np.minimum(d, ((x - x[nxt]) ** 2).sum(-1))
    return picked


def test_fps_matches_reference_and_spreads():
    _, p = _clouds(3, 1, 500, seed=5)
    idx = farthest_point_sample(p, 40)
    for b in range(3):
        assert idx[b].tolist() == _fps_reference(p[b].numpy(), 40)
        assert len(set(idx[b].tolist())) == 40
    start = torch.tensor([7, 8, 9])
    idx2 = farthest_point_sample(p, 5, start_idx=start)
    assert idx2[:, 0].tolist() == [7, 8, 9]
    # On two far clusters, the first two picks land in different clusters.
    g = torch.Generator().manual_seed(0)
    two = torch.cat([torch.rand(1, 50, 3, generator=g), torch.rand(1, 50, 3, generator=g) + 10], 1)
    first = farthest_point_sample(two, 2)[0]
    assert (first < 50).sum() == 1


def test_chamfer_matches_brute_force_with_masks_and_gradients():
    x, y = _clouds(2, 30, 45, seed=6)
    x.requires_grad_(True)
    y.requires_grad_(True)
    x_mask = torch.ones(2, 30, dtype=torch.bool)
    x_mask[1, 20:] = False
    y_mask = torch.ones(2, 45, dtype=torch.bool)
    y_mask[0, :10] = False
    for squared in (True, False):
        res = chamfer_distance(x, y, x_mask=x_mask, y_mask=y_mask, squared=squared)
        ref = []
        for b in range(2):
            xb, yb = x[b][x_mask[b]], y[b][y_mask[b]]
            d = ((xb[:, None] - yb[None]) ** 2).sum(-1)
            if not squared:
                d = (d + 1e-12).sqrt()
            ref.append(d.min(1).values.mean() + d.min(0).values.mean())
        ref = torch.stack(ref)
        torch.testing.assert_close(res.distance, ref)
        g = torch.autograd.grad(res.distance.sum(), (x, y))
        gr = torch.autograd.grad(ref.sum(), (x, y))
        torch.testing.assert_close(g[0], gr[0])
        torch.testing.assert_close(g[1], gr[1])
    # Identical clouds have zero distance.
    assert chamfer_distance(x, x).distance.abs().max() < 1e-12


def test_bad_shapes_raise():
    with pytest.raises(ValueError, match="k must be"):
        knn_points(torch.zeros(1, 2, 3), torch.zeros(1, 4, 3), 5)
    with pytest.raises(ValueError, match="must be"):
        farthest_point_sample(torch.zeros(4, 3), 2)
    with pytest.raises(ValueError, match="radius"):
        ball_query(torch.zeros(1, 2, 3), torch.zeros(1, 4, 3), 0.0, 2)
