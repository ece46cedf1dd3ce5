"""Farthest point sampling against the former loop (kept here as the reference): identical
indices for the same start, ties included."""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.geometry.knn import farthest_point_sample


def _former_fps(points: torch.Tensor, num_samples: int, start_idx=None) -> torch.Tensor:
    """The loop ``farthest_point_sample`` ran before (advanced indexing, ``argmax``)."""
    B, N, _ = points.shape
    pts_t = points.transpose(1, 2).contiguous()
    idx = torch.empty(B, num_samples, dtype=torch.long)
    far = torch.zeros(B, dtype=torch.long) if start_idx is None else start_idx.clone()
    min_d = torch.full((B, N), float("inf"), dtype=points.dtype)
    batch = torch.arange(B)
    for i in range(num_samples):
        idx[:, i] = far
        centre = points[batch, far].unsqueeze(-1)  # (B, D, 1)
        d = (pts_t - centre).square_().sum(1)
        torch.minimum(min_d, d, out=min_d)
        far = torch.argmax(min_d, dim=-1)
    return idx


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_fps_equals_the_former_loop(dtype):
    g = torch.Generator().manual_seed(0)
    pts = torch.rand(4, 700, 3, generator=g, dtype=dtype) * 0.3
    for S in (1, 64, 256):
        torch.testing.assert_close(
            farthest_point_sample(pts, S), _former_fps(pts, S), rtol=0, atol=0
        )
    start = torch.tensor([5, 0, 699, 123])
    torch.testing.assert_close(
        farthest_point_sample(pts, 100, start_idx=start),
        _former_fps(pts, 100, start_idx=start),
        rtol=0,
        atol=0,
    )


def test_fps_ties_go_to_the_lowest_index_as_before():
    # A grid with repeated points: many exactly equal distances at every step.
    g = torch.arange(5, dtype=torch.float32) * 0.01
    grid = torch.stack(torch.meshgrid(g, g, g, indexing="ij"), dim=-1).reshape(1, -1, 3)
    pts = torch.cat([grid, grid], dim=1).repeat(2, 1, 1)  # (2, 250, 3), each point twice
    got = farthest_point_sample(pts, 125, start_idx=torch.tensor([0, 62]))
    torch.testing.assert_close(
        got, _former_fps(pts, 125, start_idx=torch.tensor([0, 62])), rtol=0, atol=0
    )
    assert (got[:, 1:] < 125).all()  # the first copy of a tied point is picked


def test_reference_search_runs_the_former_loop_with_the_same_answer():
    from s2hgrasp.geometry import knn

    pts = torch.rand(3, 300, 3, generator=torch.Generator().manual_seed(2))
    with knn.reference_search():
        ref = farthest_point_sample(pts, 50)
    torch.testing.assert_close(ref, _former_fps(pts, 50), rtol=0, atol=0)
    torch.testing.assert_close(farthest_point_sample(pts, 50), ref, rtol=0, atol=0)
