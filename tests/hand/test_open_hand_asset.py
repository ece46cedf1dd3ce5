"""The shipped open hand: MANO layout, closed mesh, proportions, skinning, shape basis, render.

Skinning is checked with ``smplx.lbs.lbs`` (via ``open_hand.skin``), independent of the
package's own hand layer. The mesh checks and measures come with the offline builder,
``tools/build_open_hand.py`` (loaded here from its file, as a script).
"""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

from s2hgrasp.hand import open_hand as oh

TOOL = Path(__file__).resolve().parents[2] / "tools" / "build_open_hand.py"


def _load_tool():
    spec = importlib.util.spec_from_file_location("build_open_hand_tool", TOOL)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # for its dataclasses
    spec.loader.exec_module(module)
    return module


bt = _load_tool()

DIGIT_JOINTS = {"thumb": (13, 14, 15), "index": (1, 2, 3), "middle": (4, 5, 6),
                "ring": (10, 11, 12), "pinky": (7, 8, 9)}  # fmt: skip


@pytest.fixture(scope="module")
def asset() -> oh.OpenHandAsset:
    return oh.OpenHandAsset.load()


def _betas(k: int, value: float) -> np.ndarray:
    b = np.zeros(oh.NUM_BETAS)
    b[k] = value
    return b


def test_mano_layout(asset):
    v = len(asset.v_template)
    assert asset.v_template.shape == (v, 3) and asset.v_template.dtype == np.float64
    assert asset.shapedirs.shape == (v, 3, 10)
    assert asset.posedirs.shape == (v, 3, 135) and not asset.posedirs.any()
    assert asset.J_regressor.shape == (16, v) and asset.J_regressor.min() >= 0
    np.testing.assert_allclose(asset.J_regressor.sum(axis=1), 1.0, atol=1e-12)
    assert asset.weights.shape == (v, 16) and asset.weights.min() >= 0
    np.testing.assert_allclose(asset.weights.sum(axis=1), 1.0, atol=1e-12)
    assert asset.kintree_table.dtype == np.int64
    assert asset.kintree_table[0].tolist() == [4294967295, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10,
                                               11, 0, 13, 14]  # fmt: skip
    assert asset.f.dtype == np.int64 and asset.f.min() == 0 and asset.f.max() == v - 1
    assert asset.tip_vertex_ids.shape == (5,) and asset.tip_vertex_ids.dtype == np.int64
    assert len(set(asset.shape_component_names.tolist())) == 10
    assert all(len(d) > 10 for d in asset.shape_component_descriptions.tolist())
    assert str(asset.hand_name) == "open"


def test_rest_mesh_closed_and_clean(asset):
    check = bt.check_mesh(vertices=asset.v_template, faces=asset.f)
    assert 700 <= check.num_vertices <= 2000
    assert check.watertight and check.winding_consistent
    assert check.volume > 0 and not check.self_intersecting
    mesh = trimesh.Trimesh(asset.v_template, asset.f, process=False)
    assert mesh.euler_number == 2  # a sphere-like closed surface, no handles
    # outward: points pushed out along the vertex normals are outside
    probe = asset.v_template + 0.002 * mesh.vertex_normals
    assert not mesh.contains(probe[::25]).any()


def test_rest_frame_and_keypoints(asset):
    joints = asset.J_regressor @ asset.v_template
    np.testing.assert_allclose(joints[0], 0.0, atol=1e-4)  # wrist at the origin
    # regressed rest joints equal the designed centres to < 1 mm
    assert np.linalg.norm(joints - oh.designed_joints(), axis=1).max() < 1e-3
    tips = asset.v_template[asset.tip_vertex_ids]  # thumb, index, middle, ring, pinky
    assert (tips[1:, 0] > 0.13).all()  # fingers along +x
    normal = np.cross(joints[1] - joints[0], joints[7] - joints[0])
    np.testing.assert_allclose(normal / np.linalg.norm(normal), [0, -1, 0], atol=0.05)
    assert tips[0, 2] < tips[1, 2] < tips[2, 2] < tips[3, 2] < tips[4, 2]  # thumb on -z
    for c, name in enumerate(oh.TIP_ORDER):
        ids = DIGIT_JOINTS[name]
        own = asset.weights[:, ids[2]] > 0.5
        u = joints[ids[2]] - joints[ids[1]]
        u /= np.linalg.norm(u)
        reach = (asset.v_template[own] - joints[ids[2]]) @ u
        assert reach.max() - (tips[c] - joints[ids[2]]) @ u < 0.002  # tip at the far end


