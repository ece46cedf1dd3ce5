"""The training losses and gradients of S2HGrasp are the same with the blocked neighbour
searches as with the former whole-matrix ones (``s2hgrasp.geometry.knn.reference_search``)."""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.geometry import knn
from s2hgrasp.models.s2hgrasp_net import S2HGraspNet


def _losses_and_grads(model, batch, seed):
    torch.manual_seed(seed)  # the same t and ε on both paths
    model.zero_grad(set_to_none=True)
    losses = model(batch)
    losses.total.backward()
    terms = {k: float(v.detach()) for k, v in vars(losses).items()}
    grads = {n: p.grad.clone() for n, p in model.named_parameters() if p.grad is not None}
    return terms, grads


def test_training_step_is_the_same_on_both_search_paths(
    monkeypatch, stand_in_hand, make_small_config, small_batch
):
    monkeypatch.setattr(knn, "_BLOCK_ENTRIES", 4096)  # several blocks per search
    torch.manual_seed(0)
    model = S2HGraspNet(make_small_config(), stand_in_hand).train()
    terms, grads = _losses_and_grads(model, small_batch, seed=3)
    with knn.reference_search():
        ref_terms, ref_grads = _losses_and_grads(model, small_batch, seed=3)
    assert terms.keys() == ref_terms.keys()
    for k, v in terms.items():
        assert v == pytest.approx(ref_terms[k], rel=1e-6, abs=1e-9), k
    assert grads.keys() == ref_grads.keys()
    for n, g in grads.items():
        torch.testing.assert_close(g, ref_grads[n], rtol=1e-5, atol=1e-7, msg=n)
    assert terms["penetration"] >= 0 and terms["cmap"] > 0
