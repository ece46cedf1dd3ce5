"""The nearest-point candidate grid against brute-force nearest neighbours."""

from __future__ import annotations

import torch

from s2hgrasp.geometry.knn import build_point_grid, grid_nearest, knn_points


def _cloud(n: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    d = torch.nn.functional.normalize(torch.randn(n, 3, generator=g), dim=-1)
    return d * torch.tensor([0.04, 0.03, 0.07]) + torch.tensor([0.1, -0.05, 0.4])


def test_grid_nearest_matches_brute_force_near_the_cloud():
    pts = torch.stack([_cloud(2048, 0), _cloud(2048, 1)])  # (2, 2048, 3)
    g = torch.Generator().manual_seed(2)
    q = pts[:, torch.randint(0, 2048, (5000,), generator=g)]
    q = q + 0.03 * torch.randn(q.shape, generator=g)
    grid = build_point_grid(pts, padding=0.04)
    idx = grid_nearest(grid, q, pts)
    true = knn_points(q, pts, 1)
    d = (torch.gather(pts, 1, idx[..., None].expand(-1, -1, 3)) - q).square().sum(-1)
    exact = d <= true.dists[..., 0] + 1e-10
    assert exact.float().mean() > 0.995
    # Where not exact, the answer is still a cloud point only slightly farther.
    assert (d.sqrt() - true.dists[..., 0].sqrt()).max() < 0.003
    # Batched: each cloud alone gives the same answer.
    alone = grid_nearest(build_point_grid(pts[1:], padding=0.04), q[1:], pts[1:])
    assert torch.equal(alone, idx[1:])


def test_grid_nearest_far_queries_get_a_farther_cloud_point():
    pts = _cloud(500, 3)[None]
    q = torch.tensor([[[1.0, 1.0, 1.0], [-2.0, 0.0, 0.4], [0.1, -0.05, 0.4]]])
    idx = grid_nearest(build_point_grid(pts, padding=0.02, size=8), q, pts)
    assert idx.shape == (1, 3) and idx.min() >= 0 and idx.max() < 500
    d = (pts[0, idx[0]] - q[0]).norm(dim=-1)
    true = knn_points(q, pts, 1).dists[0, :, 0].sqrt()
    assert (d >= true - 1e-7).all()
