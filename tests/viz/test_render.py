"""render_meshes from arrays against the OBJ-file path it replaced; mesh pieces; normals."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from s2hgrasp.viz import render
from s2hgrasp.viz.render import RenderMesh, RenderPoints, View, render_meshes


def _write_obj(path, vertices, faces):
    """The former path: an OBJ file with per-vertex normals, for pybullet's OBJ loader."""
    normals = render._vertex_normals(vertices, faces)
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"vn {x:.5f} {y:.5f} {z:.5f}" for x, y, z in normals]
    lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in faces + 1]
    path.write_text("\n".join(lines) + "\n")


def _scene():
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.05)
    box = trimesh.creation.box(extents=(0.2, 0.2, 0.01))
    box.apply_translation((0, 0, -0.06))
    rng = np.random.default_rng(0)
    cloud = rng.normal(size=(300, 3)) * 0.02 + (0.06, 0.0, 0.0)
    return (
        [
            RenderMesh(np.asarray(sphere.vertices), np.asarray(sphere.faces), (0.9, 0.7, 0.6, 1)),
            RenderMesh(np.asarray(box.vertices), np.asarray(box.faces), (0.5, 0.5, 0.5, 1)),
        ],
        [RenderPoints(cloud, (0.8, 0.3, 0.1, 1.0), 0.003)],
    )


def test_arrays_render_like_obj_files(tmp_path, monkeypatch):
    """Swap pybullet's shape creation for the OBJ-file path: the same picture."""
    meshes, clouds = _scene()
    view = View(direction=(0.3, -1.0, -0.5), up=(0, 0, 1))
    ours = render_meshes(meshes=meshes, point_clouds=clouds, view=view, width=160, height=120)

    from pybullet_utils import bullet_client

    original = bullet_client.BulletClient.__getattr__
    count = iter(range(1000))

    def via_obj(self, name):
        fn = original(self, name)
        if name != "createVisualShape":
            return fn

        def create(shape_type, *, vertices, normals, indices, rgbaColor, meshScale):
            del normals, meshScale  # the OBJ path recomputes normals from the faces
            v = np.asarray(vertices, dtype=np.float64)
            f = np.asarray(indices, dtype=np.int64).reshape(-1, 3)
            obj = tmp_path / f"m{next(count)}.obj"
            _write_obj(obj, v, f)
            return fn(shape_type, fileName=str(obj), rgbaColor=rgbaColor)

        return create

    monkeypatch.setattr(bullet_client.BulletClient, "__getattr__", via_obj)
    ref = render_meshes(meshes=meshes, point_clouds=clouds, view=view, width=160, height=120)
    assert next(count) == 3  # 2 meshes + 1 cloud went through OBJ files
    assert (ours != 255).any(axis=-1).mean() > 0.05  # something was drawn
    diff = np.abs(ours.astype(int) - ref.astype(int))
    assert diff.max() <= 3


def test_pieces_render_like_one_mesh(monkeypatch):
    meshes, _ = _scene()
    view = View(direction=(0.3, -1.0, -0.5), up=(0, 0, 1))
    whole = render_meshes(meshes=meshes[:1], view=view, width=120, height=90)
    monkeypatch.setattr(render, "_MAX_SHAPE_VERTICES", 200)
    pieces = list(render._mesh_pieces(meshes[0].vertices, meshes[0].faces, 200))
    assert len(pieces) > 3 and all(len(v) <= 200 for v, _ in pieces)
    assert sum(len(f) for _, f in pieces) == len(meshes[0].faces)
    for v, f in pieces:  # every piece's faces are the original triangles
        assert f.min() >= 0 and f.max() < len(v)
    split = render_meshes(meshes=meshes[:1], view=view, width=120, height=90)
    np.testing.assert_array_equal(split, whole)


def test_vertex_normals_match_add_at_reference():
    sphere = trimesh.creation.icosphere(subdivisions=2)
    v, f = np.asarray(sphere.vertices), np.asarray(sphere.faces)
    a, b, c = (v[f[:, i]] for i in range(3))
    fn = np.cross(b - a, c - a)
    ref = np.zeros_like(v)
    for i in range(3):
        np.add.at(ref, f[:, i], fn)
    ref /= np.linalg.norm(ref, axis=1, keepdims=True)
    np.testing.assert_allclose(render._vertex_normals(v, f), ref, atol=1e-12)
    np.testing.assert_allclose(np.abs((ref * v).sum(1)), 1.0, atol=0.02)  # sphere: radial
    with pytest.raises(ValueError, match="nothing to draw"):
        render_meshes(meshes=[])
