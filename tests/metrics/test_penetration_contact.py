"""Penetration depth, table penetration and contact against analytic placements."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from metric_shapes import box, sphere

from s2hgrasp.metrics import score_grasp
from s2hgrasp.metrics.contact import fingers_in_contact
from s2hgrasp.metrics.penetration import table_penetration_cm


def uv_sphere(radius: float, centre) -> trimesh.Trimesh:
    """A UV sphere has vertices exactly at its poles (±z), so the deepest point is known."""
    mesh = trimesh.creation.uv_sphere(radius=radius, count=(32, 32))
    mesh.apply_translation(np.asarray(centre, dtype=float))
    return mesh


def test_sphere_pushed_into_box_has_the_overlap_depth():
    obj = box((0.1, 0.1, 0.1))  # top face at z = 0.05
    hand = uv_sphere(0.03, centre=(0.0, 0.0, 0.05 + 0.03 - 0.012))  # pole 1.2 cm deep
    m = score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj)
    assert m.penetration_depth_cm == pytest.approx(1.2, abs=1e-4)
    assert m.contact is True


def test_far_body_has_no_contact_and_no_penetration():
    obj = box((0.1, 0.1, 0.1))
    hand = sphere(0.03, centre=(0.3, 0.0, 0.0))
    m = score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj)
    assert m.contact is False
    assert m.penetration_depth_cm == 0.0
    assert m.penetration_volume_cm3 == 0.0
    assert m.intersection_volume_cm3 == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("gap", "expected"), [(0.004, True), (0.006, False), (-0.002, True)])
def test_contact_threshold_is_five_millimetres(gap, expected):
    obj = box((0.1, 0.1, 0.1))
    hand = box((0.02, 0.02, 0.02), centre=(0.05 + 0.01 + gap, 0.0, 0.0))
    m = score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, metrics="contact")
    assert m.contact is expected
    assert m.penetration_depth_cm is None  # not requested


def test_fingers_in_contact_counts_labelled_fingers():
    sd = np.array([0.001, 0.02, -0.003, 0.02, 0.004, 0.0049, 0.03, 0.001])
    labels = np.array([0, 0, 1, 2, 2, 3, 4, -1])  # fingers 0, 1, 2, 3 touch; palm ignored
    assert fingers_in_contact(signed_distance=sd, vertex_finger=labels) == 4
    obj = box((0.1, 0.1, 0.1))
    hand = box((0.02, 0.02, 0.02), centre=(0.062, 0.0, 0.0))  # 2 mm gap: all in contact
    labels = np.full(len(hand.vertices), -1)
    labels[hand.vertices[:, 0] < 0.06] = 3  # only the near face carries finger 3
    m = score_grasp(
        hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, vertex_finger=labels
    )
    assert m.fingers_in_contact == 1
    with pytest.raises(ValueError, match="vertex_finger"):
        score_grasp(
            hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, vertex_finger=labels[:3]
        )


def test_table_penetration_of_a_box_one_centimetre_below():
    hand = box((0.04, 0.04, 0.04), centre=(0.0, 0.0, 0.02 - 0.01))  # bottom at z = -1 cm
    assert table_penetration_cm(points=hand.vertices, plane=[0, 0, 1, 0]) == pytest.approx(1.0)
    # the plane's scale does not matter, and a tilted plane measures along its normal
    assert table_penetration_cm(points=hand.vertices, plane=[0, 0, 3, 0]) == pytest.approx(1.0)
    assert table_penetration_cm(points=hand.vertices, plane=[1, 0, 0, 0.01]) == pytest.approx(1.0)
    assert table_penetration_cm(points=hand.vertices, plane=[0, 0, 1, 0.05]) == 0.0
    m = score_grasp(
        hand_vertices=hand.vertices,
        hand_faces=hand.faces,
        obj=box((0.1, 0.1, 0.1), centre=(0.3, 0, 0)),
        plane=[0, 0, 1, 0],
        metrics="table_penetration",
    )
    assert m.table_penetration_cm == pytest.approx(1.0)
    with pytest.raises(ValueError, match="normal"):
        table_penetration_cm(points=hand.vertices, plane=[0, 0, 0, 1])
