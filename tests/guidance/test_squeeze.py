"""The squeeze setting of the guidance energy: contact vertices pressed in, by a known depth."""

from __future__ import annotations

import dataclasses

import pytest
import torch

from s2hgrasp.guidance import EnergyWeights, grasp_energy, object_surface
from s2hgrasp.guidance.energy import pull_vertex_ids
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.params import HAND_DIM


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


def _plane_below() -> torch.Tensor:
    return torch.tensor([[0.0, 0.0, 1.0, 1.0]])  # z = −1 m: far below every vertex


def test_squeeze_forgives_contact_vertices_only(hand):
    """The object fills y < y0, 2 mm above the rest hand's lowest y (its palm side): 26
    vertices are inside by up to 2 mm, 16 of them contact (palm / fingertip) vertices. With
    squeeze 3 mm only the other 10 count; without it, all of them."""
    H = torch.zeros(1, 1, HAND_DIM)
    verts = hand.forward_vector(H.view(1, HAND_DIM)).vertices[0]
    contact = torch.zeros(len(verts), dtype=torch.bool)
    contact[pull_vertex_ids(hand)] = True
    y0 = float(verts[:, 1].min()) + 0.002
    inside = verts[:, 1] < y0
    assert int((inside & contact).sum()) > 0 and int((inside & ~contact).sum()) > 0
    g = torch.linspace(-0.15, 0.15, 121)  # 2.5 mm spacing, wider than the hand
    xx, zz = torch.meshgrid(g, g, indexing="ij")
    sheet = torch.stack([xx.flatten(), torch.full_like(xx.flatten(), y0), zz.flatten()], -1)
    surface = dataclasses.replace(
        object_surface(sheet[None], max_points=None, grid_padding=None),
        normals=torch.tensor([0.0, 1.0, 0.0]).expand(1, len(sheet), 3).contiguous(),
    )
    base = EnergyWeights(surface_pull=0.0, table=0.0, joint_limits=0.0, self_penetration=0.0)
    plain = grasp_energy(H, hand=hand, surface=surface, plane=_plane_below(), weights=base)
    soft = grasp_energy(
        H,
        hand=hand,
        surface=surface,
        plane=_plane_below(),
        weights=dataclasses.replace(base, squeeze=0.003),
    )
    depth = torch.relu(y0 - verts[:, 1])  # point-to-plane depth of the nearest sheet point
    assert plain.penetration.item() == pytest.approx(depth.sum().item(), rel=1e-4)
    assert soft.penetration.item() == pytest.approx(depth[~contact].sum().item(), rel=1e-4)
    assert soft.penetration.item() < plain.penetration.item()

    # The pull: the mean over contact vertices within pull_radius of |signed distance| without
    # squeeze, of |signed distance + squeeze| with it (the pad's target is 3 mm deep); distances
    # from a brute-force search over the sheet, the sign from the side of y0.
    d = torch.cdist(verts[contact].double(), sheet.double()).min(-1).values
    signed = torch.where(verts[contact, 1] < y0, -d, d)
    for weights, got in ((base, plain), (dataclasses.replace(base, squeeze=0.003), soft)):
        target = (signed + weights.squeeze).abs()
        want = target[target < weights.pull_radius].mean()
        assert got.surface_pull.item() == pytest.approx(want.item(), rel=1e-4)
    assert soft.surface_pull.item() > plain.surface_pull.item()  # most contacts are outside


@pytest.mark.parametrize("squeeze", [-0.001, 0.03, float("nan")])
def test_bad_squeeze_is_a_clear_error(squeeze):
    from s2hgrasp.guidance.config import GuidanceConfig, default_energy_weights

    weights = dataclasses.replace(default_energy_weights(), squeeze=squeeze)
    with pytest.raises(ValueError, match="squeeze"):
        GuidanceConfig(weights=weights).validate()
