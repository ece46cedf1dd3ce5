"""Scene encoder ops, Global Perception heads and loss terms against references."""

from __future__ import annotations

import math

import pytest
import torch
import trimesh

from s2hgrasp.geometry.knn import ball_query, farthest_point_sample, gather_points
from s2hgrasp.models.global_perception import (
    CategoryHead,
    ShapeCompletionHead,
    TablePlaneHead,
    macro_f1,
)
from s2hgrasp.models.losses import (
    cmap_loss,
    completed_cloud,
    penetration_loss,
    plane_loss,
    vertex_normals,
)
from s2hgrasp.models.pointnet2 import PointTransformerBlock, SetAbstraction
from s2hgrasp.models.scene_encoder import SceneEncoder, SceneEncoderConfig


def test_set_abstraction_equals_naive_grouped_mlp():
    """The first-layer decomposition W[f_j; (p_j − c)/r] = W_f f_j + W_p p_j/r − W_p c/r gives
    exactly what a naive implementation (group, concatenate, MLP, max) gives with equal weights."""
    torch.manual_seed(0)
    sa = SetAbstraction(num_samples=16, radius=0.05, num_neighbors=8, in_channels=4, mlp=(8, 12))
    sa.eval()  # BatchNorm with running stats: a fixed affine map, so both paths compare exactly
    with torch.no_grad():
        for bn in (sa.bn1, sa.rest[1]):
            bn.running_mean.uniform_(-0.5, 0.5)
            bn.running_var.uniform_(0.5, 2.0)
    xyz = torch.rand(2, 100, 3) * 0.2
    feats = torch.randn(2, 100, 4)
    out = sa(xyz, feats)
    centres_idx = farthest_point_sample(xyz, 16)
    centres = gather_points(xyz, centres_idx)
    torch.testing.assert_close(out.xyz, centres)
    idx = ball_query(centres, xyz, 0.05, 8)
    rel = (gather_points(xyz, idx) - centres[:, :, None]) / 0.05  # (B, S, k, 3)
    grouped = torch.cat([rel, gather_points(feats, idx)], dim=-1)
    W = torch.cat([sa.lin_xyz.weight, sa.lin_feat.weight], dim=1)  # (8, 7)
    h = torch.relu(sa.bn1(grouped.reshape(-1, 7) @ W.T))
    h = sa.rest(h).view(2, 16, 8, -1).amax(dim=2)
    torch.testing.assert_close(out.features, h, rtol=1e-5, atol=1e-5)


def test_point_transformer_is_permutation_equivariant_and_translation_invariant():
    torch.manual_seed(1)
    block = PointTransformerBlock(channels=32, num_neighbors=6, pos_scale=0.1, groups=4)
    xyz = torch.rand(2, 20, 3)
    feats = torch.randn(2, 20, 32)
    out = block(xyz, feats)
    perm = torch.randperm(20)
    torch.testing.assert_close(
        block(xyz[:, perm], feats[:, perm]), out[:, perm], atol=1e-5, rtol=1e-5
    )
    torch.testing.assert_close(block(xyz + 3.0, feats), out, atol=1e-4, rtol=1e-4)


def test_scene_encoder_shapes_and_gradients():
    cfg = SceneEncoderConfig(
        sa1_samples=64,
        sa1_neighbors=8,
        sa1_mlp=(16, 32),
        sa2_samples=16,
        sa2_neighbors=8,
        sa2_mlp=(32, 32),
        token_dim=32,
        transformer_neighbors=4,
        global_dim=48,
    )
    enc = SceneEncoder(cfg)
    pts = (torch.rand(3, 200, 3) - 0.5) * 0.3
    pts.requires_grad_(True)
    out = enc(pts)
    assert out.tokens.shape == (3, 16, 32)
    assert out.xyz.shape == (3, 16, 3)
    assert out.global_feature.shape == (3, 48)
    out.global_feature.sum().backward()
    assert torch.isfinite(pts.grad).all() and pts.grad.abs().sum() > 0
    rep = out.repeat_interleave(2)
    assert rep.tokens.shape == (6, 16, 32)
    torch.testing.assert_close(rep.tokens[1], out.tokens[0])
    with pytest.raises(ValueError, match="at least 64 points"):
        enc(torch.zeros(1, 10, 3))


def test_gsp_gcp_plane_heads_shapes():
    F = torch.randn(4, 64)
    comp = ShapeCompletionHead(in_dim=64, num_coarse=32, grid_size=3)(F)
    assert comp.coarse.shape == (4, 32, 3) and comp.fine.shape == (4, 32 * 9, 3)
    assert CategoryHead(in_dim=64, num_categories=7)(F).shape == (4, 7)
    plane = TablePlaneHead(in_dim=64)(F)
    assert plane.shape == (4, 4)
    torch.testing.assert_close(plane[:, :3].norm(dim=-1), torch.ones(4))


def test_macro_f1_hand_computed():
    target = torch.tensor([0, 0, 1, 1, 2, 2])
    pred = torch.tensor([0, 1, 1, 1, 2, 0])
    # class 0: tp1 fp1 fn1 -> 0.5; class 1: tp2 fp1 fn0 -> 0.8; class 2: tp1 fp0 fn1 -> 2/3
    assert macro_f1(pred, target, num_classes=4) == pytest.approx((0.5 + 0.8 + 2 / 3) / 3)
    assert macro_f1(target, target, num_classes=3) == 1.0
    with pytest.raises(ValueError, match="class ids"):
        macro_f1(pred, target, num_classes=2)


