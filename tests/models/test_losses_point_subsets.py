"""The hand losses that search only the points that can count (compacted clouds, box gates,
per-sample searches) give the values and gradients of their former full-cloud code, which
``knn.reference_search()`` runs."""

from __future__ import annotations

import math

import pytest
import torch

from s2hgrasp.geometry import knn
from s2hgrasp.models import losses

B, P = 5, 400


def _sphere(n: int, radius: float) -> tuple[torch.Tensor, torch.Tensor]:
    """n points on a sphere (Fibonacci lattice) and their outward normals."""
    i = torch.arange(n, dtype=torch.float32) + 0.5
    z = 1 - 2 * i / n
    r = (1 - z * z).sqrt()
    phi = math.pi * (1 + 5**0.5) * i
    normals = torch.stack([r * phi.cos(), r * phi.sin(), z], dim=-1)
    return normals * radius, normals


def _scene(seed: int) -> dict[str, torch.Tensor]:
    """A sphere "hand" of radius 3 cm per sample, object points around and inside it, table
    points (mask False) everywhere; sample 3 has its hand 1 m away, sample 4 no valid point."""
    g = torch.Generator().manual_seed(seed)
    verts, normals = _sphere(300, 0.03)
    centres = torch.rand(B, 1, 3, generator=g) * 0.04 - 0.02
    centres[3] += 1.0
    hand = verts.unsqueeze(0) + centres  # (B, 300, 3)
    points = torch.rand(B, P, 3, generator=g) * 0.16 - 0.08
    mask = torch.rand(B, P, generator=g) < 0.5
    mask[4] = False
    return {
        "hand": hand,
        "normals": normals.expand(B, -1, -1).clone(),
        "points": points,
        "mask": mask,
        "pred_offset": torch.randn(B, 1, 3, generator=g) * 0.005,
    }


@pytest.fixture(params=["per_sample", "batched"])
def search_mode(request, monkeypatch):
    """Run the new code on its per-sample (CPU) path and on its padded batched (CUDA) path."""
    if request.param == "batched":
        monkeypatch.setattr(losses, "_PER_SAMPLE_DEVICES", ())
    return request.param


def _value_and_grads(fn, tensors: dict[str, torch.Tensor], **kwargs):
    leaves = {k: v.clone().requires_grad_() for k, v in tensors.items()}
    out = fn(**leaves, **kwargs)
    grads = torch.autograd.grad(out, list(leaves.values()), allow_unused=True)
    return out.detach(), {
        k: torch.zeros_like(v) if g is None else g
        for (k, v), g in zip(leaves.items(), grads, strict=True)
    }


def _assert_same(new, ref):
    torch.testing.assert_close(new[0], ref[0], rtol=1e-5, atol=1e-12)
    for k in ref[1]:
        torch.testing.assert_close(new[1][k], ref[1][k], rtol=1e-5, atol=1e-9, msg=k)


@pytest.mark.parametrize("patch", [False, True])
@pytest.mark.parametrize("seed", [0, 1])
def test_penetration_loss_matches_the_full_cloud_search(search_mode, seed, patch):
    s = _scene(seed)
    if patch:  # the points near the hand are a small patch through one side of it
        g = torch.Generator().manual_seed(seed + 20)
        centre = s["hand"].mean(1, keepdim=True) + torch.tensor([0.025, 0.0, 0.0])
        s["points"][:, :100] = centre + torch.randn(B, 100, 3, generator=g) * 0.006
        s["points"][:, 100:] += torch.tensor([0.0, 0.0, 0.2])
    tensors = {"hand_vertices": s["hand"], "object_points": s["points"]}

    def loss(**t):
        return losses.penetration_loss(
            hand_normals=s["normals"], object_mask=s["mask"], max_dist=0.02, **t
        )

    new = _value_and_grads(loss, tensors)
    with knn.reference_search():
        ref = _value_and_grads(loss, tensors)
    _assert_same(new, ref)
    assert new[0] > 0 and new[1]["hand_vertices"].abs().sum() > 0  # points were inside


