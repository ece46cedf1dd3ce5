"""Clouds in OpenGL camera axes or in a world frame (``s2hgrasp.capture.frames``, sample.py's
--axes / --extrinsic): the transforms against independent answers (the hand layer, points on
planes, matrix inverses), and sampling end to end: the files come back in the input's frame.

The end-to-end runs use a freshly initialised small network (the plumbing, not grasp quality).
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial.transform import Rotation

from s2hgrasp.capture import frames
from s2hgrasp.capture.errors import InputError
from s2hgrasp.capture.pipeline import SampleConfig, sample_capture
from s2hgrasp.engine.checkpoint import TrainState, save_checkpoint
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.models.s2hgrasp_net import build_model
from s2hgrasp.models.synthetic import tiny_model_config

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "data" / "examples" / "duck_on_table.ply"
FAST = ("sampling.steps=4", "sampling.guidance.refine_steps=5", "render_png=false")


def _rigid(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.uniform(-1.0, 1.0, 3)
    return T


# ------------------------------------------------------------------------- the transforms


def test_an_extrinsic_reads_alike_from_every_form(tmp_path):
    T = _rigid(0)
    (tmp_path / "list.json").write_text(json.dumps(T.tolist()))
    (tmp_path / "dict.json").write_text(json.dumps({"extrinsic": T.tolist(), "note": "x"}))
    np.save(tmp_path / "e.npy", T)
    np.savetxt(tmp_path / "e.txt", T)
    forms = [tmp_path / n for n in ("list.json", "dict.json", "e.npy", "e.txt")]
    forms += [",".join(repr(float(x)) for x in T.ravel()), T]
    for form in forms:
        np.testing.assert_allclose(frames.parse_extrinsic(form), T, atol=1e-12, err_msg=str(form))
    mm = frames.parse_extrinsic(T, scale=0.001)  # a cloud in millimetres: translation in mm
    np.testing.assert_allclose(mm[:3, :3], T[:3, :3])
    np.testing.assert_allclose(mm[:3, 3], T[:3, 3] * 0.001)


@pytest.mark.parametrize(
    "bad, words",
    [
        (np.eye(4)[:3], "16 numbers"),
        (np.diag([2.0, 2.0, 2.0, 1.0]), "not a rotation"),  # scaled
        (np.diag([1.0, 1.0, -1.0, 1.0]), "not a rotation"),  # a mirror
        (np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1.0]]), "last row"),
        (np.full((4, 4), np.nan), "NaN"),
        ("1,2,3", "16 numbers"),
        ("1,2,x", "comma-separated"),
        ("missing.json", "no such file"),
    ],
)
def test_a_bad_extrinsic_is_a_one_line_error(bad, words):
    with pytest.raises(InputError, match=words) as err:
        frames.parse_extrinsic(bad)
    assert "\n" not in str(err.value)


def test_an_unreadable_extrinsic_file_is_a_one_line_error(tmp_path):
    (tmp_path / "e.json").write_text("{not json")
    (tmp_path / "k.json").write_text(json.dumps({"pose": np.eye(4).tolist()}))
    for name, words in (("e.json", "cannot read"), ("k.json", "no 'extrinsic'")):
        with pytest.raises(InputError, match=words) as err:
            frames.parse_extrinsic(tmp_path / name)
        assert "\n" not in str(err.value)


def test_opengl_axes_flip_y_and_z_and_compose_after_the_extrinsic():
    gl = frames.camera_from_input(axes="opengl")
    # a point straight ahead of an OpenGL camera (−z), above its centre (+y): ahead and above
    # in OpenCV (+z, −y)
    np.testing.assert_allclose(
        frames.move_points(np.array([[0.1, 0.2, -0.5]]), gl), [[0.1, -0.2, 0.5]]
    )
    E = _rigid(1)
    np.testing.assert_allclose(frames.camera_from_input(extrinsic=E), E)
    both = frames.camera_from_input(extrinsic=E, axes="opengl")
    p = np.random.default_rng(2).normal(size=(5, 3))
    np.testing.assert_allclose(
        frames.move_points(p, both), frames.move_points(frames.move_points(p, E), gl), atol=1e-6
    )
    with pytest.raises(ValueError, match="axes must be one of opencv, opengl"):
        frames.camera_from_input(axes="directx")


def test_inverse_planes_and_points_agree_with_independent_answers():
    T = _rigid(3)
    np.testing.assert_allclose(frames.invert_rigid(T) @ T, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(frames.invert_rigid(T), np.linalg.inv(T), atol=1e-12)
    rng = np.random.default_rng(4)
    n = rng.normal(size=3)
    n /= np.linalg.norm(n)
    plane = np.concatenate([n, [0.3]])
    # points on the plane: x = −d n + any vector orthogonal to n
    side = np.cross(n, rng.normal(size=(6, 3)))
    on = -0.3 * n + side
    moved = frames.move_points(on, T).astype(np.float64)
    q = frames.move_plane(plane, T)
    np.testing.assert_allclose(moved @ q[:3] + q[3], 0.0, atol=1e-6)
    np.testing.assert_allclose(q[:3], T[:3, :3] @ n, atol=1e-12)
    nan = frames.move_points(np.array([[np.nan, 0.0, 1.0]]), T)
    assert np.isnan(nan).all()  # a non-finite row stays non-finite, for the clean-up to drop


def test_moved_grasps_are_what_the_hand_layer_poses_from_the_moved_vectors():
    from s2hgrasp.hand import load_hand
    from s2hgrasp.inference import GraspResult
    from s2hgrasp.sampling import SamplingConfig

    hand = load_hand("open")
    torch.manual_seed(5)
    H = torch.cat(
        [
            torch.randn(4, 10) * 0.8,
            torch.randn(4, 45) * 0.3,
            torch.randn(4, 3),
            torch.randn(4, 3) * 0.2,
        ],
        dim=1,
    )
    with torch.no_grad():
        posed = hand.forward_vector(H)
    grasps = GraspResult(
        hand=H.numpy(), vertices=posed.vertices.numpy(), faces=hand.faces.numpy(),
        joints=posed.joints.numpy(), table_plane=np.array([0.0, -1.0, 0.0, 0.4], np.float32),
        seed=0, steps=None, eta=None, sampling=SamplingConfig(),
    )  # fmt: skip
    T = _rigid(6)
    moved = frames.move_grasps(grasps, T, hand=hand)
    with torch.no_grad():
        again = hand.forward_vector(torch.as_tensor(moved.hand))
    np.testing.assert_allclose(again.vertices.numpy(), moved.vertices, atol=2e-5)
    np.testing.assert_allclose(again.joints.numpy(), moved.joints, atol=2e-5)
    np.testing.assert_array_equal(moved.hand[:, :55], grasps.hand[:, :55])  # shape and fingers
    back = frames.move_grasps(moved, frames.invert_rigid(T), hand=hand)
    np.testing.assert_allclose(back.vertices, grasps.vertices, atol=2e-5)
    np.testing.assert_allclose(back.table_plane, grasps.table_plane, atol=1e-6)


# ------------------------------------------------------------------------- end to end


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    from s2hgrasp.capture.pipeline import load_sampling_model

    cfg = TrainConfig(model=tiny_model_config())
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "fresh.pt"
    save_checkpoint(path, config=cfg, model=build_model(cfg.model), state=TrainState())
    return load_sampling_model(path)


def _config() -> SampleConfig:
    from s2hgrasp.config import load_config

    return load_config(SampleConfig, None, ("num=3", *FAST))


def _example() -> np.ndarray:
    from s2hgrasp.capture import read_capture

    return read_capture(EXAMPLE).points


def _meshes(out: Path, k: int) -> np.ndarray:
    return np.stack(
        [
            np.asarray(trimesh.load(out / f"grasp_{i:03d}.obj", process=False).vertices)
            for i in range(k)
        ]
    )


def test_an_opengl_cloud_gets_the_opencv_clouds_grasps_in_its_own_axes(tmp_path, model):
    """The example with y and z negated (exact in float32) and --axes opengl: the camera-frame
    cloud is bit for bit the example's, so the grasps are the example's, written flipped."""
    np.save(tmp_path / "gl.npy", _example() * np.array([1, -1, -1], dtype=np.float32))
    plain = sample_capture(
        input_path=EXAMPLE, out_dir=tmp_path / "cv", model=model, config=_config()
    )
    gl = sample_capture(
        input_path=tmp_path / "gl.npy", out_dir=tmp_path / "gl", model=model, config=_config(),
        axes="opengl",
    )  # fmt: skip
    flip = np.array([1.0, -1.0, -1.0])
    np.testing.assert_allclose(
        _meshes(tmp_path / "gl", 3), _meshes(tmp_path / "cv", 3) * flip, atol=2e-6
    )
    a, b = plain.record, gl.record
    assert a["camera_to_input"] is None and a["frame"].startswith("camera")
    np.testing.assert_allclose(np.array(b["camera_to_input"]), np.diag([1.0, -1, -1, 1]))
    assert b["frame"].startswith("the input's") and b["input"]["axes"] == "opengl"
    np.testing.assert_allclose(
        b["table_plane"][:3], np.array(a["table_plane"][:3]) * flip, atol=1e-7
    )
    assert b["table_plane"][3] == pytest.approx(a["table_plane"][3], abs=1e-7)
    assert b["viewpoint"] == a["viewpoint"]  # the camera's, in the camera's frame
    for ga, gb in zip(a["grasps"], b["grasps"], strict=True):
        np.testing.assert_allclose(gb["wrist"], np.array(ga["wrist"]) * flip, atol=2e-6)
        assert gb["min_height_above_table"] == pytest.approx(ga["min_height_above_table"], abs=1e-6)
        assert gb["refinement"] == ga["refinement"]
    cloud_a, cloud_b = (
        np.load(tmp_path / "cv" / "cloud.npz"),
        np.load(tmp_path / "gl" / "cloud.npz"),
    )
    np.testing.assert_allclose(cloud_b["points"], cloud_a["points"] * flip, atol=1e-7)


def test_a_world_frame_cloud_with_its_extrinsic_gets_grasps_in_the_world(tmp_path, model):
    """The example moved into a world frame whose z = 0 is the table (the plane the clean-up
    fits on the example), with the camera's extrinsic: the written table is z = 0, every hand
    lies above it in world coordinates, and the files are the returned grasps."""
    from s2hgrasp.capture.preprocess import PreprocessConfig, prepare_scene

    points = _example().astype(np.float64)
    plane = prepare_scene(_example(), units="m", config=PreprocessConfig()).table_plane
    n, d = plane[:3], plane[3]
    foot = -d * n  # the point of the table nearest the camera
    x = np.cross([0.0, -1.0, 0.0], n)
    x /= np.linalg.norm(x)
    R = np.stack([x, np.cross(n, x), n])  # camera -> world rotation: table normal -> z
    world = (points - foot) @ R.T
    E = frames.invert_rigid(np.block([[R, (-R @ foot)[:, None]], [np.zeros((1, 3)), 1.0]]))
    np.save(tmp_path / "world.npy", world.astype(np.float32))
    done = sample_capture(
        input_path=tmp_path / "world.npy", out_dir=tmp_path / "out", model=model,
        config=_config(), extrinsic=",".join(repr(float(v)) for v in E.ravel()),
    )  # fmt: skip
    record = done.record
    table = np.asarray(record["table_plane"])
    np.testing.assert_allclose(table[:3], [0.0, 0.0, 1.0], atol=2e-3)
    assert abs(table[3]) < 2e-3
    meshes = _meshes(tmp_path / "out", 3)
    np.testing.assert_allclose(meshes, done.grasps.vertices, atol=2e-6)
    assert meshes[..., 2].min() > -0.002  # the table lift, seen in world coordinates
    for g, v in zip(record["grasps"], meshes, strict=True):
        assert (v[:, 2] - g["min_height_above_table"]).min() == pytest.approx(0.0, abs=2e-3)
    np.testing.assert_allclose(np.array(record["camera_to_input"]) @ E, np.eye(4), atol=1e-9)
    obj = np.load(tmp_path / "out" / "cloud.npz")
    assert obj["points"][obj["labels"] == 1][:, 2].min() > -0.01  # the duck stands on z = 0


def test_a_depth_image_with_an_extrinsic_is_sampled_as_read_and_written_in_the_world(
    tmp_path, model
):
    """A depth image's points are its camera's whatever the extrinsic: the grasps are those of
    the image alone, and the files hold them moved by the extrinsic's inverse."""
    depth = REPO / "data" / "examples" / "duck_on_table_depth.png"
    intr = REPO / "data" / "examples" / "duck_on_table_intrinsics.json"
    E = _rigid(7)
    camera = sample_capture(
        input_path=depth, intrinsics=intr, out_dir=tmp_path / "cam", model=model, config=_config()
    )
    world = sample_capture(
        input_path=depth, intrinsics=intr, out_dir=tmp_path / "world", model=model,
        config=_config(), extrinsic=E,
    )  # fmt: skip
    back = frames.invert_rigid(E)
    moved = np.stack([frames.move_points(v, back) for v in _meshes(tmp_path / "cam", 3)])
    np.testing.assert_allclose(_meshes(tmp_path / "world", 3), moved, atol=1e-5)
    np.testing.assert_allclose(np.array(world.record["camera_to_input"]), back, atol=1e-12)
    assert world.record["viewpoint"] == camera.record["viewpoint"]


