"""Skinning a subset of vertices equals selecting them from the full output."""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.hand import load_hand


def _random_params(B: int, dtype: torch.dtype) -> torch.Tensor:
    g = torch.Generator().manual_seed(4)
    H = 0.3 * torch.randn(B, 61, generator=g, dtype=torch.float64)
    return H.to(dtype)


@pytest.mark.parametrize("which", ["open", "synthetic"])
def test_vertex_subset_matches_full_output_and_gradients(which, synthetic_hand):
    hand = load_hand("open") if which == "open" else synthetic_hand  # synthetic: with posedirs
    if which == "synthetic":
        assert hand.has_posedirs
    V = hand.num_vertices
    ids = torch.randperm(V, generator=torch.Generator().manual_seed(1))[: V // 3]
    H = _random_params(5, hand.dtype).requires_grad_(True)
    full = hand.forward_vector(H)
    sub = hand.forward_vector(H, vertex_ids=ids)
    tol = 1e-6 if hand.dtype == torch.float32 else 1e-12
    assert sub.vertices.shape == (5, len(ids), 3)
    assert torch.allclose(sub.vertices, full.vertices[:, ids], atol=tol)
    assert torch.allclose(sub.joints, full.joints, atol=tol)
    w = torch.randn(sub.vertices.shape, dtype=hand.dtype)
    (g_sub,) = torch.autograd.grad((sub.vertices * w).sum() + sub.joints.sum(), H)
    (g_full,) = torch.autograd.grad((full.vertices[:, ids] * w).sum() + full.joints.sum(), H)
    assert torch.allclose(g_sub, g_full, atol=1e-5 if hand.dtype == torch.float32 else 1e-10)


def test_vertex_subset_rejects_a_matrix():
    hand = load_hand("open")
    with pytest.raises(ValueError, match="vertex_ids"):
        hand.forward_vector(torch.zeros(1, 61), vertex_ids=torch.zeros(2, 2, dtype=torch.long))
