"""The fingertip term of the guidance energy: a slow reference, its gradient, a real hand."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from s2hgrasp.guidance import EnergyWeights, fingertip_energy, grasp_energy, object_surface
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.guidance.energy import fingertip_positions, guidance_vertex_ids
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.params import HAND_DIM
from s2hgrasp.hand.zones import FINGERTIP_ZONES


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


def _reference(distance: np.ndarray, finger: np.ndarray, count: int, radius: float) -> np.ndarray:
    """Loops over scenes, hands and fingers."""
    B, K, _ = distance.shape
    out = np.zeros((B, K))
    for b in range(B):
        for k in range(K):
            tips = [min(radius, distance[b, k, finger == f].min()) for f in range(5)]
            out[b, k] = np.mean(sorted(tips)[:count])
    return out


@pytest.mark.parametrize("count", [1, 3, 5])
def test_matches_a_slow_reference(count):
    gen = torch.Generator().manual_seed(count)
    finger = torch.randint(-1, 5, (60,), generator=gen)
    finger[:5] = torch.arange(5)  # every finger present
    distance = 0.05 * torch.rand(2, 3, 60, generator=gen, dtype=torch.float64)
    got = fingertip_energy(distance, finger, count=count, radius=0.03)
    want = _reference(distance.numpy(), finger.numpy(), count, 0.03)
    assert np.allclose(got.numpy(), want)


def test_gradient_reaches_only_the_nearest_fingertips_within_radius():
    finger = torch.tensor([0, 0, 1, 1, 2, 3, 4, -1])
    # Fingertip distances: thumb 0.004 (vertex 1), index 0.010 (vertex 2), middle 0.020,
    # ring 0.040 (beyond the radius), pinky 0.001; the unlabelled vertex is nearest of all.
    d = torch.tensor([0.006, 0.004, 0.010, 0.012, 0.020, 0.040, 0.001, 0.0], dtype=torch.float64)
    d = d.view(1, 1, 8).requires_grad_(True)
    e = fingertip_energy(d, finger, count=3, radius=0.03)
    assert e.item() == pytest.approx((0.001 + 0.004 + 0.010) / 3)
    (g,) = torch.autograd.grad(e.sum(), d)
    want = torch.zeros(8, dtype=torch.float64)
    want[[1, 2, 6]] = 1 / 3  # the least vertex of each of the three nearest fingertips
    assert torch.allclose(g.view(8), want)
    # Count 5 takes the ring fingertip too, capped at the radius: no gradient there.
    e5 = fingertip_energy(d, finger, count=5, radius=0.03)
    (g5,) = torch.autograd.grad(e5.sum(), d)
    assert e5.item() == pytest.approx((0.001 + 0.004 + 0.010 + 0.020 + 0.03) / 5)
    assert g5.view(8)[5] == 0 and g5.view(8)[4] == pytest.approx(0.2)


def test_on_the_hand_against_a_kd_tree(hand):
    """The object is the thumb, index and middle distal zones of the rest hand, lifted 3 mm:
    those three fingertips are within 3 mm, the ring and pinky as far as a kd-tree says."""
    H = torch.zeros(1, 1, HAND_DIM)
    H[..., -1] = 0.4
    verts = hand.forward_vector(H.view(1, HAND_DIM)).vertices[0]
    zones = {n: hand.contact_zones[n].cpu().numpy() for n in FINGERTIP_ZONES}
    offset = torch.tensor([0.0, 0.0, 0.003])
    obj = torch.cat([verts[zones[n]] for n in FINGERTIP_ZONES[:3]]) + offset
    surface = object_surface(obj[None], max_points=None)
    weights = dataclasses.replace(EnergyWeights(), fingertips=1.0, pull_radius=0.05)
    ids = guidance_vertex_ids(hand, num_samples=64)
    terms = grasp_energy(H, hand=hand, surface=surface, plane=_plane(), weights=weights,
                         vertex_ids=ids)  # fmt: skip
    tree = cKDTree(obj.numpy())
    tips = [min(0.05, tree.query(verts[zones[n]].numpy())[0].min()) for n in FINGERTIP_ZONES]
    assert terms.fingertips.item() == pytest.approx(np.mean(sorted(tips)[:3]), abs=1e-6)
    assert max(sorted(tips)[:3]) <= 0.003 + 1e-6  # each vertex's own copy is 3 mm away
    # Off (the default weight), the term is zeros and the total is that total less w · term.
    no_tips = dataclasses.replace(weights, fingertips=0.0)
    off = grasp_energy(H, hand=hand, surface=surface, plane=_plane(), weights=no_tips,
                       vertex_ids=ids)  # fmt: skip
    assert torch.count_nonzero(off.fingertips) == 0
    assert torch.allclose(off.total, terms.total - terms.fingertips, atol=1e-7)


def test_positions_label_the_scored_subset(hand):
    ids = guidance_vertex_ids(hand, num_samples=64)
    labels = fingertip_positions(hand, ids)
    full = fingertip_positions(hand, None)
    assert torch.equal(labels, full[ids])
    assert set(labels.tolist()) == {-1, 0, 1, 2, 3, 4}  # every fingertip zone is scored


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="fingertip count"):
        fingertip_energy(torch.zeros(1, 1, 5), torch.arange(5), count=6)
    cfg = GuidanceConfig()
    cfg.weights = dataclasses.replace(cfg.weights, fingertip_count=0)
    with pytest.raises(ValueError, match="fingertip_count"):
        cfg.validate()


def _plane() -> torch.Tensor:
    return torch.tensor([[0.0, -1.0, 0.0, 1.0]])  # far below the hand: no table term
