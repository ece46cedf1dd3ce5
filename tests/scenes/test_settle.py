"""Drop-and-settle: resting poses are physical, on the table, and reproducible."""

import numpy as np
import pytest
import trimesh

from s2hgrasp.scenes.settle import SettleSettings, settle_object


def _world(mesh, pose):
    return np.asarray(mesh.vertices) @ pose.rotation.T + pose.translation


def test_box_rests_on_its_largest_face_touching_the_table():
    box = trimesh.creation.box(extents=(0.2, 0.1, 0.04))
    for seed in range(3):
        pose = settle_object(
            vertices=box.vertices, faces=box.faces, rng=np.random.default_rng(seed)
        )
        w = _world(box, pose)
        assert pose.settled
        assert w[:, 2].min() == pytest.approx(0.0, abs=1e-12)
        assert w[:, 2].max() == pytest.approx(0.04, abs=2e-3)  # flat on the 0.2 x 0.1 face
        centre = 0.5 * (w.min(axis=0) + w.max(axis=0))
        np.testing.assert_allclose(centre[:2], 0.0, atol=1e-12)
        np.testing.assert_allclose(pose.rotation @ pose.rotation.T, np.eye(3), atol=1e-9)


def test_settling_is_deterministic_and_depends_on_the_seed():
    cyl = trimesh.creation.cylinder(radius=0.03, height=0.12)
    a = settle_object(vertices=cyl.vertices, faces=cyl.faces, rng=np.random.default_rng(5))
    b = settle_object(vertices=cyl.vertices, faces=cyl.faces, rng=np.random.default_rng(5))
    c = settle_object(vertices=cyl.vertices, faces=cyl.faces, rng=np.random.default_rng(6))
    np.testing.assert_array_equal(a.matrix, b.matrix)
    assert not np.allclose(a.initial_rotation, c.initial_rotation)
    # A cylinder rests upright (top at 0.12) or on its side (top at 0.06).
    top = _world(cyl, a)[:, 2].max()
    assert min(abs(top - 0.12), abs(top - 0.06)) < 3e-3


def test_step_limit_reports_unsettled():
    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    pose = settle_object(
        vertices=box.vertices,
        faces=box.faces,
        rng=np.random.default_rng(0),
        settings=SettleSettings(max_steps=5),
    )
    assert not pose.settled and pose.steps == 5
