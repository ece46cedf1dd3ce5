"""Contact geometry of grasps against a known surface (``s2hgrasp.evaluation.holding``):
analytic spheres, with the balance and the unseen-side counts known in closed form."""

from __future__ import annotations

import numpy as np
import pytest

from s2hgrasp.evaluation.holding import SurfaceSample, contact_balance, unseen_fingertips

R = 0.04


def _sphere(n: int = 4000, *, seed: int = 0) -> SurfaceSample:
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return SurfaceSample(R * d, d, hidden=d[:, 2] > 0)  # the camera sees z < 0


def _on_sphere(directions: np.ndarray, lift: float) -> np.ndarray:
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    return (R + lift) * d


def test_contacts_all_round_balance_and_contacts_on_one_side_do_not():
    s = _sphere()
    around = _on_sphere(np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]], float), 0.0005)
    assert contact_balance(around, s) < 0.05
    one_side = _on_sphere(np.array([[1, 0.05, 0], [1, -0.05, 0], [1, 0, 0.05]], float), 0.0005)
    assert contact_balance(one_side, s) > 0.95
    # Two opposite contacts and one at 90°: |(1, 0, 0)| / 3.
    three = _on_sphere(np.array([[0, 1, 0], [0, -1, 0], [1, 0, 0]], float), 0.0)
    assert contact_balance(three, s) == pytest.approx(1 / 3, abs=0.03)


def test_vertices_off_the_surface_are_not_contacts():
    s = _sphere()
    far = _on_sphere(np.array([[1, 0, 0], [-1, 0, 0]], float), 0.005)  # 5 mm above
    assert contact_balance(far, s) == 1.0  # no contact: one-sided by definition
    # One vertex inside, one touching, one hovering 5 mm: the hovering one does not count.
    mixed = np.concatenate(
        [
            _on_sphere(np.array([[0, 0, 1.0]]), -0.003),
            _on_sphere(np.array([[0, 0, -1.0]]), 0.001),
            _on_sphere(np.array([[1.0, 0, 0]]), 0.005),
        ]
    )
    assert contact_balance(mixed, s) < 0.05


def test_unseen_fingertips_counts_the_tips_near_the_hidden_side():
    s = _sphere()
    # Five fingertips of two vertices each: three near the hidden side (z > 0), one near the
    # seen side, one 5 cm away (not near).
    dirs = np.array([[0.3, 0, 1], [0, 0.3, 1], [-0.3, 0, 1], [0, 0, -1], [1, 0, 0]], dtype=float)
    lifts = [0.001, 0.002, 0.0, 0.001, 0.05]
    tips = [_on_sphere(dirs[i : i + 1].repeat(2, 0), lifts[i]) for i in range(5)]
    vertices = np.concatenate([*tips, np.zeros((3, 3))])  # and three palm vertices
    labels = np.array([0, 0, 1, 1, 2, 2, 3, 3, 4, 4, -1, -1, -1])
    assert unseen_fingertips(vertices, s, labels) == (3, 4)
    with pytest.raises(ValueError, match="hidden"):
        unseen_fingertips(vertices, SurfaceSample(s.points, s.normals), labels)


def test_surface_sample_rejects_bad_shapes():
    with pytest.raises(ValueError, match="points and normals"):
        SurfaceSample(np.zeros((4, 3)), np.zeros((4, 2)))
    with pytest.raises(ValueError, match="at least one"):
        SurfaceSample(np.zeros((0, 3)), np.zeros((0, 3)))


def test_support_from_below_needs_a_contact_where_the_surface_faces_down():
    from s2hgrasp.evaluation.holding import supports_from_below

    s = _sphere()
    up = np.array([0.0, -1.0, 0.0])  # gravity along +y (camera-style axes)
    below = _on_sphere(np.array([[1.0, 1.0, 0.0]]), 0.0005)  # 45° under the equator
    assert supports_from_below(below, s, up)
    equator = _on_sphere(np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]), 0.0005)
    assert not supports_from_below(equator, s, up)  # n·up = 0: a side, not support
    above = _on_sphere(np.array([[1.0, -1.0, 0.0]]), 0.0005)
    assert not supports_from_below(above, s, up)
    # Under the sphere but 5 mm off its surface: no contact, no support.
    assert not supports_from_below(_on_sphere(np.array([[1.0, 1.0, 0.0]]), 0.005), s, up)