@pytest.mark.parametrize("mask_from", ["gt", "pred"])
@pytest.mark.parametrize("seed", [0, 1])
def test_cmap_loss_matches_the_full_cloud_search(search_mode, mask_from, seed):
    s = _scene(seed)
    gt = s["hand"][:, ::3]  # (B, 100, 3) "contact vertices"
    tensors = {"pred_contact": gt + s["pred_offset"], "object_points": s["points"]}

    def loss(**t):
        return losses.cmap_loss(
            gt_contact=gt, object_mask=s["mask"], threshold=0.01, mask_from=mask_from, **t
        )

    new = _value_and_grads(loss, tensors)
    with knn.reference_search():
        ref = _value_and_grads(loss, tensors)
    _assert_same(new, ref)
    assert new[0] > 0 and new[1]["pred_contact"].abs().sum() > 0


@pytest.mark.parametrize("seed", [0, 1])
def test_completed_cloud_keeps_the_same_points(search_mode, seed):
    s = _scene(seed)
    g = torch.Generator().manual_seed(seed + 10)
    # Half the completion points near (within ~θ of) object points, half anywhere.
    near = s["points"][:, :64] + torch.randn(B, 64, 3, generator=g) * 0.006
    comp = torch.cat([near, torch.rand(B, 64, 3, generator=g) * 0.3 - 0.15], dim=1)
    kwargs = {"points": s["points"], "object_mask": s["mask"], "completion": comp}
    cloud, mask = losses.completed_cloud(threshold=0.01, **kwargs)
    with knn.reference_search():
        ref_cloud, ref_mask = losses.completed_cloud(threshold=0.01, **kwargs)
    assert torch.equal(cloud, ref_cloud)
    assert torch.equal(mask, ref_mask)
    kept = mask[:, P:]
    assert not kept[:3].all() and kept[4].all()  # some dropped; nothing covers sample 4


def test_no_valid_point_gives_zero_losses_with_gradients(search_mode):
    s = _scene(0)
    none = torch.zeros(B, P, dtype=torch.bool)
    hand = s["hand"].clone().requires_grad_()
    pen = losses.penetration_loss(
        hand_vertices=hand,
        hand_normals=s["normals"],
        object_points=s["points"],
        object_mask=none,
        max_dist=0.02,
    )
    cmap = losses.cmap_loss(
        pred_contact=hand,
        gt_contact=s["hand"],
        object_points=s["points"],
        object_mask=none,
        threshold=0.01,
    )
    (grad,) = torch.autograd.grad(pen + cmap, hand)
    assert float(pen.detach()) == 0.0 and float(cmap.detach()) == 0.0
    assert torch.equal(grad, torch.zeros_like(grad))


def test_reference_search_runs_the_former_loss_code(monkeypatch):
    calls = []
    former = losses._former_penetration_loss

    def spy(**kw):
        calls.append(kw["object_points"].shape[1])
        return former(**kw)

    monkeypatch.setattr(losses, "_former_penetration_loss", spy)
    s = _scene(0)
    kwargs = {
        "hand_vertices": s["hand"],
        "hand_normals": s["normals"],
        "object_points": s["points"],
        "object_mask": s["mask"],
        "max_dist": 0.02,
    }
    with knn.reference_search():
        losses.penetration_loss(**kwargs)
    assert calls == [P]  # one search over the whole cloud, table points included
    calls.clear()
    losses.penetration_loss(**kwargs)
    assert calls and all(n < P for n in calls)  # the new path searches fewer points


def test_completion_loss_matches_the_former_argument_order():
    g = torch.Generator().manual_seed(3)
    tensors = {
        "coarse": torch.randn(3, 16, 3, generator=g) * 0.05,
        "fine": torch.randn(3, 64, 3, generator=g) * 0.05,
        "target": torch.randn(3, 200, 3, generator=g) * 0.05,
    }
    new = _value_and_grads(losses.completion_loss, tensors)
    with knn.reference_search():
        ref = _value_and_grads(losses.completion_loss, tensors)
    _assert_same(new, ref)
    # Independent answer: the squared Chamfer distance from the whole distance matrix.
    d = torch.cdist(tensors["fine"], tensors["target"]).square()
    cd_fine = d.min(2).values.mean(1) + d.min(1).values.mean(1)
    d = torch.cdist(tensors["coarse"], tensors["target"]).square()
    cd_coarse = d.min(2).values.mean(1) + d.min(1).values.mean(1)
    torch.testing.assert_close(new[0], (cd_fine + cd_coarse).mean(), rtol=1e-5, atol=1e-9)
