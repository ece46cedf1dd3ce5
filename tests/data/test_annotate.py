"""Annotation: table-contact rejection and the closest-grasp choice, on known answers."""

import numpy as np
import pytest
import torch
from data_fixtures import box_object, place_hands
from scipy.spatial.transform import Rotation

from s2hgrasp.data.annotate import choose_grasp, grasp_closeness, hand_vertices
from s2hgrasp.geometry import MeshQuery


def _pose_on_table(obj, rotation):
    """Translation that puts ``obj`` rotated by ``rotation`` with its lowest vertex at z = 0."""
    z = (obj.vertices @ rotation.T)[:, 2].min()
    return np.array([0.0, 0.0, -z])


def test_choice_on_fabricated_point_sets():
    # Three "hands" of 4 points each, object frame = world frame (identity pose, no lift).
    base = np.array([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0], [0.0, 0.01, 0.0], [0.0, 0.0, 0.01]])
    heights = [0.02, 0.003, 0.006]  # lowest vertex height of each hand
    verts = np.stack([base + [0, 0, h] for h in heights])
    closeness = np.array([0.010, 0.001, 0.004])  # hand 1 is closest but touches the table
    c = choose_grasp(
        vertices=verts,
        closeness=closeness,
        rotation=np.eye(3),
        translation=np.zeros(3),
        table_clearance=0.005,
    )
    np.testing.assert_allclose(c.table_gap, heights)
    np.testing.assert_array_equal(c.touches_table, [False, True, False])
    assert c.index == 2 and c.valid
    # All touching -> no annotation.
    c = choose_grasp(
        vertices=verts,
        closeness=closeness,
        rotation=np.eye(3),
        translation=np.zeros(3),
        table_clearance=0.05,
    )
    assert c.index == -1 and not c.valid
    # Ties go to the lower index.
    c = choose_grasp(
        vertices=verts,
        closeness=np.array([0.004, 0.0, 0.004]),
        rotation=np.eye(3),
        translation=np.zeros(3),
        table_clearance=0.005,
    )
    assert c.index == 0


def test_table_gap_uses_the_rotated_pose():
    rng = np.random.default_rng(0)
    verts = rng.uniform(-0.05, 0.05, size=(5, 30, 3))
    R = Rotation.random(random_state=1).as_matrix()
    t = np.array([0.1, -0.2, 0.07])
    c = choose_grasp(
        vertices=verts, closeness=np.zeros(5), rotation=R, translation=t, table_clearance=0.0
    )
    slow = np.array([min((R @ v + t)[2] for v in hand) for hand in verts])
    np.testing.assert_allclose(c.table_gap, slow, atol=1e-12)


def test_closeness_is_the_mean_contact_distance():
    obj = box_object(extents=(0.1, 0.1, 0.1))
    query = MeshQuery(obj.vertices, obj.faces)
    # Points straight out from face centres at known distances; id 3 is not a contact vertex.
    hands = np.array(
        [
            [[0.06, 0, 0], [0, 0.07, 0], [0, 0, 0.05], [0.3, 0, 0]],
            [[0.0, 0, 0], [0, 0.052, 0], [0, 0, 0.051], [0.3, 0, 0]],  # first point 5 cm inside
        ]
    )
    close = grasp_closeness(vertices=hands, contact_ids=np.array([0, 1, 2]), query=query)
    np.testing.assert_allclose(
        close, [(0.01 + 0.02 + 0.0) / 3, (0.05 + 0.002 + 0.001) / 3], atol=1e-6
    )
    with pytest.raises(ValueError, match="contact vertex"):
        grasp_closeness(vertices=hands, contact_ids=np.array([], dtype=int), query=query)


def test_real_hands_around_a_standing_box(hand):
    """Hands at known standoffs; the closest one lies under the box and must be rejected."""
    obj = box_object(extents=(0.16, 0.16, 0.16))  # equal faces: closeness ~ standoff
    # The box stands upright, turned 90° about the vertical; side hands lie horizontally.
    R = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    t = _pose_on_table(obj, R)
    sides = np.array([[0, 1, 0], [0, 1, 0], [0, 1, 0], [-1, 0, 0], [0, 0, -1]], dtype=float)
    standoffs = np.array([0.012, 0.003, 0.007, 0.040, 0.001])  # hand 4 is under the box
    H, verts = place_hands(hand=hand, extents=obj.extents, sides=sides, standoffs=standoffs)
    np.testing.assert_allclose(verts, hand_vertices(hand=hand, params=H), atol=1e-6)
    query = MeshQuery(obj.vertices, obj.faces)
    close = grasp_closeness(
        vertices=verts, contact_ids=hand.contact_vertex_ids.numpy(), query=query
    )
    assert np.argmin(close) == 4  # the one under the box is the closest of all...
    assert close[1] < close[2] < close[0] < close[3]  # closeness follows the standoff
    c = choose_grasp(
        vertices=verts, closeness=close, rotation=R, translation=t, table_clearance=0.005
    )
    assert c.touches_table[4] and not c.touches_table[3]  # ...but it touches the table
    assert c.index == 1
    world_min = (verts[4] @ R.T + t)[:, 2].min()
    assert world_min < 0.0  # it actually lies below the table top
    torch.testing.assert_close(torch.as_tensor(c.table_gap[4]), torch.as_tensor(world_min))
