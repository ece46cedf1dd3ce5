"""End-to-end evaluation on a tiny built dataset with freshly initialized models.

The dataset: four box meshes in a mesh folder (two categories), flat hands placed by geometry
on their faces as grasp annotations (the dataset tests' construction), two resting poses ×
twelve cameras. The checks: every output file exists; the table has every row and the GT and
method columns; the GT column equals scoring the annotations directly, with the object mesh
loaded and placed independently; shards merge into the unsharded outputs exactly; the
``--objects`` mode evaluates a mesh folder without a GT column; the CLI fails with one line.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
import trimesh

from s2hgrasp.config import load_config
from s2hgrasp.data.builder import build_dataset
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.data.dataset import S2HGDataset
from s2hgrasp.engine.checkpoint import TrainState, save_checkpoint
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.evaluation.records import GT_METHOD, read_records_csv, records_csv
from s2hgrasp.evaluation.report import TABLE_ROWS
from s2hgrasp.evaluation.run import EvalOptions, run_evaluation
from s2hgrasp.evaluation.scenes import DatasetScenes, object_folder_scenes, shard_batches
from s2hgrasp.grasps.io import GraspSet, grasp_path, save_grasps
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.hand import load_hand
from s2hgrasp.metrics import score_grasp
from s2hgrasp.models.baselines import BaselineConfig, GraspCVAEConfig, build_from_config
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig
from s2hgrasp.models.synthetic import tiny_model_config
from s2hgrasp.objects import load_mesh_folder
from s2hgrasp.sampling import SamplingConfig, is_grasp_generator

REPO = Path(__file__).resolve().parents[2]
BOXES = {"box/b0": (0.06, 0.08, 0.11), "box/b1": (0.09, 0.06, 0.05),
         "can/c0": (0.05, 0.05, 0.09), "can/c1": (0.07, 0.05, 0.06)}  # fmt: skip


def _place_hands():
    spec = importlib.util.spec_from_file_location(
        "data_fixtures", REPO / "tests" / "data" / "data_fixtures.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.place_hands


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


@pytest.fixture(scope="module")
def mesh_folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("meshes")
    for oid, extents in BOXES.items():
        path = root / f"{oid}.obj"
        path.parent.mkdir(parents=True, exist_ok=True)
        trimesh.creation.box(extents=extents).export(path)
    return root


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory, mesh_folder, hand) -> Path:
    """A tiny dataset built from the mesh folder (folder object ids, so meshes resolve)."""
    base = tmp_path_factory.mktemp("tiny")
    grasps = base / "grasps"
    place_hands = _place_hands()
    for obj in load_mesh_folder(mesh_folder):
        H, _ = place_hands(hand=hand, extents=obj.extents)
        K = len(H)
        save_grasps(
            grasp_path(grasps, obj.object_id),
            GraspSet(
                hand=H,
                hand_model="open",
                object_id=obj.object_id,
                category=obj.category,
                seed=0,
                penetration_depth_cm=np.zeros(K),
                penetration_volume_cm3=np.zeros(K),
                displacement_cm=np.zeros(K),
                contact=np.ones(K, dtype=bool),
                fingers_in_contact=np.full(K, 5),
            ),
        )
    cfg = load_config(
        BuildConfig,
        None,
        [
            f"objects={mesh_folder}",
            f"grasps={grasps}",
            f"out={base / 'ds'}",
            "name=tiny_eval",
            "settle.poses=2",
            "cameras.per_ring=4",
            "cameras.width=320",
            "cameras.height=240",
            "cloud.object_points=300",
            "cloud.table_points=300",
            "cloud.full_points=256",
            "splits.view_test_fraction=0.5",
            "splits.object_test_fraction=0.5",
        ],
    )
    build_dataset(config=cfg, hand=hand, progress=False)
    return base / "ds"


def small_model_config(**changes) -> S2HGraspConfig:
    return dataclasses.replace(tiny_model_config(denoiser_layers=1), **changes)


def small_baselines() -> BaselineConfig:
    return BaselineConfig(
        graspcvae=GraspCVAEConfig(object_mlp=(32, 64), hand_mlp=(32, 64), hand_vertices=64)
    )


def _checkpoint(folder: Path, *, arch: str, name: str, seed: int = 0) -> Path:
    torch.manual_seed(seed)
    cfg = TrainConfig(arch=arch, model=small_model_config(), baseline=small_baselines())
    cfg.run.name = name
    model = build_from_config(cfg)
    path = folder / f"{name}.pt"
    save_checkpoint(path, config=cfg, model=model, state=TrainState())
    return path


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("ckpt")
    return [
        _checkpoint(folder, arch="graspcvae", name="gc"),
        _checkpoint(folder, arch="s2hgrasp", name="ours", seed=1),
    ]


OPTIONS = EvalOptions(
    samples=2,
    sampling=SamplingConfig(steps=2, guidance=GuidanceConfig(mode="none")),
    batch_size=2,
    workers=1,
    progress=False,
)


@pytest.fixture(scope="module")
def full_run(tiny_root, checkpoints, tmp_path_factory):
    scenes = DatasetScenes(root=tiny_root, split="view", max_scenes=4)
    out = tmp_path_factory.mktemp("eval")
    run = run_evaluation(
        checkpoints=checkpoints,
        scene_set=scenes,
        out_dir=out,
        options=OPTIONS,
        renders=1,
        roles={"ours": "ours", "gc": "gc"},
    )
    return run, out, scenes


def test_every_output_is_written(full_run):
    run, out, scenes = full_run
    names = ("grasps.csv", "summary.json", "table.md", "per_category.md", "tradeoff.png")
    for name in (*names, "targets.md"):
        assert (out / name).is_file(), name
    records = read_records_csv(out / "grasps.csv")
    n = len(scenes)
    assert len(records) == n * (1 + 2 * OPTIONS.samples)  # GT once, K per method
    assert [r.method for r in records[:n]] == [GT_METHOD] * n
    assert {r.method for r in records} == {GT_METHOD, "gc", "ours"}
    renders = sorted(p.name for p in (out / "renders").glob("*.png"))
    assert len(renders) == 3 * 2  # best + worst per method
    for m in (r.metrics for r in records):
        assert m.penetration_depth_cm is not None and m.displacement_cm is not None
        assert m.contact is not None and m.table_penetration_cm is not None


def test_camera_bins_follow_each_views_camera_placed_from_its_extrinsic(full_run, tiny_root):
    _, out, scenes = full_run
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "diagnose_cameras.py"), str(out), "--method",
         "ours", "--bins", "2"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert "## ours (4 scenes)" in lines and not any(line.startswith("## gc") for line in lines)
    # The camera of each view from the dataset's world → camera extrinsic (world z up, the table
    # at z = 0), not from the camera-frame cloud the script reads.
    data = S2HGDataset(root=tiny_root, split=None)
    distance, elevation = [], []
    for i in range(len(scenes)):
        sample = data[scenes.scene(i).sample_index]
        E = sample.extrinsic.double().numpy()
        eye = -E[:3, :3].T @ E[:3, 3]
        obj = sample.points[sample.point_labels == 1].double().numpy()
        centre = ((obj - E[:3, 3]) @ E[:3, :3]).mean(axis=0)
        distance.append(np.linalg.norm(eye - centre))
        elevation.append(np.degrees(np.arcsin((eye[2] - centre[2]) / distance[-1])))
    for label, values, fmt in (("camera distance (m)", distance, "{:.2f}"),
                               ("elevation (°)", elevation, "{:.0f}")):  # fmt: skip
        start = next(k for k, line in enumerate(lines) if line.startswith(f"| {label} "))
        rows = [line.split("|")[1:3] for line in lines[start + 2 : start + 4]]
        halves = np.array_split(np.sort(values), 2)
        expect = [[f"{fmt.format(h.min())}–{fmt.format(h.max())}", str(len(h))] for h in halves]
        assert [[c.strip() for c in row] for row in rows] == expect, label
    assert sum(line.startswith("correlation with ") for line in lines) == 2


def test_camera_bins_reject_a_folder_that_is_not_an_evaluation(tmp_path):
    (tmp_path / "grasps.csv").write_text("method,scene\n")
    (tmp_path / "summary.json").write_text("{}")
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "diagnose_cameras.py"), str(tmp_path)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "not an eval.py summary" in done.stderr


def test_records_scenes_checks_each_record_against_its_scene(full_run):
    from s2hgrasp.evaluation.scenes import records_scenes

    _, out, scenes = full_run
    records = read_records_csv(out / "grasps.csv")
    loaded = records_scenes(scenes, records)
    assert sorted(loaded) == list(range(len(scenes)))
    for r in records:
        assert (loaded[r.scene].object_id, loaded[r.scene].view_id) == (r.object_id, r.view_id)
    other = dataclasses.replace(records[0], view_id=records[0].view_id + 1000)
    with pytest.raises(ValueError, match="in the records but"):
        records_scenes(scenes, [records[0], other])
    with pytest.raises(ValueError, match="is not in the scene set"):
        records_scenes(scenes, [dataclasses.replace(records[0], scene=len(scenes))])


def test_sim_noise_shifted_hands_score_alike_independently(
    full_run, tiny_root, mesh_folder, hand, tmp_path
):
    """diagnose_sim_noise.py: every hand it reports, rebuilt from the CSV's 61-vectors (float32
    batches of 256 in CSV order, here one, as the script documents: the protocol's simulation
    can turn on float rounding) and moved by the direction and length it wrote, scores the same
    displacement with score_grasp, on a mesh loaded and placed independently."""
    import csv

    _, out, scenes = full_run
    table = tmp_path / "shifts.csv"
    done = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "diagnose_sim_noise.py"), str(out), "--method",
         "ours", "--shifts", "1,4", "--workers", "0", "--out", str(table), "--plot",
         str(tmp_path / "shifts.png")],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert "re-simulated as recorded:" in done.stdout
    assert (tmp_path / "shifts.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    first = [r for r in read_records_csv(out / "grasps.csv") if r.method == "ours" and r.grasp == 0]
    with torch.no_grad():
        H = torch.from_numpy(np.stack([r.hand for r in first]))
        posed = hand.forward_vector(H).vertices.double().numpy()
    V = dict(zip((r.scene for r in first), posed, strict=True))
    with table.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert sorted((int(r["scene"]), float(r["shift_mm"])) for r in rows) == sorted(
        (s, mm) for s in V for mm in (0.0, 1.0, 4.0)
    )
    unshifted = [float(r["displacement_cm"]) for r in rows if float(r["shift_mm"]) == 0]
    assert f"| ours | 0 | {len(first)} | {np.mean(unshifted):.2f} |" in done.stdout
    meshes = {o.object_id: o for o in load_mesh_folder(mesh_folder)}
    ds = S2HGDataset(root=tiny_root, split="view", subset="test")
    for r in rows:
        d = np.array([float(r[k]) for k in ("dx", "dy", "dz")])
        mm = float(r["shift_mm"])
        assert np.linalg.norm(d) == pytest.approx(1.0 if mm else 0.0, abs=1e-6)
        s = ds[scenes.items[int(r["scene"])]]
        m = score_grasp(
            hand_vertices=V[int(r["scene"])] + d * mm * 1e-3,
            hand_faces=hand.faces.numpy(),
            obj=meshes[s.object_id],
            plane=s.table_plane.numpy(),
            object_pose=s.object_pose.numpy().astype(np.float64),
            metrics=("displacement",),
        )
        assert float(r["displacement_cm"]) == pytest.approx(m.displacement_cm, abs=1e-5)


def test_sim_noise_rejects_bad_shifts_and_a_folder_that_is_not_an_evaluation(full_run, tmp_path):
    _, out, _ = full_run
    script = str(REPO / "scripts" / "diagnose_sim_noise.py")
    (tmp_path / "grasps.csv").write_text("method,scene\n")
    (tmp_path / "summary.json").write_text("{}")
    for argv, message in (
        ([str(out), "--shifts", "-1"], "--shifts must be millimetres"),
        ([str(out), "--shifts", "a,b"], "--shifts must be comma-separated"),
        ([str(out), "--method", "nobody"], "nobody: not among the methods (GT; gc; ours)"),
        ([str(tmp_path)], "not an eval.py summary"),
    ):
        done = subprocess.run(
            [sys.executable, script, *argv], capture_output=True, text=True, timeout=120
        )
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert message in done.stderr, done.stderr


def test_table_has_every_row_and_column(full_run):
    _, out, _ = full_run
    lines = (out / "table.md").read_text().splitlines()
    header = next(line for line in lines if line.startswith("| |"))
    assert [c.strip() for c in header.strip("|").split("|")][2:] == [GT_METHOD, "gc", "ours"]
    body = [line for line in lines if line.startswith("| ") and not line.startswith("| |")]
    assert [line.split("|")[2].strip() for line in body] == [row[1] for row in TABLE_ROWS]
    for line in body:
        assert len(line.strip("|").split("|")) == 2 + 3
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["methods"]) == [GT_METHOD, "gc", "ours"]
    cats = summary["per_category"]
    assert set(cats) <= {"box", "can"} and cats
    per_cat = (out / "per_category.md").read_text()
    assert "### Volume (cm³)" in per_cat
    assert all(f"| {c} |" in per_cat for c in cats)


def test_gt_column_equals_scoring_annotations_directly(full_run, tiny_root, mesh_folder, hand):
    """Score every test annotation with score_grasp, meshes loaded independently."""
    _, out, scenes = full_run
    meshes = {o.object_id: o for o in load_mesh_folder(mesh_folder)}
    ds = S2HGDataset(root=tiny_root, split="view", subset="test")
    depth, vol, disp, contact = [], [], [], []
    for item in scenes.items:
        s = ds[item]
        v = hand.forward_vector(s.hand[None].float()).vertices[0].double().numpy()
        m = score_grasp(
            hand_vertices=v,
            hand_faces=hand.faces.numpy(),
            obj=meshes[s.object_id],
            plane=s.table_plane.numpy(),
            object_pose=s.object_pose.numpy().astype(np.float64),
        )
        depth.append(m.penetration_depth_cm)
        vol.append(m.penetration_volume_cm3)
        disp.append(m.displacement_cm)
        contact.append(m.contact)
    gt = json.loads((out / "summary.json").read_text())["methods"][GT_METHOD]
    assert gt["num_grasps"] == len(scenes.items)
    assert gt["penetration_depth_cm"] == pytest.approx(np.mean(depth), abs=1e-6)
    assert gt["penetration_volume_cm3"] == pytest.approx(np.mean(vol), abs=1e-6)
    assert gt["displacement_mean_cm"] == pytest.approx(np.mean(disp), abs=1e-4)
    assert gt["displacement_std_cm"] == pytest.approx(np.std(disp), abs=1e-4)
    assert gt["contact_ratio_percent"] == pytest.approx(100 * np.mean(contact))
    # The fabricated annotations sit >= 4 mm off the box: never inside it.
    assert gt["penetration_depth_cm"] == 0.0 and gt["penetration_volume_cm3"] == 0.0


def test_shards_merge_into_the_unsharded_run(full_run, checkpoints, tiny_root, tmp_path):
    _, out, _ = full_run
    scenes = DatasetScenes(root=tiny_root, split="view", max_scenes=4)
    runs = [
        run_evaluation(
            checkpoints=checkpoints,
            scene_set=scenes,
            out_dir=tmp_path,
            options=dataclasses.replace(OPTIONS, shard=(k, 2)),
            renders=0,
        )
        for k in (1, 0)
    ]
    assert runs[0].report is None and runs[1].report is not None  # the last shard merged

    def without_timing(path):
        # Sampling wall time is the one field that differs from run to run.
        return [dataclasses.replace(r, sample_seconds=None) for r in read_records_csv(path)]

    merged, whole = without_timing(tmp_path / "grasps.csv"), without_timing(out / "grasps.csv")
    assert records_csv(merged) == records_csv(whole)
    assert all(r.sample_seconds > 0 for r in read_records_csv(tmp_path / "grasps.csv")
               if r.method != "GT")  # fmt: skip
    a = json.loads((tmp_path / "summary.json").read_text())["methods"]
    b = json.loads((out / "summary.json").read_text())["methods"]
    for m in (a, b):
        for row in m.values():
            row.pop("seconds_per_grasp", None)
    assert a == b


def test_shard_batches_partition_the_scenes():
    for n in (1, 2, 3, 5):
        got = sorted(
            i
            for k in range(n)
            for r in shard_batches(num_scenes=11, batch_size=3, shard=(k, n))
            for i in r
        )
        assert got == list(range(11))


def test_objects_mode_has_no_gt_column(checkpoints, mesh_folder, tmp_path):
    build = load_config(
        BuildConfig,
        None,
        ["cameras.per_ring=4", "cameras.width=320", "cameras.height=240",
         "cloud.object_points=300", "cloud.table_points=300"],
    )  # fmt: skip
    scenes = object_folder_scenes(folder=mesh_folder, poses=1, views=1, build=build)
    assert len(scenes) == len(BOXES)
    run = run_evaluation(
        checkpoints=checkpoints[:1],
        scene_set=scenes,
        out_dir=tmp_path,
        options=dataclasses.replace(OPTIONS, samples=1, metrics=("penetration_depth", "contact")),
        renders=0,
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert list(summary["methods"]) == ["gc"]
    assert summary["methods"]["gc"]["num_grasps"] == len(BOXES)
    assert summary["methods"]["gc"]["displacement_mean_cm"] is None  # not computed
    header = next(
        line for line in (tmp_path / "table.md").read_text().splitlines() if line.startswith("| |")
    )
    assert GT_METHOD not in header
    assert {r.category for r in run.records} == {"box", "can"}
    # The scene is rebuilt identically when asked for again (renders, shards).
    a, b = scenes.scene(2), scenes.scene(2)
    assert np.array_equal(a.points, b.points) and a.object_id == "can/c0"


def test_objects_mode_rebuilds_the_builders_clouds(tiny_root, mesh_folder):
    """With the dataset's own build config, a mesh-folder scene is the very cloud the builder
    stored for that (object, pose, view): same resting pose, cameras and noise streams."""
    build = load_config(BuildConfig, tiny_root / "build_config.yaml")
    scenes = object_folder_scenes(
        folder=mesh_folder, poses=build.settle.poses, views=build.cameras.views, build=build
    )
    stored = S2HGDataset(root=tiny_root)
    by_key = {(s.object_id, s.pose_id, s.view_id): s for s in (scenes.scene(i) for i in
              range(len(scenes))) if s is not None}  # fmt: skip
    checked = 0
    for i in range(0, len(stored), max(1, len(stored) // 6)):
        sample = stored[i]
        scene = by_key[(sample.object_id, sample.pose_id, sample.view_id)]
        assert np.allclose(scene.points, sample.points.numpy(), atol=1e-6)
        assert np.array_equal(scene.point_labels, sample.point_labels.numpy())
        checked += 1
    assert checked >= 5


def test_cli_bad_input_is_one_line(tmp_path):
    missing = tmp_path / "none.pt"
    proc = subprocess.run(
        [sys.executable, str(REPO / "scripts" / "eval.py"), "--checkpoint", str(missing),
         "--split", "view"],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0
    assert "does not exist" in proc.stderr


def _fit_config(*, arch: str, root: Path, out: Path, name: str) -> TrainConfig:
    cfg = TrainConfig(arch=arch, model=small_model_config(), baseline=small_baselines())
    cfg.data.root = root
    cfg.data.batch_size = 4
    cfg.schedule.max_steps = 2
    cfg.run.out_dir = out
    cfg.run.name = name
    cfg.run.progress = False
    cfg.run.val_every_epochs = 0
    return cfg


def test_baselines_train_with_the_engine_and_evaluate(tiny_root, tmp_path):
    """PCN, then PCN + GC initialised from it, trained by ``fit``; the two-stage checkpoint is
    rebuilt from the file alone and evaluated; GC also runs the training validator."""
    from s2hgrasp.data.dataset import collate_samples
    from s2hgrasp.engine.checkpoint import load_matching_weights, read_checkpoint
    from s2hgrasp.engine.distributed import DistEnv
    from s2hgrasp.engine.quick_metrics import QuickGraspMetrics
    from s2hgrasp.engine.train import fit
    from s2hgrasp.evaluation.run import load_generator
    from s2hgrasp.models.baselines import init_weights_for

    train_set = S2HGDataset(root=tiny_root, split="view", subset="train")
    pcn_cfg = _fit_config(arch="pcn", root=tiny_root, out=tmp_path, name="pcn")
    pcn = build_from_config(pcn_cfg)
    res = fit(cfg=pcn_cfg, model=pcn, train_set=train_set, collate_fn=collate_samples)
    assert res.state.step == 2

    cfg = _fit_config(arch="pcn_gc", root=tiny_root, out=tmp_path, name="pcn_gc")
    model = build_from_config(cfg)
    weights, prefixes = init_weights_for("pcn_gc", read_checkpoint(res.last_checkpoint).model)
    load_matching_weights(model, weights, prefixes=prefixes)
    pcn_weights = {k: v.clone() for k, v in model.pcn.state_dict().items()}
    res2 = fit(cfg=cfg, model=model, train_set=train_set, collate_fn=collate_samples)
    loaded, loaded_cfg = load_generator(res2.last_checkpoint)
    assert loaded_cfg.arch == "pcn_gc"
    for k, v in loaded.pcn.state_dict().items():
        assert torch.equal(v, pcn_weights[k]), k  # stage 1 stayed frozen through training
    with pytest.raises(ValueError, match="it does not generate grasps"):
        load_generator(res.last_checkpoint)

    scenes = DatasetScenes(root=tiny_root, split="view", max_scenes=2)
    run = run_evaluation(
        checkpoints=[res2.last_checkpoint],
        scene_set=scenes,
        out_dir=tmp_path / "eval",
        options=dataclasses.replace(OPTIONS, samples=1, metrics=("penetration_depth", "contact")),
        renders=0,
    )
    assert {r.method for r in run.records} == {GT_METHOD, "pcn_gc"}

    gc_cfg = _fit_config(arch="graspcvae", root=tiny_root, out=tmp_path, name="gc")
    gc = build_from_config(gc_cfg)
    fit(cfg=gc_cfg, model=gc, train_set=train_set, collate_fn=collate_samples)
    val = S2HGDataset(root=tiny_root, split="view", subset="test")
    numbers = QuickGraspMetrics(val, num_scenes=2, steps=2)(gc.eval(), DistEnv())
    assert set(numbers) == {"contact_pct", "penetration_depth_cm", "table_penetration_cm"}


BASELINE_CONFIGS = {
    "gc_view.yaml": ("graspcvae", "view"),
    "gc_object.yaml": ("graspcvae", "object"),
    "dg_no_gp_view.yaml": ("s2hgrasp", "view"),
    "dg_no_hand_encoder_view.yaml": ("s2hgrasp", "view"),
    "pcn_object.yaml": ("pcn", "object"),
    "pcn_gc_object.yaml": ("pcn_gc", "object"),
    "pcn_dg_object.yaml": ("pcn_dg", "object"),
}


@pytest.mark.parametrize("name", sorted(BASELINE_CONFIGS))
def test_baseline_configs_load_and_build(name, hand):
    cfg = load_config(TrainConfig, REPO / "configs" / name)
    arch, split = BASELINE_CONFIGS[name]
    assert (cfg.arch, cfg.data.split) == (arch, split)
    assert cfg.run.name == name.removesuffix(".yaml")
    if name.startswith("dg_no_gp") or arch == "pcn_dg":
        assert not cfg.model.use_global_perception
    if name.startswith("dg_no_hand"):
        assert not cfg.model.use_hand_encoder and cfg.model.use_global_perception
    if arch in ("pcn_gc", "pcn_dg"):
        assert str(cfg.init_from) == "runs/pcn_object/ckpt_last.pt"
    model = build_from_config(cfg, hand=hand)
    assert is_grasp_generator(model) == (arch != "pcn")


def _summary(method: str, *, vol: float, disp: float, contact: float, axis: float, angle: float):
    from s2hgrasp.evaluation.report import MethodSummary

    nan = float("nan")
    return MethodSummary(
        method=method,
        num_grasps=10,
        num_scenes=10,
        penetration_depth_cm=nan,
        penetration_volume_cm3=vol,
        intersection_volume_cm3=nan,
        displacement_mean_cm=disp,
        displacement_std_cm=nan,
        contact_ratio_percent=contact,
        table_penetration_cm=nan,
        diversity_axis_var=axis,
        diversity_angle_var=angle,
    )


def test_target_checks_follow_the_issue():
    from s2hgrasp.evaluation.report import check_targets, targets_markdown

    s = {
        "Ours": _summary("Ours", vol=5.0, disp=2.8, contact=99.0, axis=0.012, angle=0.05),
        "GC": _summary("GC", vol=10.0, disp=3.0, contact=98.0, axis=0.010, angle=0.03),
        "DG": _summary("DG", vol=7.0, disp=3.1, contact=98.0, axis=0.010, angle=0.03),
        "PCN+GC": _summary("PCN+GC", vol=4.0, disp=6.0, contact=85.0, axis=0.01, angle=0.03),
    }
    checks = check_targets(s, {"ours": "Ours", "gc": "GC", "no_gp": "DG", "pcn_gc": "PCN+GC"})
    got = {c.claim: c.passed for c in checks}
    assert got["contact ratio of ours ≥ 98 %"]
    assert got["penetration volume of ours ≤ 0.5 × GC's"]  # 5.0 <= 5.0
    assert not got["displacement of ours ≤ 0.9 × GC's"]  # 2.8 > 2.7
    assert got["diversity σ²_axis of ours ≥ 1.2 × GC's"]
    assert got["diversity σ²_angle of ours ≥ 1.2 × GC's"]
    assert not got["Global Perception lowers penetration volume ≥ 30 % (ours ≤ 0.7 × no-GP)"]
    assert not got["penetration volume of ours < PCN+GC's"]
    assert got["displacement of ours < PCN+GC's"]
    assert targets_markdown(checks).count("\n") == len(checks) + 2
    with pytest.raises(ValueError, match="no column"):
        check_targets(s, {"ours": "S2HGrasp"})


def test_per_cloud_diversity_measures_the_drawn_grasps(full_run, checkpoints, hand):
    """The D = 8 draws of each scene are redrawn with the batch's seed: the scored grasps are
    their first K, and the per-cloud numbers equal ``cloud_diversity`` with the wrist taken
    from the skinned hand (an independent path to J0(β) + T)."""
    from s2hgrasp.evaluation.report import TABLE_ROWS
    from s2hgrasp.evaluation.run import _batch_seed, load_generator, shard_scenes
    from s2hgrasp.hand.params import GLOBAL_ORIENT
    from s2hgrasp.metrics import cloud_diversity
    from s2hgrasp.sampling import sample_grasps

    _, out, scenes = full_run
    D, K = OPTIONS.diversity_samples, OPTIONS.samples
    assert D == 8 and K == 2
    records = [r for r in read_records_csv(out / "grasps.csv") if r.method == "ours"]
    model, _ = load_generator(checkpoints[1])
    expect = {}
    for b, part in shard_scenes(scenes, OPTIONS):
        gen = torch.Generator().manual_seed(_batch_seed(OPTIONS.seed, b))
        H = sample_grasps(
            model,
            torch.as_tensor(np.stack([s.points for s in part])),
            num_grasps=D,
            config=OPTIONS.sampling,
            generator=gen,
            point_labels=torch.as_tensor(np.stack([s.point_labels for s in part])),
        ).hand
        for s, h in zip(part, H, strict=True):
            wrist = hand.forward_vector(h.float()).joints[:, 0].double().numpy()
            h = h.double().numpy()
            d = cloud_diversity(
                wrist=wrist, global_orient=h[:, GLOBAL_ORIENT], hand_pose=h[:, 10:55]
            )
            expect[s.scene] = (h, d)
    assert len(expect) == len(scenes)
    for r in records:
        h, d = expect[r.scene]
        assert np.allclose(r.hand, h[r.grasp], atol=1e-6)  # the scored grasps: the first K
        if r.grasp != 0:
            assert r.cloud_samples is None and r.cloud_distinct is None
            continue
        assert r.cloud_samples == D and r.cloud_distinct == d.distinct
        assert r.cloud_wrist_spread_cm == pytest.approx(100 * d.wrist_spread, abs=1e-4)
        assert r.cloud_rotation_deg == pytest.approx(np.degrees(d.rotation_spread), abs=1e-4)
        assert r.cloud_axis_var == pytest.approx(d.axis_var, rel=1e-5)
        assert r.cloud_angle_var == pytest.approx(d.angle_var, rel=1e-5)
    summary = json.loads((out / "summary.json").read_text())["methods"]
    ours = summary["ours"]
    firsts = [expect[s][1] for s in expect]
    assert ours["num_clouds"] == len(scenes) and ours["cloud_samples"] == D
    assert ours["cloud_distinct"] == pytest.approx(np.mean([d.distinct for d in firsts]))
    assert ours["cloud_distinct3_percent"] == pytest.approx(
        100 * np.mean([d.distinct >= 3 for d in firsts])
    )
    assert ours["cloud_wrist_spread_cm"] == pytest.approx(
        100 * np.mean([d.wrist_spread for d in firsts]), abs=1e-4
    )
    assert any(key == "cloud_distinct3_percent" for _, _, key, _, _ in TABLE_ROWS)
    # GT: each scene's whole stored pool of table-clear grasps, read here from the store.
    store = scenes.dataset.store
    gt = [r for r in read_records_csv(out / "grasps.csv") if r.method == GT_METHOD]
    pools = []
    for r in gt:
        off = store.hand_all_offsets
        pool = torch.as_tensor(store.hand_all[off[r.sample_index] : off[r.sample_index + 1]])
        assert torch.equal(pool[0], torch.as_tensor(r.hand))  # the annotation comes first
        if len(pool) < 2:
            assert r.cloud_samples is None
            continue
        wrist = hand.forward_vector(pool.float()).joints[:, 0].double().numpy()
        p = pool.double().numpy()
        d = cloud_diversity(wrist=wrist, global_orient=p[:, GLOBAL_ORIENT], hand_pose=p[:, 10:55])
        assert r.cloud_samples == len(pool) and r.cloud_distinct == d.distinct
        assert r.cloud_wrist_spread_cm == pytest.approx(100 * d.wrist_spread, abs=1e-4)
        pools.append(len(pool))
    if pools:
        assert summary[GT_METHOD]["cloud_samples"] == pytest.approx(np.mean(pools))
    else:  # every view of this tiny set keeps one table-clear grasp: no GT per-cloud numbers
        assert summary[GT_METHOD]["num_clouds"] == 0
        assert summary[GT_METHOD]["cloud_distinct"] is None


def test_gt_per_cloud_diversity_is_the_stored_pools(tiny_root, hand):
    """A pool of the annotation and three copies: moved 10 cm along x, 10 cm along y, and turned
    90° about its wrist (R acts about the wrist, T unchanged): four distinct grasps, wrists
    at 0, 0.1 x, 0.1 y, 0 (relative)."""
    from scipy.spatial.transform import Rotation

    from s2hgrasp.evaluation.run import evaluate_annotations

    scenes = DatasetScenes(root=tiny_root, split="view", max_scenes=2)
    real = scenes.scene

    def with_pool(i):
        s = real(i)
        pool = np.repeat(s.hand[None], 4, axis=0).astype(np.float32)
        pool[1, 58] += 0.1
        pool[2, 59] += 0.1
        turn = Rotation.from_euler("z", 90, degrees=True) * Rotation.from_rotvec(s.hand[55:58])
        pool[3, 55:58] = turn.as_rotvec()
        return dataclasses.replace(s, hand_pool=pool)

    scenes.scene = with_pool
    options = dataclasses.replace(OPTIONS, metrics=("contact",))
    records = evaluate_annotations(scene_set=scenes, hand=hand, options=options)
    assert len(records) == 2
    wrists = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0]])
    for r in records:
        assert r.cloud_samples == 4 and r.cloud_distinct == 4
        assert r.cloud_wrist_spread_cm == pytest.approx(
            100 * np.sqrt(wrists.var(axis=0).sum()), abs=1e-3
        )
        # Pairs: (0,3) and (1,2)... only pairs with the turned copy differ in angle: 3 of 6.
        assert r.cloud_rotation_deg == pytest.approx(90 * 3 / 6, abs=1e-3)
    off = dataclasses.replace(options, diversity_samples=0)
    assert all(r.cloud_samples is None for r in evaluate_annotations(
        scene_set=scenes, hand=hand, options=off))  # fmt: skip


def test_without_diversity_samples_sampling_is_as_before(checkpoints, tiny_root):
    """D <= K: K draws, exactly those of sampling K grasps; no per-cloud numbers, no crash."""
    from s2hgrasp.evaluation.report import summarize_records, table_markdown
    from s2hgrasp.evaluation.run import _batch_seed, evaluate_model, load_generator
    from s2hgrasp.sampling import sample_grasps

    scenes = DatasetScenes(root=tiny_root, split="view", max_scenes=2)
    options = dataclasses.replace(OPTIONS, samples=1, diversity_samples=1, metrics=("contact",))
    model, _ = load_generator(checkpoints[1])
    records = evaluate_model(method="ours", model=model, scene_set=scenes, options=options)
    part = [scenes.scene(i) for i in range(len(scenes))]
    H = sample_grasps(
        model,
        torch.as_tensor(np.stack([s.points for s in part])),
        num_grasps=1,
        config=options.sampling,
        generator=torch.Generator().manual_seed(_batch_seed(options.seed, 0)),
        point_labels=torch.as_tensor(np.stack([s.point_labels for s in part])),
    ).hand
    assert len(records) == 2
    for r in records:
        assert np.array_equal(r.hand, H[r.scene, 0].numpy())
        assert r.cloud_samples is None
    s = summarize_records("ours", records)
    assert s.num_clouds == 0 and np.isnan(s.cloud_distinct) and np.isnan(s.cloud_wrist_spread_cm)
    table = table_markdown({"ours": s})
    assert "|  | Distinct grasps (2 cm / 30°) ↑ | – |" in table


def test_train_critic_labels_by_simulation_fits_resumes_and_rejects_bad_input(
    tiny_root, checkpoints, mesh_folder, hand, tmp_path
):
    """train_critic.py on the tiny dataset: the candidates it wrote are the refined draws of
    the training scenes, each labelled by the protocol's simulation (checked with score_grasp
    on a mesh loaded and placed independently); the critic it saved loads and its JSON holds
    one history entry per epoch; a second run reuses the candidates; bad input is one line."""
    script = str(REPO / "scripts" / "train_critic.py")
    out = tmp_path / "critic"
    argv = [sys.executable, script, "--data", str(tiny_root), "--checkpoint", str(checkpoints[1]),
            "--scenes", "4", "--grasps", "2", "--epochs", "2", "--workers", "0", "--threads", "1",
            "--out", str(out)]  # fmt: skip
    done = subprocess.run(argv, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    chunk = out / "candidates" / "chunk_0000.npz"
    data = dict(np.load(chunk))
    assert len(data["scene"]) == 4 * 2 and sorted(set(data["grasp"].tolist())) == [0, 1]
    meshes = {o.object_id: o for o in load_mesh_folder(mesh_folder)}
    scenes = DatasetScenes(root=tiny_root, split="view", subset="train", max_scenes=4)
    # One batch in the order of the file, as evaluation builds them (the simulation can turn
    # on float rounding; see diagnose_sim_noise.py).
    with torch.no_grad():
        verts = hand.forward_vector(torch.from_numpy(data["hand"])).vertices.double().numpy()
    for j in (0, 5):
        s = scenes.scene(int(data["scene"][j]))
        assert s.object_id == data["object_id"][j]
        m = score_grasp(
            hand_vertices=verts[j],
            hand_faces=hand.faces.numpy(),
            obj=meshes[s.object_id],
            plane=s.table_plane,
            object_pose=s.object_pose,
            metrics=("displacement",),
        )
        assert data["displacement"][j] == pytest.approx(m.displacement_cm, abs=1e-5)
    from s2hgrasp.guidance.critic import load_critic

    critic = load_critic(out / "critic.pt")
    info = json.loads((out / "critic.json").read_text())
    assert len(info["history"]) == 2 and info["grasps"] == 8
    assert critic.info["held_out_objects"] == info["held_out_objects"]
    assert (out / "critic_training.png").read_bytes()[:4] == b"\x89PNG"
    stamp = chunk.stat().st_mtime_ns
    # The second run also labels "held" only below a depth: the fraction it reports is the
    # candidates' own.
    limit = float(np.median(data["depth"])) + 1e-6
    again = subprocess.run([*argv, "--max-depth", str(limit)], capture_output=True, text=True,
                           timeout=600)  # fmt: skip
    assert again.returncode == 0, again.stderr
    assert chunk.stat().st_mtime_ns == stamp  # resumed: the candidates were not drawn again
    shallow = float(((data["displacement"] < 2.0) & (data["depth"] < limit)).mean())
    assert f"depth < {limit:g} cm): {shallow:.1%}" in again.stdout, again.stdout
    info = json.loads((out / "critic.json").read_text())
    assert info["max_depth_cm"] == limit and info["held_fraction"] == pytest.approx(shallow)
    other = subprocess.run([*argv, "--grasps", "3"], capture_output=True, text=True, timeout=120)
    assert other.returncode == 2 and "drawn with other settings" in other.stderr, other.stderr
    for bad, message in (
        (["--data", str(tmp_path / "nowhere")], "does not exist"),
        (["--data", str(tiny_root), "--scenes", "1"], "--scenes must be >= 2"),
        (["--data", str(tiny_root), "--max-depth", "0"], "--max-depth must be > 0"),
        (["--data", str(tiny_root), "--guidance-set", "select=luck"], "--guidance-set"),
    ):
        done = subprocess.run([sys.executable, script, *bad, "--out", str(tmp_path / "x")],
                              capture_output=True, text=True, timeout=120)  # fmt: skip
        assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1, done.stderr
        assert message in done.stderr, done.stderr
