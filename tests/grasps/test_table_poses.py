"""Table-aware grasp synthesis for the builder's resting poses (s2hgrasp.grasps.table_poses)."""

from __future__ import annotations

import dataclasses
import runpy
from pathlib import Path

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from s2hgrasp.data.builder import build_scene
from s2hgrasp.data.config import BuildConfig, SettleConfig
from s2hgrasp.grasps.io import GraspSet, grasp_path, load_grasps, save_grasps
from s2hgrasp.grasps.pipeline import run_synthesis
from s2hgrasp.grasps.synthesize import GraspSynthesizer, object_field_from_mesh, up_frame
from s2hgrasp.grasps.table_poses import (
    SETTINGS_NAME,
    TablePoseSettings,
    default_per_pose,
    load_pose_index,
    object_table_poses,
    save_table_grasps,
    synthesize_table_grasps,
    table_plane_in_object_frame,
)
from s2hgrasp.hand.lbs import axis_angle_to_matrix
from s2hgrasp.hand.params import transform_hand_params
from s2hgrasp.objects import make_object

ROOT = Path(__file__).resolve().parents[2]
CLEARANCE = 0.005  # the dataset's rule (BuildConfig.table_clearance)


def test_table_plane_in_object_frame_analytic():
    # 90° about x maps object +y to world +z: the table z = 0 is the object plane y = −t_z.
    rot = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    plane = table_plane_in_object_frame(rotation=rot, translation=np.array([0.1, 0.2, 0.03]))
    np.testing.assert_allclose(plane, [0.0, 1.0, 0.0, 0.03])
    # Any pose: the plane gives each object point its world height (minus the plane height).
    rng = np.random.default_rng(0)
    rot = Rotation.random(random_state=rng).as_matrix()
    trans = rng.normal(size=3)
    pts = rng.normal(size=(50, 3))
    plane = table_plane_in_object_frame(rotation=rot, translation=trans, height=0.005)
    world_z = (pts @ rot.T + trans)[:, 2]
    np.testing.assert_allclose(pts @ plane[:3] + plane[3], world_z - 0.005, atol=1e-12)
    assert np.linalg.norm(plane[:3]) == pytest.approx(1.0)
    with pytest.raises(ValueError, match="orthonormal"):
        table_plane_in_object_frame(rotation=2 * rot, translation=trans)