def test_adult_proportions(asset):
    d = bt.measure_hand(vertices=asset.v_template, asset=asset)
    assert 0.17 <= d.hand_length <= 0.20
    assert 0.075 <= d.palm_width <= 0.09
    assert 0.02 <= d.palm_thickness <= 0.035


def test_one_digit_per_vertex(asset):
    w = asset.weights
    on_digit = np.stack([w[:, list(ids)].sum(axis=1) > 0 for ids in DIGIT_JOINTS.values()], 1)
    assert on_digit.sum(axis=1).max() == 1


@pytest.mark.parametrize("digit", list(DIGIT_JOINTS))
def test_bending_one_digit_moves_no_other(asset, digit):
    pose = np.zeros((16, 3))
    axes = oh.flexion_axes()
    for j in DIGIT_JOINTS[digit]:
        pose[j] = np.deg2rad(60.0) * axes[j]
    posed = oh.skin(asset=asset, betas=np.zeros(10), hand_pose=pose[1:].reshape(-1)).vertices[0]
    moved = np.linalg.norm(posed - asset.v_template, axis=1) > 1e-9
    others = [j for d, ids in DIGIT_JOINTS.items() if d != digit for j in ids]
    assert not moved[asset.weights[:, others].sum(axis=1) > 0].any()
    assert moved[asset.tip_vertex_ids[oh.TIP_ORDER.index(digit)]]
    # a positive angle about the flexion axis curls the tip toward the palm side (-y)
    tip = asset.tip_vertex_ids[oh.TIP_ORDER.index(digit)]
    assert posed[tip, 1] < asset.v_template[tip, 1] - 0.01


def test_weights_blend_across_each_joint(asset):
    joints = oh.designed_joints()
    edges = trimesh.Trimesh(asset.v_template, asset.f, process=False).edges_unique
    jump = np.abs(asset.weights[edges[:, 0]] - asset.weights[edges[:, 1]]).max(axis=1)
    share = np.stack([asset.weights[:, list(i)].sum(1) for i in DIGIT_JOINTS.values()], 1)
    same_digit = ((share[edges[:, 0]] > 0.5) & (share[edges[:, 1]] > 0.5)).any(axis=1)
    assert jump[same_digit].max() < 0.9  # no step along a digit: ramps span >= 2 edges
    assert (jump > 0.5).mean() < 0.07  # steep edges are rare (joint ramps, web crotches)
    for ids in DIGIT_JOINTS.values():
        for k, j in enumerate(ids):
            child = ids[k + 1] if k < 2 else None
            u = (joints[child] if child else joints[j] + joints[j] - joints[ids[k - 1]]) - joints[j]
            u /= np.linalg.norm(u)
            mixed = (asset.weights[:, j] > 0.15) & (asset.weights[:, j] < 0.85)
            along = (asset.v_template[mixed] - joints[j]) @ u
            assert mixed.sum() >= 4 and np.ptp(along) > 0.003  # blended over a few mm


# component -> (HandDimensions field, direction of change with +beta)
MONOTONE = {
    0: ("hand_length", 1), 1: ("palm_width", 1), 2: ("palm_length", 1),
    3: ("middle_finger_length", 1), 4: ("finger_thickness", 1), 5: ("thumb_length", 1),
    6: ("thumb_spread_deg", 1), 7: ("index_ring_ratio", 1), 8: ("pinky_length", 1),
    9: ("palm_thickness", 1),
}  # fmt: skip


@pytest.mark.parametrize("k", range(10))
def test_shape_component_plausible_and_monotone(asset, k):
    field, sign = MONOTONE[k]
    values = []
    for beta in (-3.0, -1.5, 0.0, 1.5, 3.0):
        v = asset.v_template + asset.shapedirs @ _betas(k, beta)
        values.append(getattr(bt.measure_hand(vertices=v, asset=asset), field))
        if abs(beta) == 3.0:
            check = bt.check_mesh(vertices=v, faces=asset.f)
            assert check.volume > 0 and not check.self_intersecting
            assert bt.count_inverted_faces(rest=asset.v_template, deformed=v, faces=asset.f) == 0
            # the regressor follows the shape: regressed joints match the designed ones
            designed = oh.designed_joints() + bt.joint_shape_displacements() @ _betas(k, beta)
            assert np.linalg.norm(asset.J_regressor @ v - designed, axis=1).max() < 1.5e-3
    assert np.all(sign * np.diff(values) > 0), (field, values)