def _sphere(radius: float = 0.05):
    s = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    return torch.as_tensor(s.vertices, dtype=torch.float64)[None], torch.as_tensor(s.faces)


def test_vertex_normals_of_sphere_point_outwards():
    v, f = _sphere()
    n = vertex_normals(v, f)
    cos = (n * v / v.norm(dim=-1, keepdim=True)).sum(-1)
    assert cos.min() > 0.999


def test_penetration_loss_on_sphere_hand():
    v, f = _sphere(0.05)
    n = vertex_normals(v, f)
    # Points on a ray: inside at 3 cm and 4.5 cm from the centre, outside at 6 cm and 20 cm.
    d = torch.tensor([0.03, 0.045, 0.06, 0.2], dtype=torch.float64)
    direction = torch.nn.functional.normalize(
        torch.tensor([0.3, -0.2, 0.9], dtype=torch.float64), dim=0
    )
    pts = (d[:, None] * direction)[None]
    mask = torch.ones(1, 4, dtype=torch.bool)
    loss = penetration_loss(
        hand_vertices=v, hand_normals=n, object_points=pts, object_mask=mask, max_dist=0.03
    )
    nearest = ((pts[0, :2, None] - v[0, None]) ** 2).sum(-1).min(-1).values  # the two inside, m²
    nearest = nearest * 1e4  # the loss is in cm²
    assert float(loss) == pytest.approx(float(nearest.mean()), rel=1e-9)
    # The 3 cm point is 2 cm deep: beyond a 1.5 cm gate it is not counted.
    loss_gated = penetration_loss(
        hand_vertices=v, hand_normals=n, object_points=pts, object_mask=mask, max_dist=0.015
    )
    assert float(loss_gated) == pytest.approx(float(nearest[1]), rel=1e-9)
    none = penetration_loss(
        hand_vertices=v,
        hand_normals=n,
        object_points=pts[:, 2:],
        object_mask=mask[:, 2:],
        max_dist=0.03,
    )
    assert float(none) == 0.0


def test_plane_and_cmap_losses_analytic():
    verts = torch.tensor([[[0.0, 0.0, 0.02], [0.0, 0.0, -0.01], [0.0, 0.0, -0.03]]])
    plane = torch.tensor([[0.0, 0.0, 1.0, 0.0]])  # z = 0, up
    assert float(plane_loss(hand_vertices=verts, plane=plane)) == pytest.approx(0.04)
    obj = torch.tensor([[[0.0, 0.0, 0.0], [0.0, 0.005, 0.0], [1.0, 0.0, 0.0]]])
    mask = torch.ones(1, 3, dtype=torch.bool)
    gt = torch.tensor([[[0.0, 0.0, 0.001]]])
    pred = torch.tensor([[[0.0, 0.0, 0.02]]], requires_grad=True)
    loss = cmap_loss(
        pred_contact=pred, gt_contact=gt, object_points=obj, object_mask=mask, threshold=0.01
    )
    # Contact map (from GT): the first two points. Sum of squared distances to pred.
    assert float(loss.detach()) == pytest.approx(0.02**2 + (0.005**2 + 0.02**2), rel=1e-5)
    loss.backward()
    assert pred.grad[0, 0, 2] > 0  # pulled down towards the object
    literal = cmap_loss(
        pred_contact=pred,
        gt_contact=gt,
        object_points=obj,
        object_mask=mask,
        threshold=0.01,
        mask_from="pred",
    )
    assert (
        float(literal.detach()) == 0.0
    )  # the literal form: the far predicted hand has no contact map


def test_completed_cloud_keeps_only_new_points():
    pts = torch.tensor([[[0.0, 0, 0], [0.1, 0, 0], [5.0, 5, 5]]])
    labels = torch.tensor([[True, True, False]])  # the last is a table point
    comp = torch.tensor([[[0.001, 0, 0], [0.05, 0, 0], [5.0, 5, 5.001]]])
    cloud, mask = completed_cloud(points=pts, object_mask=labels, completion=comp, threshold=0.01)
    assert cloud.shape == (1, 6, 3)
    # Near an input object point: dropped; new: kept; near a *table* point only: kept.
    assert mask.tolist() == [[True, True, False, False, True, True]]
    cloud2, mask2 = completed_cloud(points=pts, object_mask=labels, completion=None, threshold=0.01)
    assert cloud2 is pts and mask2 is labels
    assert math.isfinite(float(cloud.sum()))


def test_penetration_loss_descent_pushes_the_hand_out():
    """Gradient descent on L_penetr alone moves a sphere "hand" off an object patch it overlaps."""
    v, f = _sphere(0.05)
    g = torch.Generator().manual_seed(0)
    patch = torch.rand(1, 200, 3, generator=g, dtype=torch.float64) * 0.04 - 0.02
    patch[..., 2] = 0.035  # a horizontal patch through the sphere's upper part
    mask = torch.ones(1, 200, dtype=torch.bool)
    T = torch.zeros(1, 1, 3, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.SGD([T], lr=20.0)

    def loss_at(T):
        moved = v + T
        return penetration_loss(
            hand_vertices=moved,
            hand_normals=vertex_normals(moved, f),
            object_points=patch,
            object_mask=mask,
            max_dist=0.05,
        )

    first = float(loss_at(T).detach())
    assert first > 1e-4
    for _ in range(300):
        opt.zero_grad()
        loss = loss_at(T)
        if float(loss.detach()) == 0.0:
            break
        loss.backward()
        opt.step()
    assert float(loss_at(T).detach()) == 0.0
    inside = (patch - T.detach()).norm(dim=-1) < 0.05 - 1e-3
    assert not bool(inside.any())
