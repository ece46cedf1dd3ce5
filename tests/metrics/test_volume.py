"""Penetration volume: exact boolean intersection and the GraspTTA voxel count."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from metric_shapes import box, sphere

from s2hgrasp.geometry import MeshQuery
from s2hgrasp.metrics import score_grasp
from s2hgrasp.metrics.volume import (
    GRASPTTA_PITCH_M,
    intersection_volume_cm3,
    object_voxel_points,
    to_manifold,
    voxel_penetration_volume_cm3,
)


def lens_volume(r1: float, r2: float, d: float) -> float:
    """Volume of the intersection of two spheres whose centres are d apart."""
    return (
        np.pi
        * (r1 + r2 - d) ** 2
        * (d**2 + 2 * d * r2 - 3 * r2**2 + 2 * d * r1 + 6 * r2 * r1 - 3 * r1**2)
        / (12 * d)
    )


def test_overlapping_boxes_exact_volume():
    obj = box((0.1, 0.1, 0.1))
    hand = box((0.04, 0.04, 0.04), centre=(0.05, 0.01, -0.06))  # overlap 2 x 4 x 1 cm
    got = intersection_volume_cm3(
        hand=to_manifold(vertices=hand.vertices, faces=hand.faces),
        obj=to_manifold(vertices=obj.vertices, faces=obj.faces),
    )
    assert got == pytest.approx(2 * 4 * 1, rel=1e-9)


def test_overlapping_spheres_lens_volume():
    r1, r2, d = 0.04, 0.03, 0.05
    obj, hand = sphere(r1, subdivisions=5), sphere(r2, centre=(d, 0, 0), subdivisions=5)
    m = score_grasp(
        hand_vertices=hand.vertices,
        hand_faces=hand.faces,
        obj=obj,
        metrics=("intersection_volume",),
    )
    assert m.intersection_volume_cm3 == pytest.approx(lens_volume(r1, r2, d) * 1e6, rel=0.01)


def test_voxel_count_equals_brute_force_trimesh_contains():
    obj = box((0.1, 0.08, 0.06))
    hand = sphere(0.03, centre=(0.06, 0.01, 0.0))
    points = object_voxel_points(vertices=obj.vertices, faces=obj.faces)
    expected = hand.contains(points).sum() * GRASPTTA_PITCH_M**3 * 1e6
    got = score_grasp(
        hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, metrics="penetration_volume"
    ).penetration_volume_cm3
    assert expected > 0
    assert got == pytest.approx(expected, abs=1e-12)


def test_voxels_are_a_surface_shell_that_undercounts_deep_penetration():
    obj = box((0.1, 0.1, 0.1))
    points = object_voxel_points(vertices=obj.vertices, faces=obj.faces)
    # every voxel centre lies within half a voxel diagonal of the surface
    dist = MeshQuery(obj.vertices, obj.faces).distance(points)
    assert dist.max() <= GRASPTTA_PITCH_M * np.sqrt(3) / 2 + 1e-9
    # a hand part buried deep inside: exact volume is its whole volume, the voxel count 0
    hand = box((0.02, 0.02, 0.02))
    m = score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj)
    assert m.intersection_volume_cm3 == pytest.approx(8.0, rel=1e-9)
    assert m.penetration_volume_cm3 == 0.0


def test_enclosing_hand_counts_every_shell_voxel():
    obj = trimesh.creation.cylinder(radius=0.02, height=0.05, sections=32)
    hand = box((0.08, 0.08, 0.08))
    points = object_voxel_points(vertices=obj.vertices, faces=obj.faces)
    got = voxel_penetration_volume_cm3(
        voxel_points=points, hand_query=MeshQuery(hand.vertices, hand.faces)
    )
    assert got == pytest.approx(len(points) * GRASPTTA_PITCH_M**3 * 1e6)


def test_open_mesh_is_rejected_for_boolean_ops():
    plane = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    with pytest.raises(ValueError, match="manifold"):
        to_manifold(vertices=plane.vertices, faces=plane.faces[:-2])


def test_to_manifold_accepts_read_only_object_arrays():
    """ObjectMesh holds read-only arrays; the exact volume must still work on them."""
    from s2hgrasp.metrics.volume import to_manifold
    from s2hgrasp.objects import make_object

    obj = make_object("box", seed=0)
    assert not obj.vertices.flags.writeable
    solid = to_manifold(vertices=obj.vertices, faces=obj.faces)
    assert abs(solid.volume() - obj.to_trimesh().volume) < 1e-9
