"""Grasp synthesis: energy descent, parameter consistency, initialization, determinism, filter."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from s2hgrasp.grasps.filter import FilterConfig, rejection_reason, vertex_finger_labels
from s2hgrasp.grasps.init import hand_frame, initial_grasps
from s2hgrasp.grasps.synthesize import object_field_from_mesh
from s2hgrasp.hand.lbs import axis_angle_to_matrix
from s2hgrasp.metrics import GraspMetrics
from s2hgrasp.objects import make_object


@pytest.fixture(scope="module")
def apple():
    return make_object("apple", 0)


@pytest.fixture(scope="module")
def apple_field(apple, fast_cfg):
    return object_field_from_mesh(
        vertices=apple.vertices,
        faces=apple.faces,
        resolution=fast_cfg.sdf_resolution,
        padding=fast_cfg.sdf_padding,
        surface_samples=fast_cfg.surface_samples,
        seed=0,
    )


def test_optimization_lowers_the_energy(synth, apple_field):
    result = synth.optimize(field=apple_field, generator=torch.Generator().manual_seed(0))
    h = result.history
    assert h[-1] < 0.7 * h[0]
    assert result.hand.shape == (synth.cfg.batch_size, 61)
    # Clamped to the anatomical limits.
    assert bool(synth.hand.joint_limits.contains(result.hand[:, 10:55], tolerance=1e-4).all())


def test_final_vector_reproduces_the_optimized_hand(synth, apple_field):
    """The (R, T) conversion at the end must match the hand the energy saw."""
    g = torch.Generator().manual_seed(5)
    result = synth.optimize(field=apple_field, generator=g, batch_size=3)
    H = result.hand
    verts = synth.hand.forward_vector(H).vertices
    rotation = axis_angle_to_matrix(H[:, 55:58])
    mine, _ = synth._pose_world(
        betas=H[:, :10], hand_pose=H[:, 10:55], rotation=rotation, transl=H[:, 58:61]
    )
    assert torch.allclose(verts, mine, atol=1e-5)


def test_same_seed_same_grasps_other_seed_differs(synth, apple_field):
    a = synth.optimize(field=apple_field, generator=torch.Generator().manual_seed(11))
    b = synth.optimize(field=apple_field, generator=torch.Generator().manual_seed(11))
    c = synth.optimize(field=apple_field, generator=torch.Generator().manual_seed(12))
    assert torch.equal(a.hand, b.hand)
    assert not torch.allclose(a.hand, c.hand)


def test_initialization_faces_the_palm_to_the_surface(hand, synth, apple_field):
    g = torch.Generator().manual_seed(3)
    init = initial_grasps(
        batch_size=32,
        frame=synth.frame,
        limits=hand.joint_limits,
        wrist=hand.rest_joints(torch.zeros(1, 10))[0, 0],
        surface_points=apple_field.surface_points,
        generator=g,
        zone_names=synth.zone_names,
        gap_range=(0.01, 0.02),
        table_min_up=0.0,
    )
    # Palm normal of the placed hand is −approach; everything is above the "table" cap.
    normal_world = init.rotation @ synth.frame.palm_normal
    assert torch.allclose(normal_world, -init.approach, atol=1e-5)
    assert bool((init.approach[:, 2] >= 0).all())
    # The palm centre lands 1-2 cm outside the object, along the approach direction.
    j0 = hand.rest_joints(torch.zeros(1, 10))[0, 0]
    palm = (init.rotation @ (synth.frame.palm_centre - j0)) + j0 + init.transl
    sdf = apple_field.sdf(palm[None])[0]
    assert bool(((sdf > 0.007) & (sdf < 0.023)).all())
    # Both start kinds occur and their pose priors differ.
    assert 0 < int(init.precision.sum()) < 32
    # Rotations are proper.
    det = torch.linalg.det(init.rotation)
    assert torch.allclose(det, torch.ones(32), atol=1e-5)


def test_hand_frame_matches_the_open_hand_convention(hand):
    out = hand(
        betas=torch.zeros(1, 10),
        hand_pose=torch.zeros(1, 45),
        global_orient=torch.zeros(1, 3),
        transl=torch.zeros(1, 3),
    )
    frame = hand_frame(joints=out.joints[0], palm_centre=torch.zeros(3))
    # docs/interfaces.md: fingers +x, palm normal −y.
    assert frame.palm_normal[1] < -0.95
    assert frame.finger_dir[0] > 0.95


def test_vertex_finger_labels_from_weights():
    w = np.zeros((5, 16))
    w[0, 0] = 1  # wrist -> palm
    w[1, 2] = 1  # index_2 -> index (1)
    w[2, 14] = 1  # thumb_2 -> thumb (0)
    w[3, 8] = 1  # pinky_2 -> pinky (4)
    w[4, 11] = 0.6  # ring_2 -> ring (3)
    w[4, 1] = 0.4
    assert vertex_finger_labels(skinning_weights=w).tolist() == [-1, 1, 0, 4, 3]
    with pytest.raises(ValueError, match="shape"):
        vertex_finger_labels(skinning_weights=np.zeros((5, 15)))


def _metrics(**kw) -> GraspMetrics:
    base = dict(
        penetration_depth_cm=0.1,
        penetration_volume_cm3=1.0,
        intersection_volume_cm3=None,
        displacement_cm=1.0,
        contact=True,
        table_penetration_cm=0.0,
        fingers_in_contact=3,
    )
    base.update(kw)
    return GraspMetrics(**base)


def test_filter_thresholds_are_strict_and_configurable():
    cfg = FilterConfig()
    ok = _metrics()
    assert rejection_reason(metrics=ok, cfg=cfg, has_table=True) is None
    assert (
        rejection_reason(metrics=_metrics(contact=False), cfg=cfg, has_table=False) == "no contact"
    )
    assert rejection_reason(metrics=_metrics(displacement_cm=3.0), cfg=cfg, has_table=False)
    assert (
        rejection_reason(metrics=_metrics(displacement_cm=2.99), cfg=cfg, has_table=False) is None
    )
    assert rejection_reason(metrics=_metrics(penetration_volume_cm3=4.0), cfg=cfg, has_table=False)
    below = _metrics(table_penetration_cm=0.01)
    assert rejection_reason(metrics=below, cfg=cfg, has_table=True) == "below table"
    assert rejection_reason(metrics=below, cfg=cfg, has_table=False) is None
    loose = dataclasses.replace(cfg, max_displacement_cm=5.0)
    assert (
        rejection_reason(metrics=_metrics(displacement_cm=4.0), cfg=loose, has_table=False) is None
    )


def test_kept_grasps_satisfy_the_thresholds(synth, scorer, hand):
    """End to end on one object: every kept grasp re-scores within the thresholds."""
    from s2hgrasp.metrics import score_grasp

    obj = make_object("can", 0)
    result = synth.synthesize_object(obj=obj, per_object=2, scorer=scorer)
    g = result.grasps
    assert result.attempted == synth.cfg.batch_size * synth.cfg.rounds or len(g) == 2
    assert len(g) >= 1, result.rejected
    cfg = synth.cfg.filter
    assert bool(g.contact.all())
    assert bool((g.displacement_cm < cfg.max_displacement_cm).all())
    assert bool((g.penetration_volume_cm3 < cfg.max_penetration_volume_cm3).all())
    # Independent re-score of the stored vector through the hand layer.
    verts = hand.forward_vector(torch.as_tensor(g.hand[:1])).vertices[0].double().numpy()
    m = score_grasp(
        hand_vertices=verts,
        hand_faces=hand.faces.numpy(),
        obj=obj,
        metrics=("penetration_volume", "contact"),
    )
    assert m.contact and m.penetration_volume_cm3 == pytest.approx(g.penetration_volume_cm3[0])


def test_table_plane_under_the_object_and_table_energy(synth, apple, apple_field):
    from s2hgrasp.grasps.synthesize import table_plane

    assert table_plane(vertices=apple.vertices, mode="none") is None
    plane = table_plane(vertices=apple.vertices, mode="bottom")
    heights = apple.vertices @ plane[:3] + plane[3]
    assert heights.min() == pytest.approx(0.0, abs=1e-12) and heights.max() > 0.03
    with pytest.raises(ValueError, match="table mode"):
        table_plane(vertices=apple.vertices, mode="floor")
    # With a table, the optimized hands keep (almost) every vertex above it.
    plane_t = torch.as_tensor(plane, dtype=torch.float32)
    result = synth.optimize(
        field=apple_field, generator=torch.Generator().manual_seed(2), plane=plane_t
    )
    verts = synth.hand.forward_vector(result.hand).vertices
    below = torch.relu(-(verts @ plane_t[:3] + plane_t[3])).amax(dim=1)
    assert float(below.median()) < 0.005
