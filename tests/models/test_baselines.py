"""GraspCVAE, PCN and the two-stage pipelines: shapes, frames, references, freezing, building.

Uses the model tests' stand-in hand and synthetic batch (tests/models/conftest.py).
"""

from __future__ import annotations

import dataclasses

import pytest
import torch

from s2hgrasp.engine.checkpoint import load_matching_weights
from s2hgrasp.geometry.knn import chamfer_distance
from s2hgrasp.hand.params import HAND_DIM, TRANSL
from s2hgrasp.models.baselines import (
    ARCHS,
    PCN,
    BaselineConfig,
    GraspCVAE,
    GraspCVAEConfig,
    GraspCVAELossWeights,
    PCNConfig,
    TwoStageNet,
    build_arch,
    init_weights_for,
)
from s2hgrasp.models.baselines.graspcvae import gaussian_kl
from s2hgrasp.models.baselines.pointnet import PointNetEncoder, masked_max
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig

GC_SMALL = GraspCVAEConfig(
    object_mlp=(32, 64), hand_mlp=(32, 64), hand_vertices=32, encoder_hidden=(64,),
    decoder_hidden=(64,),
)  # fmt: skip
PCN_SMALL = PCNConfig(first=(32, 64), second=(64, 128), num_coarse=32, grid_size=2)


def _shift(batch: dict[str, torch.Tensor], d: torch.Tensor) -> dict[str, torch.Tensor]:
    out = dict(batch)
    out["points"] = batch["points"] + d
    out["object_points_full"] = batch["object_points_full"] + d
    hand = batch["hand"].clone()
    hand[:, TRANSL] += d
    out["hand"] = hand
    return out


def test_gaussian_kl_matches_torch_distributions():
    g = torch.Generator().manual_seed(0)
    mu, logvar = torch.randn(5, 7, generator=g), torch.randn(5, 7, generator=g)
    q = torch.distributions.Normal(mu, (0.5 * logvar).exp())
    p = torch.distributions.Normal(torch.zeros_like(mu), torch.ones_like(mu))
    ref = torch.distributions.kl_divergence(q, p).sum(-1)
    assert torch.allclose(gaussian_kl(mu, logvar), ref, atol=1e-5)
    assert gaussian_kl(torch.zeros(2, 3), torch.zeros(2, 3)).abs().max() == 0


def test_masked_max_matches_reference():
    g = torch.Generator().manual_seed(1)
    x = torch.randn(3, 10, 4, generator=g)
    mask = torch.rand(3, 10, generator=g) > 0.5
    mask[2] = False
    got = masked_max(x, mask)
    for b in range(2):
        assert torch.equal(got[b], x[b][mask[b]].max(dim=0).values)
    assert torch.equal(got[2], torch.zeros(4))


def test_graspcvae_losses_and_gradients(stand_in_hand, small_batch):
    model = GraspCVAE(GC_SMALL, stand_in_hand)
    losses = model(small_batch)
    assert torch.isfinite(losses.total) and losses.kl >= 0
    w = GC_SMALL.loss
    expected = (
        w.param * losses.param
        + w.vertex * losses.vertex
        + w.kl * losses.kl
        + w.cmap * losses.cmap
        + w.penetration * losses.penetration
    )
    assert torch.allclose(losses.total, expected)
    losses.total.backward()
    for name in ("object_encoder", "hand_encoder", "posterior", "decoder"):
        grads = [p.grad for p in getattr(model, name).parameters()]
        assert any(g is not None and g.abs().sum() > 0 for g in grads), name


def test_graspcvae_is_translation_equivariant(stand_in_hand, small_batch):
    """Re-centring: moving the scene by d moves T by d and nothing else, in training and
    sampling (same random draws)."""
    model = GraspCVAE(GC_SMALL, stand_in_hand)
    d = torch.tensor([0.3, -0.2, 0.5])
    torch.manual_seed(3)
    a = model(small_batch)
    torch.manual_seed(3)
    b = model(_shift(small_batch, d))
    assert torch.allclose(a.total, b.total, rtol=1e-4, atol=1e-5)
    pts = small_batch["points"]
    ha = model.sample(pts, num_grasps=3, generator=torch.Generator().manual_seed(0))
    hb = model.sample(pts + d, num_grasps=3, generator=torch.Generator().manual_seed(0))
    assert ha.hand.shape == (4, 3, HAND_DIM)
    assert torch.allclose(hb.hand[..., TRANSL], ha.hand[..., TRANSL] + d, atol=1e-5)
    assert torch.allclose(hb.hand[..., :58], ha.hand[..., :58], atol=1e-5)
    assert not torch.allclose(ha.hand[:, 0], ha.hand[:, 1])  # different z, different grasps


def test_graspcvae_fits_a_batch(stand_in_hand, small_batch):
    torch.manual_seed(0)
    loss = GraspCVAELossWeights(kl=0.01, cmap=0.0, penetration=0.0)
    model = GraspCVAE(dataclasses.replace(GC_SMALL, loss=loss), stand_in_hand)
    opt = torch.optim.Adam(model.parameters(), lr=3e-3)
    first = None
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # tiny matrices: extra threads only contend on a busy machine
    try:
        for _ in range(25):
            losses = model(small_batch)
            first = float(losses.param.detach()) if first is None else first
            opt.zero_grad()
            losses.total.backward()
            opt.step()
    finally:
        torch.set_num_threads(threads)
    assert float(losses.param.detach()) < 0.5 * first


