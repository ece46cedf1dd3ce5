"""``scripts/sample.py`` end to end: inputs, outputs, refusals and the shipped model.

The plumbing runs with a freshly initialised small network saved as a real checkpoint and read
back by the one loader. Grasp quality (hands near the object, none below the table) needs the
trained, shipped checkpoint: those assertions are written out below and skipped until
``SHIPPED_CHECKPOINT`` exists; they are not faked with an untrained model.
"""

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh
from PIL import Image

from s2hgrasp.capture.pipeline import SampleConfig, sample_capture
from s2hgrasp.capture.preprocess import PreprocessConfig
from s2hgrasp.engine.checkpoint import TrainState, save_checkpoint
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig, build_model
from s2hgrasp.models.synthetic import tiny_model_config
from s2hgrasp.pretrained import EDM_CHECKPOINT, HOLDING_CRITIC, SHIPPED_CHECKPOINT
from s2hgrasp.sampling import SamplingConfig

REPO = Path(__file__).parents[1]
EXAMPLE = REPO / "data" / "examples" / "duck_on_table.ply"
DEPTH = REPO / "data" / "examples" / "duck_on_table_depth.png"
INTRINSICS = REPO / "data" / "examples" / "duck_on_table_intrinsics.json"
STEPS = ("--steps", "4")


def _small_model_config() -> S2HGraspConfig:
    return tiny_model_config()


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    cfg = TrainConfig(model=_small_model_config())
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("ckpt") / "fresh.pt"
    save_checkpoint(path, config=cfg, model=build_model(cfg.model), state=TrainState())
    return path