def test_a_millimetre_cloud_takes_its_extrinsic_in_millimetres(tmp_path, model):
    E = _rigid(8)
    world = frames.move_points(_example(), frames.invert_rigid(E))
    np.save(tmp_path / "m.npy", world)
    np.save(tmp_path / "mm.npy", world * np.float32(1000.0))
    E_mm = E.copy()
    E_mm[:3, 3] *= 1000.0
    runs = {}
    for name, units, matrix in (("m", None, E), ("mm", "mm", E_mm)):
        runs[name] = sample_capture(
            input_path=tmp_path / f"{name}.npy", out_dir=tmp_path / name, model=model,
            config=_config(), units=units, extrinsic=matrix,
        ).record  # fmt: skip
    for r in runs.values():
        np.testing.assert_allclose(
            np.array(r["camera_to_input"]), frames.invert_rigid(E), atol=1e-9
        )
    # the same scene either way: its table in world metres
    np.testing.assert_allclose(runs["mm"]["table_plane"], runs["m"]["table_plane"], atol=1e-4)


def test_frames_are_refused_for_depth_images_and_bad_axes(tmp_path, model):
    depth = REPO / "data" / "examples" / "duck_on_table_depth.png"
    intr = REPO / "data" / "examples" / "duck_on_table_intrinsics.json"
    with pytest.raises(InputError, match="for point clouds"):
        sample_capture(
            input_path=depth, intrinsics=intr, out_dir=tmp_path / "d", model=model,
            config=_config(), axes="opengl",
        )  # fmt: skip
    with pytest.raises(ValueError, match="axes must be one of"):
        sample_capture(input_path=EXAMPLE, out_dir=tmp_path / "e", model=model, axes="gl")
    assert not (tmp_path / "d").exists() and not (tmp_path / "e").exists()


def test_the_cli_names_the_frame_and_hints_at_it_on_failure(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("sample_frames", REPO / "scripts" / "sample.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    np.save(tmp_path / "gl.npy", _example() * np.array([1, -1, -1], dtype=np.float32))
    assert script.main(["--input", str(tmp_path / "gl.npy"), "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--axes opengl" in err
    bad = ["--input", str(EXAMPLE), "--out", str(tmp_path / "b"), "--extrinsic", "1,2,3"]
    assert script.main(bad) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "16 numbers" in err
    missing = ["--input", str(EXAMPLE), "--out", str(tmp_path / "c"), "--extrinsic", "nope.json"]
    assert script.main(missing) == 2
    assert "--extrinsic nope.json does not exist" in capsys.readouterr().err
    assert not any((tmp_path / n).exists() for n in "abc")
