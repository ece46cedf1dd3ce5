"""Mesh-folder loader: categories and ids, units, repair, rejection, glb scenes, skipping."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pybullet_data
import pytest
import trimesh

from s2hgrasp.objects import CATEGORIES, MeshError, load_mesh_folder, make_object
from s2hgrasp.objects.folder import load_mesh_file

DATA = Path(pybullet_data.getDataPath())


def _copy(src: str, dst: Path) -> Path:
    dst.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(DATA / src, dst)
    return dst


def _raw_extents(path: Path) -> np.ndarray:
    return trimesh.load(str(path), force="mesh", process=False).extents


def test_categories_ids_units_and_recentring(tmp_path: Path) -> None:
    root = tmp_path / "toys"
    _copy("duck.obj", root / "duck" / "duck.obj")  # texture seams: needs a vertex merge
    _copy("cube.obj", root / "mug" / "cube.obj")  # a library name keeps its library id
    _copy("sphere_smooth.obj", root / "ball" / "nested" / "sphere.obj")  # deeper: first level
    _copy("stone.obj", root / "stone.obj")  # in the root: category = the root folder's name
    (root / "duck" / "notes.txt").write_text("not a mesh")
    objs = load_mesh_folder(root, units="cm")
    by_id = {o.object_id: o for o in objs}
    assert sorted(by_id) == ["ball/sphere", "duck/duck", "mug/cube", "toys/stone"]
    n = len(CATEGORIES)
    assert by_id["mug/cube"].category_id == CATEGORIES.index("mug")
    assert by_id["ball/sphere"].category_id == n  # sorted: ball, duck, toys
    assert by_id["duck/duck"].category_id == n + 1
    assert by_id["toys/stone"].category_id == n + 2
    for obj in objs:
        mesh = obj.to_trimesh()
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0
        lo, hi = obj.vertices.min(0), obj.vertices.max(0)
        np.testing.assert_allclose(lo + hi, 0.0, atol=1e-9)
        np.testing.assert_allclose(obj.extents, _raw_extents(Path(obj.source)) * 0.01, rtol=1e-6)
    np.testing.assert_allclose(by_id["mug/cube"].to_trimesh().volume, 1e-6, rtol=1e-6)  # 1 cm³


def test_millimetre_file_scaled_and_caught_when_read_as_metres(tmp_path: Path) -> None:
    mug = make_object("mug", 1)
    mm = trimesh.Trimesh(vertices=mug.vertices * 1000.0 + 50.0, faces=mug.faces, process=False)
    path = tmp_path / "mugs" / "mug" / "scan.stl"
    path.parent.mkdir(parents=True)
    mm.export(str(path))
    (loaded,) = load_mesh_folder(tmp_path / "mugs", units="mm")
    np.testing.assert_allclose(loaded.extents, mug.extents, atol=1e-6)  # stl stores float32
    np.testing.assert_allclose(loaded.to_trimesh().volume, mug.to_trimesh().volume, rtol=1e-4)
    not_centred = load_mesh_folder(tmp_path / "mugs", units="mm", recenter=False)[0]
    np.testing.assert_allclose(not_centred.vertices.min(0), mug.vertices.min(0) + 0.05, atol=1e-6)
    with pytest.raises(MeshError, match=r"scan\.stl.*millimetres"):
        load_mesh_folder(tmp_path / "mugs", units="m")


def test_hole_filled_and_unreadable_file_named(tmp_path: Path) -> None:
    can = make_object("can", 0)
    holed = trimesh.Trimesh(vertices=can.vertices, faces=can.faces[1:], process=False)
    assert not holed.is_watertight
    root = tmp_path / "objs"
    (root / "can").mkdir(parents=True)
    holed.export(str(root / "can" / "holed.obj"))
    (root / "can" / "junk.ply").write_bytes(b"\x00\xffgarbage\x13\x37" * 50)
    with pytest.raises(MeshError, match=r"junk\.ply"):
        load_mesh_folder(root)
    with pytest.warns(UserWarning, match=r"junk\.ply"):
        objs = load_mesh_folder(root, on_error="skip")
    (fixed,) = objs
    assert fixed.object_id == "can/holed" and fixed.category_id == CATEGORIES.index("can")
    mesh = fixed.to_trimesh()
    assert mesh.is_watertight and mesh.is_winding_consistent
    np.testing.assert_allclose(mesh.volume, can.to_trimesh().volume, rtol=1e-3)


def test_pybullet_meshes_repaired_or_rejected_with_reason(tmp_path: Path) -> None:
    tip = load_mesh_file(DATA / "l_finger_tip.stl", category="finger", category_id=0)
    assert tip.to_trimesh().is_watertight  # its holes are small enough to fill
    with pytest.raises(MeshError, match=r"l_finger\.stl: not watertight after repair"):
        load_mesh_file(DATA / "l_finger.stl", category="finger", category_id=0)


def test_overlapping_parts_fused_into_one_solid(tmp_path: Path) -> None:
    # a glb scene of two overlapping unit-cm boxes, one moved by a node transform
    a = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    b = trimesh.creation.box(extents=(0.02, 0.02, 0.02))
    scene = trimesh.Scene()
    scene.add_geometry(a, node_name="a")
    scene.add_geometry(
        b, node_name="b", transform=trimesh.transformations.translation_matrix([0.01, 0, 0])
    )
    path = tmp_path / "parts" / "block.glb"
    path.parent.mkdir()
    path.write_bytes(scene.export(file_type="glb"))
    (obj,) = load_mesh_folder(tmp_path / "parts")
    mesh = obj.to_trimesh()
    assert mesh.body_count == 1 and mesh.is_watertight
    np.testing.assert_allclose(mesh.volume, 0.03 * 0.02 * 0.02, rtol=1e-6)  # union, not sum
    np.testing.assert_allclose(obj.extents, [0.03, 0.02, 0.02], atol=1e-7)
    # pybullet's teddy: 15 convex hulls, touching or overlapping, fuse into fewer solids
    teddy = load_mesh_file(DATA / "teddy2_VHACD_CHs.obj", category="toy", category_id=0, units="cm")
    raw = trimesh.load(str(DATA / "teddy2_VHACD_CHs.obj"), force="mesh")
    tm = teddy.to_trimesh()
    assert tm.is_watertight and tm.is_winding_consistent
    assert tm.body_count < 15
    assert 0 < tm.volume <= raw.volume * 1e-6 * (1 + 1e-9)  # overlaps counted once


def test_bad_folder_arguments(tmp_path: Path) -> None:
    with pytest.raises(MeshError, match="not a folder"):
        load_mesh_folder(tmp_path / "missing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(MeshError, match="no mesh files"):
        load_mesh_folder(tmp_path / "empty")
    with pytest.raises(ValueError, match="bad units"):
        load_mesh_folder(tmp_path / "empty", units="inch")
    _copy("cube.obj", tmp_path / "tiny" / "cube.obj")
    with pytest.raises(MeshError, match="too small"):
        load_mesh_folder(tmp_path / "tiny", units="mm")
