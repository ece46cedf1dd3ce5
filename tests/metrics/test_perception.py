"""Global Perception metrics against independent answers: analytic clouds (a set against itself,
a plane shifted along its normal, a half grid), brute-force nearest neighbours
(``s2hgrasp.geometry.knn``, not the k-d tree the metrics use), box surface areas, and a
hand-computed confusion matrix."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import trimesh

from s2hgrasp.geometry.knn import chamfer_distance
from s2hgrasp.metrics import perception
from s2hgrasp.metrics.perception import (
    OBSERVED_ROW,
    PerceptionCollector,
    ScenePerception,
    SurfaceSamples,
    classification_scores,
    completion_scores,
    confusion_matrix,
    merge_perception_shards,
    perception_markdown,
    perception_outputs,
    perception_shard_path,
    sample_surface,
    summarize_perception,
    write_perception_json,
)

# Camera-frame-like offset: scores must not suffer from coordinates far from the origin.
FAR = torch.tensor([0.12, -0.05, 0.75])


def _plane_grid(n: int = 20, spacing: float = 0.005) -> torch.Tensor:
    g = torch.arange(n, dtype=torch.float32) * spacing
    x, y = torch.meshgrid(g, g, indexing="ij")
    return torch.stack([x.reshape(-1), y.reshape(-1), torch.zeros(n * n)], -1)  # (n², 3)


def test_a_cloud_against_itself_is_perfect():
    pts = torch.rand(2, 300, 3) * 0.1 + FAR
    s = completion_scores(pred=pts, target=pts)
    assert np.array_equal(s.chamfer, np.zeros(2))
    assert np.array_equal(s.fscore, np.ones(2))
    assert np.array_equal(s.precision, np.ones(2)) and np.array_equal(s.recall, np.ones(2))


@pytest.mark.parametrize("shift, fscore", [(0.004, 1.0), (0.015, 0.0)])
def test_a_plane_shifted_along_its_normal_has_the_shift_as_chamfer(shift, fscore):
    """Every point's nearest neighbour on the other grid is its own copy, at exactly ``shift``
    (the grid spacing of 5 mm exceeds the shifts' distances to the other copies)."""
    grid = _plane_grid() + FAR
    moved = grid + torch.tensor([0.0, 0.0, shift])
    s = completion_scores(pred=moved[None], target=grid[None], threshold=0.01)
    for v in (s.chamfer, s.accuracy, s.completeness):
        assert float(v[0]) == pytest.approx(shift, abs=2e-6)
    assert float(s.fscore[0]) == fscore


def test_a_subset_is_accurate_but_incomplete():
    """pred = the left 10 of 20 columns of a 5 mm grid: precision 1, accuracy 0. The right
    columns lie 5, 10, ..., 50 mm from column 9: with a 7.5 mm threshold only column 10
    counts, so recall = 11/20."""
    grid = _plane_grid(n=20)
    left = grid[grid[:, 0] < 0.0475]  # columns 0..9
    s = completion_scores(pred=left[None], target=grid[None], threshold=0.0075)
    assert float(s.accuracy[0]) == pytest.approx(0.0, abs=1e-6)
    assert float(s.precision[0]) == 1.0
    assert float(s.recall[0]) == pytest.approx(11 / 20)
    comp = np.mean([0.0] * 10 + [0.005 * k for k in range(1, 11)])
    assert float(s.completeness[0]) == pytest.approx(comp, abs=1e-6)
    r = 11 / 20
    assert float(s.fscore[0]) == pytest.approx(2 * r / (1 + r))


def _brute(pred: np.ndarray, target: np.ndarray, t: float) -> tuple[float, ...]:
    """(chamfer, accuracy, completeness, F) from the brute-force torch nearest neighbours."""
    res = chamfer_distance(
        torch.as_tensor(pred, dtype=torch.float64)[None],
        torch.as_tensor(target, dtype=torch.float64)[None],
        squared=True,
    )
    d_pt, d_tp = res.x_to_y[0].sqrt().numpy(), res.y_to_x[0].sqrt().numpy()
    p, r = float(np.mean(d_pt < t)), float(np.mean(d_tp < t))
    f = 0.0 if p + r == 0 else 2 * p * r / (p + r)
    return 0.5 * (d_pt.mean() + d_tp.mean()), d_pt.mean(), d_tp.mean(), f


def test_masked_batches_match_a_brute_force_reference():
    """Padded clouds with masks against brute-force nearest neighbours on the kept points."""
    gen = torch.Generator().manual_seed(0)
    pred = torch.rand(3, 80, 3, generator=gen) * 0.05 + FAR
    target = torch.rand(3, 120, 3, generator=gen) * 0.05 + FAR
    pm = torch.rand(3, 80, generator=gen) < 0.7
    tm = torch.rand(3, 120, generator=gen) < 0.8
    s = completion_scores(pred=pred, target=target, pred_mask=pm, target_mask=tm, threshold=0.008)
    for b in range(3):
        ref = _brute(pred[b][pm[b]].double().numpy(), target[b][tm[b]].double().numpy(), 0.008)
        got = (s.chamfer[b], s.accuracy[b], s.completeness[b], s.fscore[b])
        for g, r in zip(got, ref, strict=True):
            assert float(g) == pytest.approx(r, abs=1e-9)


def test_completion_scores_reject_bad_input():
    with pytest.raises(ValueError, match="at least one valid point"):
        completion_scores(
            pred=torch.zeros(1, 4, 3),
            target=torch.zeros(1, 5, 3),
            pred_mask=torch.zeros(1, 4, dtype=torch.bool),
        )
    with pytest.raises(ValueError, match=r"\(B, N, 3\)"):
        completion_scores(pred=torch.zeros(4, 3), target=torch.zeros(1, 5, 3))


def test_surface_samples_lie_on_a_box_and_follow_its_areas():
    ext = np.array([0.02, 0.04, 0.06])
    box = trimesh.creation.box(extents=ext)
    pts = sample_surface(
        vertices=box.vertices, faces=box.faces, count=20000, rng=np.random.default_rng(0)
    )
    rel = np.abs(pts) / (ext / 2)
    assert np.all(rel <= 1 + 1e-9)
    assert np.allclose(rel.max(axis=1), 1.0)  # on a face
    on_x = np.isclose(rel[:, 0], 1.0)
    area_x = 2 * ext[1] * ext[2] / (2 * (ext[0] * ext[1] + ext[1] * ext[2] + ext[0] * ext[2]))
    assert on_x.mean() == pytest.approx(area_x, abs=0.015)  # ~4 binomial standard errors
    again = sample_surface(
        vertices=box.vertices, faces=box.faces, count=20000, rng=np.random.default_rng(0)
    )
    assert np.array_equal(pts, again)


class _BoxScenes:
    """A scene set of one box object; counts mesh look-ups."""

    def __init__(self) -> None:
        self.box = trimesh.creation.box(extents=(0.05, 0.07, 0.09))
        self.calls = 0

    def meshes(self, object_ids):
        self.calls += 1
        return {oid: self.box for oid in object_ids}


def _pose(t=(0.03, -0.02, 0.6)) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = trimesh.transformations.rotation_matrix(0.7, [0, 0, 1])[:3, :3]
    pose[:3, 3] = t
    return pose


def _scene(i: int, surface: np.ndarray, *, category_id: int = 1) -> SimpleNamespace:
    """A scene whose object points are the targets' upper half (z above the centre)."""
    obj = surface[surface[:, 2] > np.median(surface[:, 2])][:500]
    table = np.full((300, 3), 5.0, dtype=np.float32)
    return SimpleNamespace(
        scene=i,
        object_id="box/b0",
        category="box",
        category_id=category_id,
        object_pose=_pose(),
        points=np.concatenate([obj, table]).astype(np.float32),
        point_labels=np.r_[np.ones(len(obj)), np.zeros(len(table))].astype(np.uint8),
    )


def test_surface_samples_are_placed_by_the_pose_and_cached():
    scenes = _BoxScenes()
    surf = SurfaceSamples(scene_set=scenes, count=500, seed=3)
    a = surf.camera_points(scenes=[SimpleNamespace(object_id="b", object_pose=_pose())])[0]
    b = surf.camera_points(scenes=[SimpleNamespace(object_id="b", object_pose=np.eye(4))])[0]
    assert scenes.calls == 1
    pose = _pose()
    assert np.allclose(a, b @ pose[:3, :3].T + pose[:3, 3], atol=1e-6)
    assert np.allclose(np.abs(b).max(axis=1).max(), 0.045, atol=1e-6)  # on the box


def test_collector_scores_completion_observed_points_and_categories():
    scenes = _BoxScenes()
    surf = SurfaceSamples(scene_set=scenes, count=2000)
    target = surf.camera_points(scenes=[SimpleNamespace(object_id="box/b0", object_pose=_pose())])[
        0
    ]
    batch = [_scene(0, target, category_id=1), _scene(1, target, category_id=2)]
    col = PerceptionCollector(method="ours", surface=surf, source="GSP")
    moved = (target + [0.01, -0.02, 0.015]).astype(np.float32)
    completion = torch.as_tensor(np.stack([target, moved]))
    logits = torch.tensor([[0.0, 5.0, 1.0], [0.0, 5.0, 1.0]])  # predicts class 1 twice
    col.add(scenes=batch, completion=completion, category_logits=logits)
    r0, r1 = col.records
    assert r0.chamfer_cm == pytest.approx(0.0, abs=1e-4) and r0.fscore == 1.0
    chamfer, acc, comp, f = _brute(moved.astype(np.float64), target.astype(np.float64), 0.01)
    assert r1.completion == "GSP" and r1.fscore == pytest.approx(f, abs=1e-6)
    assert (r1.chamfer_cm, r1.accuracy_cm, r1.completeness_cm) == pytest.approx(
        (100 * chamfer, 100 * acc, 100 * comp), abs=1e-4
    )
    # Observed points are targets themselves: accurate (0), but half the box is missing.
    assert r0.observed_accuracy_cm == pytest.approx(0.0, abs=1e-4)
    assert r0.observed_completeness_cm > 1.0 and 0.0 < r0.observed_fscore < 1.0
    assert r0.observed_points == 500
    assert (r0.predicted_category_id, r1.predicted_category_id) == (1, 1)
    # Input ∪ completion: a complete first completion leaves nothing missing.
    assert r0.union_completeness_cm == pytest.approx(0.0, abs=1e-4)
    union = np.concatenate([batch[1].points[batch[1].point_labels == 1], moved])
    chamfer, _, _, f = _brute(union.astype(np.float64), target.astype(np.float64), 0.01)
    assert r1.union_chamfer_cm == pytest.approx(100 * chamfer, abs=1e-4)
    assert r1.union_fscore == pytest.approx(f, abs=1e-6)

    none = PerceptionCollector(method="gc", surface=surf)
    none.add(scenes=batch, completion=None, category_logits=None)
    g0 = none.records[0]
    assert g0.chamfer_cm is None and g0.completion == "" and g0.predicted_category_id is None
    assert g0.union_chamfer_cm is None
    assert g0.observed_chamfer_cm == pytest.approx(r0.observed_chamfer_cm)
    assert scenes.calls == 1


# Hand-computed: rows true class, columns predicted (class 3 is never a true label).
PRED = [0, 0, 1, 1, 2, 2, 2, 2, 3]
TRUE = [0, 0, 0, 1, 1, 2, 2, 2, 2]
CM = [[2, 1, 0, 0], [0, 1, 1, 0], [0, 0, 3, 1], [0, 0, 0, 0]]
# F1 = 2TP / (2TP + FP + FN): class 0: 4/5; class 1: 2/4; class 2: 6/8.
F1 = {0: 0.8, 1: 0.5, 2: 0.75}


def test_confusion_matrix_and_macro_f1_by_hand():
    assert (
        confusion_matrix(pred=np.array(PRED), target=np.array(TRUE), num_classes=4).tolist() == CM
    )
    s = classification_scores(pred=np.array(PRED), target=np.array(TRUE))
    assert s.labels == [0, 1, 2]
    assert s.per_class_f1 == pytest.approx(F1)
    assert s.macro_f1 == pytest.approx((0.8 + 0.5 + 0.75) / 3)
    assert s.accuracy == pytest.approx(6 / 9)
    perfect = classification_scores(pred=np.array(TRUE), target=np.array(TRUE))
    assert perfect.macro_f1 == 1.0 and perfect.accuracy == 1.0
    with pytest.raises(ValueError, match="class ids"):
        confusion_matrix(pred=np.array([0, 5]), target=np.array([0, 1]), num_classes=3)


def _record(method, scene, *, cat=0, pred=None, chamfer=None, fscore=None, obs=2.0):
    return ScenePerception(
        method=method,
        scene=scene,
        object_id=f"o{scene}",
        category=f"c{cat}",
        category_id=cat,
        completion="GSP" if chamfer is not None else "",
        chamfer_cm=chamfer,
        accuracy_cm=chamfer,
        completeness_cm=chamfer,
        fscore=fscore,
        observed_points=100,
        observed_chamfer_cm=obs + scene,
        observed_accuracy_cm=0.1,
        observed_completeness_cm=2 * (obs + scene) - 0.1,
        observed_fscore=0.4,
        predicted_category_id=pred,
        union_chamfer_cm=None if chamfer is None else 0.25 * chamfer,
        union_accuracy_cm=None if chamfer is None else 0.25 * chamfer,
        union_completeness_cm=None if chamfer is None else 0.25 * chamfer,
        union_fscore=None if chamfer is None else 0.9,
    )


def test_summary_rows_markdown_and_shard_files(tmp_path):
    records = [
        _record("ours", i, cat=t, pred=p, chamfer=0.5 + i, fscore=0.8)
        for i, (p, t) in enumerate(zip(PRED, TRUE, strict=True))
    ]
    records += [_record("gc", i, cat=t) for i, t in enumerate(TRUE)]
    rows = summarize_perception(records)
    assert list(rows) == [OBSERVED_ROW, "ours", "ours (input ∪ GSP)", "gc"]
    both = rows["ours (input ∪ GSP)"]
    assert both.chamfer_cm == pytest.approx(0.25 * 4.5) and both.fscore == pytest.approx(0.9)
    assert both.completion == "input ∪ GSP" and math.isnan(both.gcp_macro_f1)
    obs = rows[OBSERVED_ROW]
    assert obs.num_scenes == 9 and obs.chamfer_cm == pytest.approx(2.0 + 4.0)  # 2 + mean(0..8)
    ours = rows["ours"]
    assert ours.chamfer_cm == pytest.approx(0.5 + 4.0) and ours.fscore == pytest.approx(0.8)
    assert ours.gcp_macro_f1 == pytest.approx((0.8 + 0.5 + 0.75) / 3)
    assert ours.gcp_accuracy_percent == pytest.approx(100 * 6 / 9)
    assert ours.gcp_per_category_f1 == pytest.approx({"c0": 0.8, "c1": 0.5, "c2": 0.75})
    gc = rows["gc"]
    assert math.isnan(gc.chamfer_cm) and math.isnan(gc.gcp_macro_f1) and gc.gcp_scenes == 0
    text = perception_markdown(rows)
    gc_line = next(line for line in text.splitlines() if line.startswith("| gc |"))
    assert gc_line.count("–") == 7  # completion, 4 distances / F, 2 GCP cells
    assert "| ours | GSP | 4.500 |" in text
    out = perception_outputs(records)
    assert out.summary["protocol"]["surface_points"] == perception.SURFACE_POINTS
    assert len(out.summary["scenes"]) == len(records)

    # Shards: each writes its scenes; the merge restores the unsharded order.
    evens = [r for r in records if r.scene % 2 == 0]
    odds = [r for r in records if r.scene % 2 == 1]
    write_perception_json(perception_shard_path(tmp_path, (0, 2)), evens)
    write_perception_json(perception_shard_path(tmp_path, (1, 2)), odds)
    merged = merge_perception_shards(tmp_path, 2)
    assert merged == records
    assert perception_markdown(summarize_perception(merged)) == text


def test_evaluate_model_scores_the_heads_outputs_it_sampled_with():
    """The evaluation hook: one record per scene, scored on the very GSP output and GCP logits
    of the model's forward pass (recomputed here through ``sampling_context``)."""
    from s2hgrasp.evaluation.run import EvalOptions, evaluate_model
    from s2hgrasp.evaluation.scenes import EvalScene
    from s2hgrasp.guidance.config import GuidanceConfig
    from s2hgrasp.models.s2hgrasp_net import build_model
    from s2hgrasp.models.synthetic import tiny_model_config
    from s2hgrasp.sampling import SamplingConfig

    torch.manual_seed(0)
    model = build_model(tiny_model_config(denoiser_layers=1, num_categories=3)).eval()
    boxes = _BoxScenes()
    surf = SurfaceSamples(scene_set=boxes, count=1000)
    pose = _pose()
    target = surf.camera_points(scenes=[SimpleNamespace(object_id="box/b0", object_pose=pose)])[0]
    rng = np.random.default_rng(0)
    scenes = []
    for i in range(2):
        obj = target[rng.choice(len(target), 200, replace=False)]
        table = np.c_[rng.uniform(-0.2, 0.2, (200, 2)) + pose[:2, 3], np.full(200, 0.66)]
        scenes.append(
            EvalScene(
                scene=i,
                points=np.concatenate([obj, table]).astype(np.float32),
                point_labels=np.r_[np.ones(200), np.zeros(200)].astype(np.uint8),
                table_plane=np.array([0.0, 0.0, -1.0, 0.655]),
                object_pose=pose,
                object_id="box/b0",
                category="box",
                pose_id=0,
                view_id=i,
                hand=None,
                category_id=2,
            )
        )
    collector = PerceptionCollector(method="ours", surface=surf)
    options = EvalOptions(
        samples=1,
        sampling=SamplingConfig(steps=2, guidance=GuidanceConfig(mode="none")),
        metrics=("penetration_depth",),
        workers=1,
        progress=False,
    )
    evaluate_model(
        method="ours",
        model=model,
        scene_set=boxes,
        options=options,
        batches=[(0, scenes)],
        perception=collector,
    )
    assert [r.scene for r in collector.records] == [0, 1]
    points = torch.as_tensor(np.stack([s.points for s in scenes]))
    ctx = model.sampling_context(points, num_grasps=1)
    expect = completion_scores(pred=ctx.completion, target=np.stack([target, target]))
    for i, r in enumerate(collector.records):
        assert r.completion == "GSP" and r.category_id == 2
        assert r.chamfer_cm == pytest.approx(100 * expect.chamfer[i], rel=1e-4)
        assert r.fscore == pytest.approx(expect.fscore[i], abs=1e-6)
        assert r.predicted_category_id == int(ctx.category_logits[i].argmax())
        assert r.observed_points == 200 and r.observed_accuracy_cm == pytest.approx(0, abs=1e-4)