def test_up_frame_is_a_rotation_taking_the_normal_to_z():
    assert np.array_equal(up_frame(normal=np.array([0.0, 0.0, 1.0])), np.eye(3))
    for n in ([0.0, 0.0, -1.0], [1.0, 0.0, 0.0], [0.3, -0.2, 0.9], [0.0, 2.0, 0.0]):
        u = up_frame(normal=np.array(n))
        np.testing.assert_allclose(u @ u.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(u) == pytest.approx(1.0)
        np.testing.assert_allclose(u @ (np.array(n) / np.linalg.norm(n)), [0, 0, 1], atol=1e-12)


def test_starts_for_a_tilted_table_are_the_upright_starts_moved_rigidly(hand, fast_cfg):
    """Starts under a table with normal n equal those of the object turned so that n = +z."""
    cfg = dataclasses.replace(fast_cfg, iterations=0, table_min_up=0.3, beta_range=0.5)
    synth = GraspSynthesizer(hand=hand, cfg=cfg, hand_model="open")
    apple = make_object("apple", 0)
    field = object_field_from_mesh(
        vertices=apple.vertices,
        faces=apple.faces,
        resolution=16,
        padding=0.03,
        surface_samples=256,
        seed=0,
    )
    normal = np.array([0.6, -0.3, 0.74])
    normal /= np.linalg.norm(normal)
    up = torch.as_tensor(up_frame(normal=normal), dtype=torch.float32)
    tilted = synth.optimize(
        field=field,
        generator=torch.Generator().manual_seed(4),
        plane=torch.tensor([*normal, 0.1], dtype=torch.float32),
    )
    turned = dataclasses.replace(
        field,
        surface_points=field.surface_points @ up.T,
        surface_normals=field.surface_normals @ up.T,
    )
    upright = synth.optimize(
        field=turned,
        generator=torch.Generator().manual_seed(4),
        plane=torch.tensor([0.0, 0.0, 1.0, 0.1]),
    )
    moved = transform_hand_params(
        tilted.hand, rotation=up[None], translation=torch.zeros(1, 3), hand=hand
    )
    a = hand.forward_vector(moved).vertices
    b = hand.forward_vector(upright.hand).vertices
    assert float((a - b).norm(dim=-1).max()) < 1e-4
    # The approach cap holds about the table normal: palms face down to at least min_up.
    palm = axis_angle_to_matrix(tilted.hand[:, 55:58]) @ synth.frame.palm_normal
    assert float((-palm @ torch.as_tensor(normal, dtype=torch.float32)).min()) > 0.3 - 1e-5


def test_poses_are_the_builders_resting_poses():
    obj = make_object("phone", 0)
    build = BuildConfig(seed=3, settle=SettleConfig(poses=2))
    settings = TablePoseSettings.from_build(build=build, per_pose=1)
    poses = object_table_poses(obj=obj, settings=settings)
    assert [p.pose_index for p in poses] == [0, 1]
    for p in poses:
        # build_scene stops right after settling when the object has no grasps.
        unit = build_scene(
            obj=obj,
            object_index=0,
            pose_id=p.pose_index,
            config=build,
            inputs="missing_grasp_file",
            hand=None,
        )
        np.testing.assert_array_equal(unit.world_pose[:3, :3], p.rotation)
        np.testing.assert_array_equal(unit.world_pose[:3, 3], p.translation)
        # The object rests on the table: its lowest point has height 0 above the plane.
        heights = obj.vertices @ p.plane[:3] + p.plane[3]
        assert heights.min() == pytest.approx(0.0, abs=1e-9)


def test_lying_banana_gets_grasps_clear_of_the_table(hand, fast_cfg):
    """A banana lying on the table (without a table, its wrap grasps go under it): every kept
    grasp, moved into the world by the resting pose, stays 5 mm above z = 0."""
    cfg = dataclasses.replace(
        fast_cfg, batch_size=32, iterations=60, score_top=16, sim_chunk=8, table_min_up=0.4
    )
    synth = GraspSynthesizer(hand=hand, cfg=cfg, hand_model="open")
    obj = make_object("banana", 0)
    settings = TablePoseSettings.from_build(
        build=BuildConfig(settle=SettleConfig(poses=1)), per_pose=2
    )
    (pose,) = object_table_poses(obj=obj, settings=settings)
    assert (obj.vertices @ pose.rotation.T + pose.translation)[:, 2].max() < 0.04  # lying
    result = synthesize_table_grasps(
        synth=synth, obj=obj, poses=[pose], per_pose=2, clearance=CLEARANCE + settings.margin
    )
    g = result.grasps
    assert len(g) >= 1, result.rejected
    assert result.pose_index.tolist() == [0] * len(g) and result.kept_per_pose == [len(g)]
    assert bool(g.contact.all()) and bool((g.displacement_cm < 3.0).all())
    # Independently: the object-frame hands moved into the world by the resting pose.
    world = transform_hand_params(
        torch.as_tensor(g.hand),
        rotation=torch.as_tensor(pose.rotation, dtype=torch.float32)[None],
        translation=torch.as_tensor(pose.translation, dtype=torch.float32)[None],
        hand=hand,
    )
    z = hand.forward_vector(world).vertices[..., 2]
    assert float(z.min()) >= CLEARANCE
    # The same test the dataset builder runs.
    from s2hgrasp.data.annotate import choose_grasp, hand_vertices

    choice = choose_grasp(
        vertices=hand_vertices(hand=hand, params=g.hand),
        closeness=np.zeros(len(g)),
        rotation=pose.rotation,
        translation=pose.translation,
        table_clearance=CLEARANCE,
    )
    assert choice.valid and not bool(choice.touches_table.any())


def _set(k: int) -> GraspSet:
    rng = np.random.default_rng(k)
    return GraspSet(
        hand=rng.normal(size=(k, 61)),
        hand_model="open",
        object_id="pen_0000",
        category="pen",
        seed=0,
        penetration_depth_cm=rng.random(k),
        penetration_volume_cm3=rng.random(k),
        displacement_cm=rng.random(k),
        contact=np.ones(k, bool),
        fingers_in_contact=np.ones(k),
    )


def test_pose_index_round_trip(tmp_path):
    g = _set(3)
    save_table_grasps(tmp_path / "a.npz", g, np.array([0, 2, 2]))
    assert load_pose_index(tmp_path / "a.npz").tolist() == [0, 2, 2]
    back = load_grasps(tmp_path / "a.npz")  # still an ordinary grasp file
    np.testing.assert_array_equal(back.hand, g.hand)
    save_grasps(tmp_path / "b.npz", g)
    assert load_pose_index(tmp_path / "b.npz").tolist() == [-1, -1, -1]
    with pytest.raises(ValueError, match="pose indices"):
        save_table_grasps(tmp_path / "c.npz", g, np.array([0]))
    assert default_per_pose(per_object=16, poses=4) == 4
    assert default_per_pose(per_object=10, poses=4) == 3


def test_cli_table_poses_run_resume_and_settings(tmp_path, capsys):
    main = runpy.run_path(str(ROOT / "scripts" / "synthesize_grasps.py"), run_name="cli")["main"]
    data = tmp_path / "data.yaml"
    data.write_text("seed: 1\nsettle:\n  poses: 2\n")
    out = tmp_path / "grasps"
    base = ["--objects", "procedural:pen:0", "--out", str(out), "--no-progress"]
    fast = ["--config", str(ROOT / "configs" / "grasps" / "fast.yaml")]
    args = [*base, *fast, "--per-object", "2", "--table-poses", str(data)]
    assert main(args) == 0
    path = grasp_path(out, "pen_0000")
    index = load_pose_index(path)
    assert len(index) == len(load_grasps(path)) and set(index.tolist()) <= {0, 1}
    saved = (out / SETTINGS_NAME).read_text()
    assert "per_pose: 1" in saved and "clearance: 0.005" in saved
    before = path.read_bytes()
    assert main(args) == 0 and path.read_bytes() == before  # resumed: nothing redone
    assert "0 done, 1 skipped" in capsys.readouterr().out
    assert main([*args, "--table-clearance", "0.01"]) == 2
    assert "table-pose settings" in capsys.readouterr().err
    assert main([*base, *fast, "--per-pose", "2"]) == 2
    assert "need --table-poses" in capsys.readouterr().err
    assert main([*args[:-2], "--table-poses", str(data), "table=bottom"]) == 2


def test_run_synthesis_refuses_a_fixed_table_with_table_poses(tmp_path, fast_cfg):
    cfg = dataclasses.replace(fast_cfg, table="bottom")
    settings = TablePoseSettings(settle=SettleConfig(poses=1), per_pose=1)
    with pytest.raises(ValueError, match="table=none"):
        run_synthesis(
            objects=[make_object("pen", 0)],
            out_dir=tmp_path,
            per_object=1,
            cfg=cfg,
            progress=False,
            table_poses=settings,
        )
