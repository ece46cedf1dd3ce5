"""Ray casting: depth against analytic answers, labels from the hit, back-projection."""

import numpy as np
import pytest
import trimesh

from s2hgrasp.geometry import MeshQuery
from s2hgrasp.scenes.cameras import CameraIntrinsics, camera_rings, look_at
from s2hgrasp.scenes.raycast import (
    LABEL_NONE,
    LABEL_OBJECT,
    LABEL_TABLE,
    SceneRaycaster,
    backproject,
    table_slab,
)

INTR = CameraIntrinsics.from_fov(width=160, height=120, hfov_deg=60.0)


def _box_on_table(size=0.1):
    box = trimesh.creation.box(extents=(size, size, size))
    verts = np.asarray(box.vertices) + [0.0, 0.0, size / 2]  # resting on z = 0
    return verts, np.asarray(box.faces)


def test_top_down_depth_matches_the_analytic_answer():
    verts, faces = _box_on_table()
    caster = SceneRaycaster(object_vertices=verts, object_faces=faces)
    E = look_at(eye=np.array([0.0, 0.0, 0.5]), target=np.zeros(3), up=np.array([0.0, 1.0, 0.0]))
    r = caster.render(intrinsics=INTR, extrinsic=E)
    obj = r.labels == LABEL_OBJECT
    tab = r.labels == LABEL_TABLE
    assert obj.sum() > 100 and tab.sum() > 100
    np.testing.assert_allclose(r.depth[obj], 0.4, atol=1e-5)  # box top at z = 0.1
    np.testing.assert_allclose(r.depth[tab], 0.5, atol=1e-5)  # table top at z = 0
    # The box top spans 0.1 m at 0.4 m: fx * 0.1 / 0.4 pixels wide.
    assert obj.any(axis=0).sum() == pytest.approx(INTR.fx * 0.25, abs=2)


def test_points_lie_on_their_labelled_surfaces():
    verts, faces = _box_on_table(0.08)
    caster = SceneRaycaster(object_vertices=verts, object_faces=faces, table_size=1.2)
    rig = camera_rings(target=np.array([0.0, 0.0, 0.04]))
    query = MeshQuery(verts, faces)
    for E in rig.extrinsics[::7]:
        r = caster.render(intrinsics=INTR, extrinsic=E)
        pts = backproject(depth=r.depth, intrinsics=INTR)
        lab = r.labels.reshape(-1)[np.isfinite(r.depth.reshape(-1))]
        world = (pts - E[:3, 3]) @ E[:3, :3]  # camera → world
        assert np.abs(world[lab == LABEL_TABLE, 2]).max() < 1e-4
        assert query.distance(world[lab == LABEL_OBJECT]).max() < 1e-4
        assert not np.isfinite(r.depth[r.labels == LABEL_NONE]).any()


def test_backproject_inverts_projection():
    depth = np.full((INTR.height, INTR.width), np.inf, dtype=np.float32)
    rng = np.random.default_rng(0)
    pix = rng.choice(depth.size, size=50, replace=False)
    depth.reshape(-1)[pix] = rng.uniform(0.3, 1.0, size=50)
    pts = backproject(depth=depth, intrinsics=INTR, pixels=pix)
    uvw = pts @ INTR.K.T
    v, u = np.divmod(pix, INTR.width)
    np.testing.assert_allclose(uvw[:, 0] / uvw[:, 2], u, atol=1e-6)
    np.testing.assert_allclose(uvw[:, 1] / uvw[:, 2], v, atol=1e-6)
    assert len(backproject(depth=depth, intrinsics=INTR)) == 50


def test_depth_noise_is_off_by_default_and_seeded_when_on():
    verts, faces = _box_on_table()
    caster = SceneRaycaster(object_vertices=verts, object_faces=faces)
    E = camera_rings(target=np.array([0.0, 0.0, 0.05])).extrinsics[0]
    clean = caster.render(intrinsics=INTR, extrinsic=E).depth
    a = caster.render(
        intrinsics=INTR, extrinsic=E, depth_noise_std=0.002, rng=np.random.default_rng(1)
    )
    b = caster.render(
        intrinsics=INTR, extrinsic=E, depth_noise_std=0.002, rng=np.random.default_rng(1)
    )
    np.testing.assert_array_equal(a.depth, b.depth)
    fin = np.isfinite(clean)
    diff = (a.depth[fin] - clean[fin]) / clean[fin] ** 2
    assert diff.std() == pytest.approx(0.002, rel=0.1)
    with pytest.raises(ValueError, match="random generator"):
        caster.render(intrinsics=INTR, extrinsic=E, depth_noise_std=0.01)


def test_table_slab_is_a_closed_box_with_top_at_zero():
    v, f = table_slab(size=1.2)
    mesh = trimesh.Trimesh(v, f)
    assert mesh.is_watertight and mesh.volume > 0
    assert v[:, 2].max() == 0.0
    np.testing.assert_allclose(mesh.bounds[:, :2], [[-0.6, -0.6], [0.6, 0.6]])
