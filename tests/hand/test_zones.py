"""Contact zones: palmar vertices of each phalanx and the palm, from the model itself."""

from __future__ import annotations

import numpy as np
from hand_fixtures import check_zones

from s2hgrasp.hand.zones import vertex_normals


def test_zones_of_the_synthetic_hand(synthetic_hand):
    check_zones(synthetic_hand)
    # Palm vertices lie between the wrist and the MCP row along the fingers (+x here).
    palm_x = synthetic_hand.v_template[synthetic_hand.contact_zones["palm"], 0]
    assert palm_x.min() >= -1e-9 and palm_x.max() <= synthetic_hand.joint_template[4, 0] + 1e-9


def test_vertex_normals_point_outward_on_a_sphere():
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    normals = vertex_normals(vertices=sphere.vertices, faces=sphere.faces)
    radial = sphere.vertices / np.linalg.norm(sphere.vertices, axis=1, keepdims=True)
    assert np.all(np.sum(normals * radial, axis=1) > 0.99)
    flipped = vertex_normals(vertices=sphere.vertices, faces=sphere.faces[:, ::-1])
    np.testing.assert_allclose(flipped, normals, atol=1e-12)