def test_thumb_opposes_only_from_the_far_side():
    from s2hgrasp.evaluation.holding import thumb_opposes

    s = _sphere()
    thumb = _on_sphere(np.array([[1.0, 0.0, 0.0], [1.0, 0.05, 0.0]]), 0.0005)
    far_side = _on_sphere(np.array([[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.05]]), 0.0005)
    beside = _on_sphere(np.array([[0.0, 0.0, 1.0], [0.05, 0.0, 1.0]]), 0.0005)  # 90° away
    zone = np.array([1, 1, 0, 0])
    assert thumb_opposes(np.concatenate([thumb, far_side]), s, zone)
    assert not thumb_opposes(np.concatenate([thumb, beside]), s, zone)
    # A thumb that touches nothing opposes nothing; vertices of neither side are ignored.
    lifted = _on_sphere(np.array([[1.0, 0.0, 0.0], [1.0, 0.05, 0.0]]), 0.01)
    assert not thumb_opposes(np.concatenate([lifted, far_side]), s, zone)
    assert not thumb_opposes(np.concatenate([thumb, far_side]), s, np.array([1, 1, -1, -1]))


def test_random_directions_are_unit_isotropic_and_seeded():
    from s2hgrasp.evaluation.holding import random_directions

    d = random_directions(20000, np.random.default_rng(3))
    assert d.shape == (20000, 3)
    assert np.allclose(np.linalg.norm(d, axis=1), 1.0)
    # Uniform on the sphere: mean 0, each coordinate's second moment 1/3.
    assert np.abs(d.mean(axis=0)).max() < 0.02
    assert np.allclose((d**2).mean(axis=0), 1 / 3, atol=0.01)
    assert np.array_equal(d[:5], random_directions(5, np.random.default_rng(3)))
    assert random_directions(0, np.random.default_rng(0)).shape == (0, 3)
    with pytest.raises(ValueError, match="count"):
        random_directions(-1, np.random.default_rng(0))


def test_shift_agreement_of_a_hand_computed_case():
    from s2hgrasp.evaluation.holding import shift_agreement

    # Ranks (1, 2, 3, 4) and (1, 3, 2, 4): Spearman 1 − 6·Σd²/(n(n²−1)) = 1 − 12/60 = 0.8.
    # Kept (< 2 cm) before: yes yes no no; after: yes no yes no.
    a = shift_agreement(np.array([0.5, 1.0, 3.0, 5.0]), np.array([0.6, 2.5, 1.0, 6.0]))
    assert a.rank_correlation == pytest.approx(0.8)
    assert (a.agreement, a.held_before, a.held_after, a.still_held) == (0.5, 0.5, 0.5, 0.5)
    same = shift_agreement(np.array([0.1, 4.0, 9.0]), np.array([0.1, 4.0, 9.0]))
    assert same.rank_correlation == pytest.approx(1.0) and same.agreement == 1.0
    assert same.still_held == 1.0
    flipped = shift_agreement(np.array([1.0, 3.0]), np.array([3.0, 1.0]), held_cm=2.0)
    assert flipped.rank_correlation == pytest.approx(-1.0) and flipped.agreement == 0.0


def test_shift_agreement_undefined_cases_and_bad_input():
    from s2hgrasp.evaluation.holding import shift_agreement

    none_kept = shift_agreement(np.array([5.0, 6.0]), np.array([5.0, 5.0]))
    assert np.isnan(none_kept.rank_correlation) and np.isnan(none_kept.still_held)
    assert none_kept.agreement == 1.0 and none_kept.held_before == 0.0
    with pytest.raises(ValueError, match="one length"):
        shift_agreement(np.zeros(3), np.zeros(2))
    with pytest.raises(ValueError, match="one length"):
        shift_agreement(np.zeros(0), np.zeros(0))
    with pytest.raises(ValueError, match="finite"):
        shift_agreement(np.array([1.0, np.nan]), np.array([1.0, 2.0]))