def test_pcn_chamfer_loss_and_frame(small_batch):
    torch.manual_seed(0)
    pcn = PCN(PCN_SMALL)
    out = pcn.complete(small_batch["points"])
    assert out.coarse.shape == (4, 32, 3) and out.fine.shape == (4, 32 * 4, 3)
    losses = pcn(small_batch)
    ref = chamfer_distance(out.coarse, small_batch["object_points_full"]).distance.mean()
    # slow reference for the fine term: brute-force nearest neighbours
    fine, target = out.fine, small_batch["object_points_full"]
    d = ((fine[:, :, None] - target[:, None]) ** 2).sum(-1)
    ref_fine = (d.min(2).values.mean(1) + d.min(1).values.mean(1)).mean()
    assert torch.allclose(losses.coarse, ref, atol=1e-7)
    assert torch.allclose(losses.fine, ref_fine, atol=1e-7)
    assert torch.allclose(losses.total, losses.coarse + losses.fine)
    d = torch.tensor([-0.1, 0.2, 0.4])
    moved = pcn.complete(small_batch["points"] + d)
    assert torch.allclose(moved.fine, out.fine + d, atol=1e-5)


def test_pcn_object_input_ignores_table_points(small_batch):
    torch.manual_seed(0)
    pcn = PCN(PCNConfig(input="object", first=(32, 64), second=(64, 128), num_coarse=32))
    labels = small_batch["point_labels"]
    a = pcn.complete(small_batch["points"], point_labels=labels).fine
    moved = small_batch["points"].clone()
    table = labels == 0
    moved[table] = moved[table] + torch.tensor([0.5, 0.5, 0.5])
    b = pcn.complete(moved, point_labels=labels).fine
    assert torch.allclose(a, b, atol=1e-6)
    with pytest.raises(ValueError, match="point_labels"):
        pcn.complete(small_batch["points"])


def test_two_stage_freezes_pcn_and_trains_the_generator(stand_in_hand, small_batch):
    torch.manual_seed(0)
    net = TwoStageNet(pcn=PCN(PCN_SMALL), generator=GraspCVAE(GC_SMALL, stand_in_hand))
    pcn_before = {k: v.clone() for k, v in net.pcn.state_dict().items()}
    gen_before = {k: v.clone() for k, v in net.generator.state_dict().items()}
    net.train()
    assert not net.pcn.training and net.generator.training
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    losses = net(small_batch)
    opt.zero_grad()
    losses.total.backward()
    opt.step()
    for k, v in net.pcn.state_dict().items():
        assert torch.equal(v, pcn_before[k]), k
    assert any(not torch.equal(v, gen_before[k]) for k, v in net.generator.state_dict().items())

    cloud, labels, completion = net.completed_cloud(
        small_batch["points"], small_batch["point_labels"]
    )
    N = small_batch["points"].shape[1]
    assert torch.equal(cloud[:, :N], small_batch["points"])
    assert torch.equal(cloud[:, N:], completion)
    assert torch.equal(labels[:, :N], small_batch["point_labels"])
    assert bool((labels[:, N:] == 1).all())
    gen = torch.Generator().manual_seed(0)
    out = net.sample(small_batch["points"], num_grasps=2, generator=gen)
    assert out.hand.shape == (4, 2, HAND_DIM)
    assert torch.allclose(out.completion, net.pcn.complete(small_batch["points"]).fine)
    # The generator sampled on the completed cloud, not on the raw one.
    direct = net.generator.sample(cloud, num_grasps=2, generator=torch.Generator().manual_seed(0))
    assert torch.allclose(out.hand, direct.hand)


def test_every_arch_builds(stand_in_hand):
    small = S2HGraspConfig(num_categories=5)
    baseline = BaselineConfig(graspcvae=GC_SMALL, pcn=PCN_SMALL)
    kinds = {
        arch: type(build_arch(arch=arch, model=small, baseline=baseline, hand=stand_in_hand))
        for arch in ARCHS
    }
    assert kinds["graspcvae"] is GraspCVAE and kinds["pcn"] is PCN
    assert kinds["pcn_gc"] is TwoStageNet and kinds["pcn_dg"] is TwoStageNet
    with pytest.raises(ValueError, match="unknown arch"):
        build_arch(arch="gcn", model=small, baseline=baseline, hand=stand_in_hand)


def test_two_stage_init_copies_a_pcn_checkpoint(stand_in_hand):
    torch.manual_seed(0)
    trained = PCN(PCN_SMALL)
    torch.manual_seed(1)
    net = TwoStageNet(pcn=PCN(PCN_SMALL), generator=GraspCVAE(GC_SMALL, stand_in_hand))
    weights, prefixes = init_weights_for("pcn_gc", trained.state_dict())
    names = load_matching_weights(net, weights, prefixes=prefixes)
    assert len(names) == len(trained.state_dict())
    for k, v in trained.state_dict().items():
        assert torch.equal(net.pcn.state_dict()[k], v)
    with pytest.raises(ValueError, match="init_from"):
        init_weights_for("graspcvae", trained.state_dict())


def test_pointnet_encoder_is_permutation_invariant():
    torch.manual_seed(0)
    enc = PointNetEncoder(first=(16, 32), second=(32, 48))
    x = torch.randn(2, 50, 3) * 0.05
    perm = torch.randperm(50)
    assert enc.out_dim == 48
    assert torch.allclose(enc(x), enc(x[:, perm]), atol=1e-6)