@pytest.fixture(scope="module")
def model(checkpoint):
    from s2hgrasp.capture.pipeline import load_sampling_model

    return load_sampling_model(checkpoint)


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("sample_script", REPO / "scripts" / "sample.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _leftovers(parent: Path) -> list[str]:
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


def test_full_run_on_the_example_cloud_writes_every_output(tmp_path, checkpoint):
    out = tmp_path / "run"
    r = subprocess.run(
        [sys.executable, "scripts/sample.py", "--input", str(EXAMPLE), "--checkpoint",
         str(checkpoint), "--num", "3", "--out", str(out), *STEPS],
        cwd=REPO, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert r.stderr == "" and "3 grasps" in r.stdout
    names = sorted(p.name for p in out.iterdir())
    expected = ["cloud.npz", "grasp_000.obj", "grasp_001.obj", "grasp_002.obj", "grasps.json"]
    assert names == sorted(expected + ["scene.png", "viewer.html", ".s2hgrasp-sample"])
    assert _leftovers(tmp_path) == []
    record = json.loads((out / "grasps.json").read_text())
    cloud = np.load(out / "cloud.npz")
    assert cloud["points"].shape == (2000, 3) and (cloud["labels"] == 1).sum() == 1000
    # The camera the example was rendered from: 0.40 m from the duck's box centre horizontally,
    # 0.45 m above the table. The JSON measures from the seen points' centroid, which lies a
    # little in front of and around the box centre, hence the tolerances.
    from s2hgrasp.capture.example import duck_mesh

    verts, _ = duck_mesh()
    centre_height = 0.5 * (verts[:, 2].min() + verts[:, 2].max())
    true_distance = float(np.hypot(0.40, 0.45 - centre_height))
    view = record["viewpoint"]
    assert view["distance_m"] == pytest.approx(true_distance, abs=0.03), view
    assert view["elevation_deg"] == pytest.approx(
        np.degrees(np.arcsin((0.45 - centre_height) / true_distance)), abs=5.0
    ), view
    assert f"camera: {view['distance_m']:.2f} m from the object points" in r.stdout
    plane = np.asarray(record["table_plane"])
    obj_pts = cloud["points"][cloud["labels"] == 1].astype(np.float64)
    assert len(record["grasps"]) == 3
    for g in record["grasps"]:
        H = np.asarray(g["hand"])
        assert H.shape == (61,)
        np.testing.assert_array_equal(
            np.concatenate([g["betas"], g["hand_pose"], g["global_orient"], g["transl"]]), H
        )
        mesh = trimesh.load(out / g["mesh"], process=False)
        assert len(mesh.vertices) == 1500 and mesh.is_watertight
        v = np.asarray(mesh.vertices)
        # The JSON's derived numbers, recomputed from the mesh file by brute force.
        assert abs((v @ plane[:3] + plane[3]).min() - g["min_height_above_table"]) < 1e-5
        brute = np.sqrt(((v[:, None] - obj_pts[None]) ** 2).sum(-1)).min()
        assert brute >= g["min_distance_to_object"] - 1e-5  # the JSON used every object point
        np.testing.assert_allclose(g["wrist"], v.mean(0), atol=0.15)  # the wrist is on the hand
    with Image.open(out / "scene.png") as im:
        assert im.size == (800, 600)
        assert len(im.getcolors(maxcolors=1 << 20) or range(1000)) > 50
        legend = {tuple(p) for p in np.asarray(im.convert("RGB"))[560:].reshape(-1, 3)}
    page = (out / "viewer.html").read_text()
    assert "https://" not in page and "http://" not in page and page.count("grasp 2") == 1
    # Grasp k has colour k of the palette in the picture's legend and in the viewer.
    from s2hgrasp.viz.palette import grasp_color

    for k in range(3):
        rgb = tuple(round(255 * c) for c in grasp_color(k))
        assert rgb in legend and "#{:02x}{:02x}{:02x}".format(*rgb) in page
    # The per-cloud block, recomputed from the per-grasp fields of the same file.
    from s2hgrasp.metrics import cloud_diversity

    d = cloud_diversity(
        wrist=np.array([g["wrist"] for g in record["grasps"]]),
        global_orient=np.array([g["global_orient"] for g in record["grasps"]]),
        hand_pose=np.array([g["hand_pose"] for g in record["grasps"]]),
    )
    block = record["per_cloud_diversity"]
    assert block["grasps"] == 3 and block["distinct"] == d.distinct
    assert block["wrist_spread"] == pytest.approx(d.wrist_spread, abs=1e-6)
    assert block["mean_pairwise_rotation"] == pytest.approx(d.rotation_spread, abs=1e-5)
    assert block["at_least_3_distinct"] == (d.distinct >= 3)
    assert "per-cloud diversity:" in r.stdout


def test_depth_image_gives_the_same_cloud_and_grasps(tmp_path, model):
    cfg = SampleConfig(num=2, sampling=SamplingConfig(steps=4), seed=7, render_png=False)
    a = sample_capture(input_path=EXAMPLE, out_dir=tmp_path / "a", model=model, config=cfg)
    b = sample_capture(
        input_path=DEPTH, intrinsics=INTRINSICS, out_dir=tmp_path / "b", model=model, config=cfg
    )
    np.testing.assert_array_equal(a.scene.points, b.scene.points)
    np.testing.assert_array_equal(a.scene.table_plane, b.scene.table_plane)
    np.testing.assert_array_equal(a.grasps.hand, b.grasps.hand)
    other = SampleConfig(num=2, sampling=SamplingConfig(steps=4), seed=8, render_png=False)
    c = sample_capture(input_path=EXAMPLE, out_dir=tmp_path / "c", model=model, config=other)
    assert not np.allclose(a.grasps.hand, c.grasps.hand)  # the seed is what fixed them


def _bad_inputs(tmp: Path) -> dict[str, tuple[list[str], str]]:
    cloud = read_example()
    plane = np.asarray(json_plane(cloud))
    heights = cloud @ plane[:3] + plane[3]
    table_only = cloud[np.abs(heights) < 0.004]
    obj = np.flatnonzero(heights > 0.02)
    few = np.concatenate([table_only, cloud[obj[np.argsort(heights[obj])[-30:]]]])
    rng = np.random.default_rng(0)
    blob = rng.normal(size=(4000, 3)) * 0.05 + [0, 0, 0.6]
    files = {
        "empty": (tmp / "empty.ply", None),
        "unreadable": (tmp / "junk.pcd", b"\x00\x01 not a cloud"),
        "no_table": (tmp / "blob.npy", blob),
        "no_object": (tmp / "table.npy", table_only),
        "too_few": (tmp / "few.npy", few),
        "millimetres": (tmp / "mm.npy", cloud * 1000.0),
    }
    cases = {}
    for key, (path, data) in files.items():
        if data is None:
            path.write_bytes(b"")
        elif isinstance(data, bytes):
            path.write_bytes(data)
        else:
            np.save(path, data.astype(np.float32))
        cases[key] = [str(path)]
    return {
        "empty": (cases["empty"], "the file is empty"),
        "unreadable": (cases["unreadable"], "cannot read a point cloud"),
        "no_table": (cases["no_table"], "no table plane found"),
        "no_object": (cases["no_object"], "no object above the table"),
        "too_few": (cases["too_few"], "too few object points: the object above the table has 30"),
        "millimetres": (cases["millimetres"], "looks like millimetres"),
    }


def read_example() -> np.ndarray:
    from s2hgrasp.capture import read_capture

    return read_capture(EXAMPLE).points.astype(np.float64)


def json_plane(cloud: np.ndarray) -> np.ndarray:
    from s2hgrasp.capture import prepare_scene

    return prepare_scene(cloud).table_plane


BAD = ["empty", "unreadable", "no_table", "no_object", "too_few", "millimetres"]


@pytest.mark.parametrize("case", BAD)
def test_bad_input_one_line_nonzero_and_nothing_written(tmp_path, checkpoint, script, capsys, case):
    inputs = tmp_path / "inputs"
    inputs.mkdir()
    argv, message = _bad_inputs(inputs)[case]
    out = tmp_path / "results" / "run"
    code = script.main(["--input", *argv, "--checkpoint", str(checkpoint), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("sample.py: error: ") and message in err, err
    assert not out.exists()
    assert not (tmp_path / "results").exists() or list((tmp_path / "results").iterdir()) == []


def test_mm_cloud_with_units_mm_runs_like_the_metres_cloud(tmp_path, model):
    cloud = read_example()
    np.save(tmp_path / "mm.npy", (cloud * 1000.0).astype(np.float32))
    cfg = SampleConfig(num=1, sampling=SamplingConfig(steps=2), render_png=False)
    mm = sample_capture(
        input_path=tmp_path / "mm.npy", units="mm", out_dir=tmp_path / "a", model=model, config=cfg
    )
    m = sample_capture(input_path=EXAMPLE, out_dir=tmp_path / "b", model=model, config=cfg)
    # The two read to float32 numbers a rounding apart; a neighbour tie in the noise smoothing
    # can then fall the other way, moving a point by up to a tenth of a millimetre.
    np.testing.assert_allclose(mm.scene.points, m.scene.points, atol=1e-4)
    assert np.mean(np.abs(mm.scene.points - m.scene.points).max(axis=1) < 1e-6) > 0.99


def test_failure_while_writing_leaves_nothing(tmp_path, model, monkeypatch):
    import s2hgrasp.capture.pipeline as pipeline

    def broken_viewer(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr("s2hgrasp.viz.html_viewer.write_viewer", broken_viewer)
    out = tmp_path / "run"
    cfg = SampleConfig(num=1, sampling=SamplingConfig(steps=2), render_png=False)
    with pytest.raises(OSError, match="disk full"):
        pipeline.sample_capture(input_path=EXAMPLE, out_dir=out, model=model, config=cfg)
    assert list(tmp_path.iterdir()) == []


def _argv(checkpoint, out, num="1"):
    return ["--input", str(EXAMPLE), "--checkpoint", str(checkpoint), "--out", str(out), "--num",
            num, *STEPS, "render_png=false"]  # fmt: skip


def test_existing_output_folder_needs_overwrite(tmp_path, checkpoint, script, capsys):
    out = tmp_path / "run"
    argv = _argv(checkpoint, out, num="3")
    assert script.main(argv) == 0
    capsys.readouterr()
    (out / "notes.txt").write_text("mine")
    assert script.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pass --overwrite" in err
    assert (out / "grasp_002.obj").is_file()
    # --overwrite replaces sample.py's own files (3 grasps -> 1) and keeps the user's file.
    assert script.main([*_argv(checkpoint, out, num="1"), "--overwrite"]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [".s2hgrasp-sample", "cloud.npz", "grasp_000.obj", "grasps.json",
                     "notes.txt", "viewer.html"]  # fmt: skip
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "grasps.json").read_text())["sampling"]["num"] == 1
    assert json.loads((out / "grasps.json").read_text())["per_cloud_diversity"] is None
    assert _leftovers(tmp_path) == []


def test_overwrite_refuses_a_folder_sample_did_not_write(tmp_path, checkpoint, script, capsys):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "thesis.tex").write_text("years of work")
    assert script.main([*_argv(checkpoint, out), "--overwrite"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "was not written by sample.py" in err
    assert sorted(p.name for p in out.iterdir()) == ["thesis.tex"]
    assert _leftovers(tmp_path) == []


def test_out_dot_overwrite_leaves_nothing_beside_or_inside(
    tmp_path, checkpoint, script, monkeypatch
):
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    argv = _argv(checkpoint, ".")
    assert script.main(argv) == 0  # an empty current folder
    first = sorted(p.name for p in work.iterdir())
    assert script.main([*argv, "--overwrite"]) == 0
    assert sorted(p.name for p in work.iterdir()) == first
    assert ".s2hgrasp-sample" in first and "grasp_000.obj" in first
    assert [p.name for p in tmp_path.iterdir()] == ["work"]


def test_unwritable_out_fails_before_the_model_runs(tmp_path, checkpoint, script, capsys):
    import s2hgrasp.capture.pipeline as pipeline

    ran = []
    real = pipeline.sample_capture
    pipeline.sample_capture = lambda **kw: ran.append(kw) or real(**kw)
    try:
        assert script.main(_argv(checkpoint, "/proc/s2hgrasp/x")) == 2
    finally:
        pipeline.sample_capture = real
    err = capsys.readouterr().err
    assert err.startswith("sample.py: error: --out /proc/s2hgrasp/x: cannot write in /proc")
    assert ran == []


def test_missing_checkpoint_and_bad_override_are_one_line_errors(
    tmp_path, script, capsys, monkeypatch
):
    import s2hgrasp.pretrained

    # Without --checkpoint the shipped model is used; pretend it is absent.
    monkeypatch.setattr(s2hgrasp.pretrained, "SHIPPED_CHECKPOINT", tmp_path / "absent.pt")
    out = tmp_path / "run"
    assert script.main(["--input", str(EXAMPLE), "--out", str(out)]) == 2
    assert "pass --checkpoint" in capsys.readouterr().err
    assert script.main(["--input", str(EXAMPLE), "--out", str(out), "preprocess.nope=1"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not out.exists()


@pytest.mark.skipif(
    not SHIPPED_CHECKPOINT.is_file(),
    reason="grasp quality needs the trained shipped checkpoint",
)
def test_trained_model_puts_hands_on_the_object_and_above_the_table(tmp_path):
    from s2hgrasp.capture.pipeline import load_sampling_model

    model = load_sampling_model(SHIPPED_CHECKPOINT)
    done = sample_capture(
        input_path=EXAMPLE, out_dir=tmp_path / "run", model=model, config=SampleConfig(num=8)
    )
    record = json.loads(done.grasps_json.read_text())
    near = [g["min_distance_to_object"] < 0.01 for g in record["grasps"]]
    above = [g["min_height_above_table"] > -0.005 for g in record["grasps"]]
    assert sum(near) >= 6, near  # most hands touch (within 1 cm of) the object
    assert all(above), above  # no hand sinks into the table


@pytest.mark.skipif(
    not EDM_CHECKPOINT.is_file(),
    reason="grasp quality needs the trained second checkpoint",
)
def test_second_model_with_its_settings_gives_different_grasps_on_the_object(tmp_path):
    from s2hgrasp.capture.pipeline import load_sampling_model
    from s2hgrasp.config import load_config

    model = load_sampling_model(EDM_CHECKPOINT)
    assert model.cfg.denoiser.output == "edm"
    settings = Path(__file__).resolve().parents[1] / "configs" / "sample" / "edm_head.yaml"
    # the shipped settings, with fewer solver and refinement steps and candidates (test time)
    overrides = (
        "sampling.steps=10",
        "sampling.guidance.refine_steps=30",
        "sampling.guidance.best_of=2",
    )
    config = load_config(SampleConfig, settings, overrides)
    done = sample_capture(input_path=EXAMPLE, out_dir=tmp_path / "run", model=model, config=config)
    record = json.loads(done.grasps_json.read_text())
    near = [g["min_distance_to_object"] < 0.01 for g in record["grasps"]]
    above = [g["min_height_above_table"] > -0.005 for g in record["grasps"]]
    assert sum(near) >= 6, near
    assert all(above), above
    spread = record["per_cloud_diversity"]
    assert spread["distinct"] >= 4 and spread["mean_pairwise_rotation"] > 0.35, spread  # > 20°


def test_a_camera_lower_than_the_default_models_points_to_the_second_model(script):
    hint = script._low_camera_hint(15.0, None)
    assert hint is not None and "15° above the table" in hint
    for path in (hint.split("--checkpoint ")[1].split()[0], hint.split("--config ")[1].split()[0]):
        assert Path(path).is_file(), path
    assert script._low_camera_hint(27.0, None) is None  # the lowest training camera
    assert script._low_camera_hint(45.0, None) is None
    assert script._low_camera_hint(15.0, "mine.pt") is None  # the user chose another model
    assert script._low_camera_hint(15.0, str(SHIPPED_CHECKPOINT)) is not None
    assert script._low_camera_hint(float("nan"), None) is None


def test_the_camera_line_names_a_levelled_view_and_a_filled_table(script):
    from types import SimpleNamespace

    def view(roll, off, turn):
        return {"roll_deg": roll, "object_off_axis_deg": off, "levelled_turn_deg": turn}

    none, some = SimpleNamespace(table_points_filled=0), SimpleNamespace(table_points_filled=812)
    assert script._levelled_note(view(0.2, 0.9, 0.0), none) == ""  # upright, aimed: not turned
    note = script._levelled_note(view(-90.0, 0.5, 90.0), none)
    assert "held turned 90° about its axis" in note and "90° turn" in note and "off" not in note
    note = script._levelled_note(view(0.0, 15.0, 21.0), some)
    assert "the object 15° off its axis" in note and "812 points of the fitted plane" in note
    assert "812 points" in script._levelled_note(view(0.0, 3.0, 3.0), some)  # fill, small turn


def test_a_table_with_several_objects_says_which_one_was_grasped(script):
    from types import SimpleNamespace

    one = SimpleNamespace(object_candidates=1, object_points=900)
    two = SimpleNamespace(object_candidates=2, object_points=900)
    assert script._object_choice_note(one, "largest") is None
    note = script._object_choice_note(two, "largest")
    assert "2 objects above the table" in note and "the largest (900 points)" in note
    assert "preprocess.object_select=" in note
    assert "nearest the image centre" in script._object_choice_note(two, "centre")
    crowded = SimpleNamespace(object_candidates=2, object_points=900, obstacle_points=512)
    note = script._object_choice_note(crowded, "centre", obstacle_radius=0.25)
    assert "the one nearest the image centre" in note
    assert "kept out of the 512 points of other things within 25 cm" in note
    assert "preprocess.obstacle_radius=0" in note
    alone = SimpleNamespace(object_candidates=1, object_points=900, obstacle_points=40)
    assert script._object_choice_note(alone, "largest").startswith("note: the hands are kept out")
    unguided = script._object_choice_note(alone, "largest", guided=False)
    assert "kept out" not in unguided and "--guidance none" in unguided


@pytest.mark.skipif(
    not SHIPPED_CHECKPOINT.is_file(), reason="grasp quality needs the trained checkpoint"
)
def test_the_hands_keep_out_of_the_other_things_on_the_table(tmp_path):
    """The example duck with a can 3 cm from it on the left, the right and behind (rendered as
    the example is): with the cans as obstacles no hand goes more than 5 mm into one, scored
    against the cans' true meshes (1-2 mm at most, measured); ignoring them
    (obstacle_radius 0), some hands go 8-13 mm in."""
    from s2hgrasp.capture.example import duck_mesh
    from s2hgrasp.capture.pipeline import load_sampling_model
    from s2hgrasp.geometry import MeshQuery

    spec = importlib.util.spec_from_file_location(
        "score_script", REPO / "scripts" / "score_example.py"
    )
    score = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = score  # its dataclasses look their module up
    try:
        spec.loader.exec_module(score)
    finally:
        sys.modules.pop(spec.name)
    v, f = duck_mesh()
    cloud, extrinsic, cans = score._render(v, f, "example", clutter=0.03)
    path = tmp_path / "crowded.ply"
    trimesh.PointCloud(cloud).export(path)
    model = load_sampling_model(SHIPPED_CHECKPOINT)
    n = len(cans.vertices) // 3
    meshes = [
        MeshQuery(
            cans.vertices[k * n : (k + 1) * n],
            cans.faces[k * len(cans.faces) // 3 : (k + 1) * len(cans.faces) // 3] - k * n,
            nthreads=1,
        )
        for k in range(3)
    ]

    def depths(radius):
        pre = PreprocessConfig(object_select="centre", obstacle_radius=radius)
        done = sample_capture(
            input_path=path,
            out_dir=tmp_path / f"r{radius}",
            model=model,
            config=SampleConfig(num=8, preprocess=pre),
        )
        record = json.loads(done.grasps_json.read_text())
        deepest = []
        for mesh_file in sorted((tmp_path / f"r{radius}").glob("grasp_*.obj")):
            hv = np.asarray(trimesh.load(mesh_file, process=False).vertices, dtype=np.float64)
            world = (hv - extrinsic[:3, 3]) @ extrinsic[:3, :3]
            deepest.append(max(-float(m.signed_distance(world).min()) for m in meshes))
        return np.array(deepest), record["preprocess_counts"]["obstacle_points"]

    kept, count = depths(0.3)
    ignored, none = depths(0.0)
    assert count > 500 and none == 0
    written = np.load(tmp_path / "r0.3" / "cloud.npz")["obstacle_points"]
    assert written.shape == (min(count, PreprocessConfig().obstacle_points), 3)
    assert "obstacle points" in (tmp_path / "r0.3" / "viewer.html").read_text()
    assert "obstacle points" not in (tmp_path / "r0.0" / "viewer.html").read_text()
    assert len(kept) == len(ignored) == 8
    assert (ignored > 0.005).sum() >= 2, ignored  # the scene does test something
    assert kept.max() < 0.005, kept  # no hand more than 5 mm into a can
    assert kept.clip(min=0).mean() < 0.5 * ignored.clip(min=0).mean()


def test_near_copies_of_the_default_model_point_to_the_second_model(script):
    hint = script._copies_hint(1, 8, None)
    assert hint is not None and "--checkpoint" in hint and "--config" in hint
    configs = [part.split()[0] for part in hint.split("--config ")[1:]]
    assert len(configs) == 2 and configs[0].endswith("diverse.yaml")  # same model first
    for path in (hint.split("--checkpoint ")[1].split()[0], *configs):
        assert Path(path).is_file(), path
    assert script._copies_hint(2, 4, None) is not None
    assert script._copies_hint(3, 8, None) is None  # different enough
    assert script._copies_hint(1, 3, None) is None  # too few grasps to say
    assert script._copies_hint(1, 8, "mine.pt") is None  # the user chose another model
    assert script._copies_hint(1, 8, str(SHIPPED_CHECKPOINT)) is not None  # named, the same
    # the diverse settings were already on: only the second model is named
    again = script._copies_hint(1, 8, None, chose_distinct=True)
    assert "diverse.yaml" not in again and "--checkpoint" in again
    # guidance was off: the settings cannot spread the grasps without it, and the note says so
    off = script._copies_hint(1, 8, None, chose_distinct=True, guided=False)
    assert "leave out --guidance none" in off and "--checkpoint" in off


@pytest.mark.skipif(
    not (SHIPPED_CHECKPOINT.is_file() and HOLDING_CRITIC.is_file()),
    reason="needs the shipped model and holding critic",
)
def test_select_critic_reports_each_grasps_probability_and_keeps_the_likeliest(tmp_path):
    """--best-of 2 --select critic on the example: the grasps are, of the 2K candidates that
    ``--best-of 1`` with K = 2 × 4 draws (the same draws), the K the critic scores highest,
    and grasps.json gives each one's probability."""
    from s2hgrasp.capture.pipeline import load_sampling_model
    from s2hgrasp.config import load_config

    model = load_sampling_model(SHIPPED_CHECKPOINT)
    every = sample_capture(
        input_path=EXAMPLE, out_dir=tmp_path / "all", model=model,
        config=load_config(SampleConfig, None, ("num=8", "sampling.guidance.select=critic")),
    )  # fmt: skip
    best = sample_capture(
        input_path=EXAMPLE, out_dir=tmp_path / "best", model=model,
        config=load_config(SampleConfig, None, ("num=4", "sampling.guidance.best_of=2",
                                                "sampling.guidance.select=critic")),
    )  # fmt: skip
    p_all = [
        g["refinement"]["holding"] for g in json.loads(every.grasps_json.read_text())["grasps"]
    ]
    p_best = [
        g["refinement"]["holding"] for g in json.loads(best.grasps_json.read_text())["grasps"]
    ]
    assert all(0.0 <= p <= 1.0 for p in p_all) and len(set(p_all)) > 1, p_all
    assert sorted(p_best) == pytest.approx(sorted(p_all)[-4:], abs=1e-6)


def test_a_capture_from_a_camera_held_in_portrait_gets_the_upright_captures_grasps(tmp_path):
    """The example turned 90° about the optical axis (a phone in portrait): levelled, the shipped
    model draws the upright capture's grasps, turned; sampled as it comes (``level_view=none``),
    it draws other ones, which is what the levelling is for."""
    from s2hgrasp.capture.pipeline import load_sampling_model

    model = load_sampling_model(SHIPPED_CHECKPOINT)
    Q = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # exact in float32
    np.save(tmp_path / "portrait.npy", read_example() @ Q.T.astype(np.float32))

    def wrists(path, name, **preprocess):
        cfg = SampleConfig(
            num=4,
            sampling=SamplingConfig(guidance=GuidanceConfig(mode="none")),
            render_png=False,
            preprocess=PreprocessConfig(**preprocess),
        )
        done = sample_capture(input_path=path, out_dir=tmp_path / name, model=model, config=cfg)
        return done, done.grasps.joints[:, 0].astype(np.float64)

    upright, w_up = wrists(EXAMPLE, "upright")
    portrait, w_portrait = wrists(tmp_path / "portrait.npy", "portrait")
    _, w_as_is = wrists(tmp_path / "portrait.npy", "as_is", level_view="none")
    view = portrait.record["viewpoint"]
    assert abs(view["roll_deg"]) == pytest.approx(90.0, abs=1.0)
    assert view["levelled_turn_deg"] == pytest.approx(90.0, abs=2.0)
    assert abs(upright.record["viewpoint"]["roll_deg"]) < 1.0
    back = w_portrait @ Q  # into the upright capture's frame
    assert np.linalg.norm(back - w_up, axis=1).max() < 0.002
    assert np.linalg.norm(w_as_is @ Q - w_up, axis=1).min() > 0.02


@pytest.mark.skipif(
    not (SHIPPED_CHECKPOINT.is_file() and HOLDING_CRITIC.is_file()),
    reason="needs the shipped model and holding critic",
)
def test_the_default_settings_give_the_example_different_grasps(tmp_path, script, capsys):
    """sample.py with no --config: the shipped model's eight grasps of the example are
    distinct (2 cm / 30°), each still on the object (within the selection's touch distance of
    an observed point); with configs/sample/single.yaml it draws one grasp eight times."""
    runs = {}
    for name, extra in (("default", []), ("single", ["--config", str(script.SINGLE_SETTINGS)])):
        out = tmp_path / name
        argv = ["--input", str(EXAMPLE), "--out", str(out), *extra, "render_png=false"]
        assert script.main(argv) == 0
        runs[name] = (json.loads((out / "grasps.json").read_text()), capsys.readouterr().out)
    (many, printed), (one, printed_single) = runs["default"], runs["single"]
    said = [line for line in printed.splitlines() if line.startswith("settings: ")]
    assert len(said) == 1 and "diverse.yaml" in said[0], printed
    assert not any(line.startswith("settings: ") for line in printed_single.splitlines())
    assert "grasps: the default model draws one grasp per cloud" in printed_single
    one, many = one["per_cloud_diversity"], runs["default"][0]["per_cloud_diversity"]
    assert one["distinct"] <= 2, one
    assert many["distinct"] >= 6 and many["wrist_spread"] > 2 * one["wrist_spread"], many
    # each hand's nearest vertex to the observed object points (grasps.json's own record)
    gaps = [g["min_distance_to_object"] for g in runs["default"][0]["grasps"]]
    assert len(gaps) == 8 and max(gaps) <= 0.005, gaps
