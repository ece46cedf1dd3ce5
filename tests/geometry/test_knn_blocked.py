"""The blocked neighbour searches of ``s2hgrasp.geometry.knn`` against the former whole-matrix
code path (``reference_search``) and against exact answers on ties.

The block size is shrunk so that every search here runs over several blocks of query rows,
including a last, partial one.
"""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.geometry import knn


@pytest.fixture()
def small_blocks(monkeypatch):
    monkeypatch.setattr(knn, "_BLOCK_ENTRIES", 700)  # (B=3) x (N ~ 50-200): 1-4 rows per block


def _clouds(B: int, S: int, N: int, seed: int, dtype: torch.dtype = torch.float32):
    g = torch.Generator().manual_seed(seed)
    return (
        torch.rand(B, S, 3, generator=g, dtype=dtype) * 0.2,
        torch.rand(B, N, 3, generator=g, dtype=dtype) * 0.2,
    )


@pytest.mark.parametrize("k", [1, 5])
def test_knn_equals_the_whole_matrix_path(small_blocks, k):
    q, p = _clouds(3, 37, 200, seed=1)
    got = knn.knn_points(q, p, k)
    with knn.reference_search():
        ref = knn.knn_points(q, p, k)
    torch.testing.assert_close(got.idx, ref.idx, rtol=0, atol=0)
    torch.testing.assert_close(got.dists, ref.dists, rtol=0, atol=0)


def test_knn_k1_takes_the_first_of_tied_points(small_blocks):
    # Exact duplicates in the searched cloud: the lowest index wins (``min`` semantics).
    q, p = _clouds(3, 23, 60, seed=2)
    p = torch.cat([p, p], dim=1)  # point j and j + 60 are the same
    idx = knn.knn_points(q, p, 1).idx[..., 0]
    d = ((q[:, :, None] - p[:, None]) ** 2).sum(-1)
    expected = torch.stack([d[b].argmin(dim=-1) for b in range(3)])  # argmin: the first
    assert (idx < 60).all()
    torch.testing.assert_close(idx, expected, rtol=0, atol=0)


def test_ball_query_equals_the_whole_matrix_path(small_blocks):
    q, p = _clouds(3, 29, 150, seed=3)
    for radius, k in ((0.03, 8), (0.08, 16), (0.5, 150), (0.05, 200)):
        got = knn.ball_query(q, p, radius, k)
        with knn.reference_search():
            ref = knn.ball_query(q, p, radius, k)
        torch.testing.assert_close(got, ref, rtol=0, atol=0)


@pytest.mark.parametrize("k", [2, 7])
def test_topk_padding_changes_nothing(small_blocks, k):
    # 64 k = 448 for k = 7: N = 400 gets 48 +inf columns (the partial-sort path of topk).
    q, p = _clouds(3, 31, 400, seed=8)
    assert knn._topk_padding(p, k, 400) == (48 if k == 7 else 0)
    got = knn.knn_points(q, p, k)
    d = ((q[:, :, None] - p[:, None]) ** 2).sum(-1)
    expected = d.sort(dim=-1).indices[..., :k]
    torch.testing.assert_close(got.idx, expected, rtol=0, atol=0)
    with knn.reference_search():
        torch.testing.assert_close(knn.knn_points(q, p, k).idx, got.idx, rtol=0, atol=0)
    assert (got.idx < 400).all()


@pytest.mark.parametrize("masked", [False, True])
def test_chamfer_equals_the_whole_matrix_path(small_blocks, masked):
    x, y = _clouds(3, 41, 57, seed=4)
    x_mask = y_mask = None
    if masked:
        x_mask = torch.rand(3, 41, generator=torch.Generator().manual_seed(5)) > 0.3
        y_mask = torch.rand(3, 57, generator=torch.Generator().manual_seed(6)) > 0.3
    x.requires_grad_(True)
    y.requires_grad_(True)
    got = knn.chamfer_distance(x, y, x_mask=x_mask, y_mask=y_mask)
    g_got = torch.autograd.grad(got.distance.sum(), (x, y))
    with knn.reference_search():
        ref = knn.chamfer_distance(x, y, x_mask=x_mask, y_mask=y_mask)
    g_ref = torch.autograd.grad(ref.distance.sum(), (x, y))
    torch.testing.assert_close(got.x_to_y, ref.x_to_y, rtol=0, atol=0)
    torch.testing.assert_close(got.y_to_x, ref.y_to_x, rtol=0, atol=0)
    torch.testing.assert_close(g_got[0], g_ref[0], rtol=0, atol=0)
    torch.testing.assert_close(g_got[1], g_ref[1], rtol=0, atol=0)


def test_chamfer_nearest_x_of_each_y_is_the_first_across_blocks(small_blocks):
    # x repeats itself, so every y has two equally near x, in different row blocks: the
    # column minimum that runs over the blocks must keep the lower index, as argmin does.
    x, y = _clouds(3, 20, 50, seed=7)
    x2 = torch.cat([x, x], dim=1)
    _, idx_yx = knn._nearest_both(x2, y, None, None)
    d = ((x2[:, :, None] - y[:, None]) ** 2).sum(-1)  # (B, 40, M)
    torch.testing.assert_close(idx_yx, d.argmin(dim=1), rtol=0, atol=0)
    assert (idx_yx < 20).all()


def test_reference_search_is_restored_after_an_error():
    with pytest.raises(RuntimeError), knn.reference_search():
        assert knn._use_reference
        raise RuntimeError("boom")
    assert not knn._use_reference