def test_random_shapes_stay_valid(asset):
    rng = np.random.default_rng(0)
    for _ in range(4):
        v = asset.v_template + asset.shapedirs @ rng.uniform(-3.0, 3.0, 10)
        assert bt.check_mesh(vertices=v, faces=asset.f, self_intersection=False).volume > 0
        assert bt.count_inverted_faces(rest=asset.v_template, deformed=v, faces=asset.f) == 0


@pytest.mark.parametrize("name", ["flat", "fist", "pinch"])
def test_demo_poses(asset, name):
    rest_volume = bt.check_mesh(vertices=asset.v_template, faces=asset.f).volume
    pose = oh.demo_pose(asset=asset, name=name)
    out = oh.skin(asset=asset, betas=np.zeros(10), hand_pose=pose)
    v = out.vertices[0]
    volume = bt.check_mesh(vertices=v, faces=asset.f, self_intersection=False).volume
    assert abs(volume / rest_volume - 1.0) < 0.15
    inverted = bt.count_inverted_faces(
        rest=asset.v_template, deformed=v, faces=asset.f, vertex_rotations=out.vertex_rotations[0]
    )
    assert inverted < 0.05 * len(asset.f)
    kp = out.keypoints[0]
    if name == "pinch":
        assert np.linalg.norm(kp[16] - kp[17]) < 0.005  # thumb tip on index tip
    if name == "fist":
        rest_kp = oh.skin(asset=asset, betas=np.zeros(10), hand_pose=np.zeros(45)).keypoints[0]
        for tip in (17, 18, 19, 20):  # fingertips come back toward the wrist
            assert np.linalg.norm(kp[tip]) < 0.6 * np.linalg.norm(rest_kp[tip])


def test_rebuild_is_identical(asset):
    """The shipped asset is what the build script makes: integer and text arrays exactly, float
    arrays to rounding (BLAS and SIMD paths differ between CPUs in the last bits)."""
    pytest.importorskip("skimage")
    build = bt.build_open_hand()
    for key, value in build.asset.arrays().items():
        shipped = getattr(asset, key)
        if np.issubdtype(np.asarray(value).dtype, np.floating):
            np.testing.assert_allclose(value, shipped, rtol=1e-9, atol=1e-12, err_msg=key)
        else:
            np.testing.assert_array_equal(value, shipped, err_msg=key)


def test_render_meshes_draws_geometry(tmp_path):
    from s2hgrasp.viz.render import RenderPoints, View, render_meshes, save_png

    box = trimesh.creation.box(extents=(0.1, 0.1, 0.1))
    image = render_meshes(
        meshes=[(box.vertices, box.faces, (0.2, 0.4, 0.9, 1.0))],
        point_clouds=[RenderPoints(np.array([[0.2, 0.0, 0.0]]), (1.0, 0.0, 0.0, 1.0), 0.01)],
        view=View(direction=(0.0, 0.0, 1.0), up=(0.0, 1.0, 0.0)),
        width=120,
        height=80,
    )
    assert image.shape == (80, 120, 3) and image.dtype == np.uint8
    assert (image[0, 0] == 255).all()  # background corner
    centre = image[40, 45].astype(int)
    assert centre[2] > centre[0] + 40  # the blue box, shaded
    red = (image[..., 0] > 150) & (image[..., 1] < 90) & (image[..., 2] < 90)
    assert red[:, 70:].any() and not red[:, :40].any()  # the red dot, right of the box
    path = save_png(image=image, path=tmp_path / "x.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="nothing to draw"):
        render_meshes(meshes=[])


def test_gallery_writes_pngs(tmp_path):
    from s2hgrasp.viz.render import render_open_hand_gallery

    gallery = render_open_hand_gallery(out_dir=tmp_path, size=96)
    assert len(gallery.images) == 8 and gallery.contact_sheet.exists()
    assert all(p.stat().st_size > 500 for p in gallery.images)


def test_build_script_rejects_bad_out(tmp_path):
    result = subprocess.run(
        [sys.executable, str(TOOL), "--out", str(tmp_path / "x.txt")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0
    assert result.stderr.startswith("build_open_hand.py: error: --out must end in .npz")
