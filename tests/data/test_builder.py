"""The build pipeline: geometry of the stored samples, annotations, resume and sharding."""

import copy
import json
from pathlib import Path

import numpy as np
import pytest
import torch
from data_fixtures import tiny_config
from scipy.spatial.transform import Rotation

from s2hgrasp.data.annotate import choose_grasp, grasp_closeness, hand_vertices
from s2hgrasp.data.builder import build_dataset, sample_cloud
from s2hgrasp.data.config import CloudConfig
from s2hgrasp.data.storage import open_dataset
from s2hgrasp.geometry import MeshQuery
from s2hgrasp.grasps.io import grasp_path, load_grasps
from s2hgrasp.hand.params import transform_hand_params
from s2hgrasp.scenes.cameras import CameraIntrinsics
from s2hgrasp.scenes.raycast import LABEL_NONE, LABEL_OBJECT, LABEL_TABLE, DepthRender
from s2hgrasp.sharding import Shard


def _inverse(T):
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


def test_build_counts_and_card(built, boxes):
    cfg, result = built
    assert result.units_total == len(boxes) * 2 and result.built == result.units_total
    card = result.card
    assert card is not None and card.objects == 3 and card.categories == 2
    assert card.views_per_scene == 12
    dropped = sum(card.dropped_scenes.values())
    assert card.scenes_kept + dropped == card.scenes_total
    kept_views = card.scenes_kept * 12 - sum(card.dropped_views.values())
    assert card.samples == kept_views > 0
    on_disk = json.loads((Path(cfg.out) / "card.json").read_text())
    assert on_disk["samples"] == card.samples


def test_points_lie_on_the_posed_mesh_and_the_table(built, boxes):
    cfg, _ = built
    store = open_dataset(cfg.out)
    f = store.fields
    queries = {i: MeshQuery(o.vertices, o.faces) for i, o in enumerate(boxes)}
    for s in range(len(store)):
        pts = np.asarray(f["points"][s], dtype=np.float64)
        lab = np.asarray(f["point_labels"][s])
        assert set(np.unique(lab)) == {0, 1}
        assert (lab == 1).sum() == cfg.cloud.object_points and (
            lab == 0
        ).sum() == cfg.cloud.table_points
        pose = f["object_pose"][s].astype(np.float64)
        in_object = (pts[lab == 1] - pose[:3, 3]) @ pose[:3, :3]
        assert queries[int(f["object_index"][s])].distance(in_object).max() <= 1e-3
        plane = f["table_plane"][s].astype(np.float64)
        assert np.linalg.norm(plane[:3]) == pytest.approx(1.0, abs=1e-6)
        assert np.abs(pts[lab == 0] @ plane[:3] + plane[3]).max() <= 1e-3
        # The plane agrees with the extrinsic: table points have world z = 0.
        E = f["extrinsic"][s].astype(np.float64)
        world = (pts[lab == 0] - E[:3, 3]) @ E[:3, :3]
        assert np.abs(world[:, 2]).max() <= 1e-3
        assert np.abs(world[:, :2]).max() <= cfg.table_size / 2 + 1e-3
        # Through object_pose and the extrinsic, the object rests on the table top.
        v = boxes[int(f["object_index"][s])].vertices
        vw = (v @ pose[:3, :3].T + pose[:3, 3] - E[:3, 3]) @ E[:3, :3]
        assert vw[:, 2].min() == pytest.approx(0.0, abs=1e-5)


def test_full_points_on_the_surface_in_the_camera_frame(built, boxes):
    from s2hgrasp.data.dataset import S2HGDataset

    cfg, _ = built
    ds = S2HGDataset(root=cfg.out)
    for i in range(0, len(ds), 7):
        s = ds[i]
        pose = s.object_pose.double().numpy()
        full = s.object_points_full.double().numpy()
        assert full.shape == (cfg.cloud.full_points, 3)
        obj = boxes[ds.object_ids.index(s.object_id)]
        in_object = (full - pose[:3, 3]) @ pose[:3, :3]
        assert MeshQuery(obj.vertices, obj.faces).distance(in_object).max() <= 1e-5


def test_stored_grasp_maps_back_to_the_source_grasp(built, boxes, hand):
    cfg, _ = built
    store = open_dataset(cfg.out)
    f = store.fields
    hand64 = copy.deepcopy(hand).double()
    for s in range(0, len(store), 5):
        obj = boxes[int(f["object_index"][s])]
        source = load_grasps(grasp_path(cfg.grasps, obj.object_id)).hand[int(f["grasp_index"][s])]
        inv = _inverse(f["object_pose"][s].astype(np.float64))
        back = transform_hand_params(
            torch.as_tensor(f["hand"][s][None].copy(), dtype=torch.float64),
            rotation=torch.as_tensor(inv[None, :3, :3]),
            translation=torch.as_tensor(inv[None, :3, 3]),
            hand=hand64,
        )[0].numpy()
        np.testing.assert_allclose(back[:55], source[:55], atol=1e-6)  # β, θ untouched
        np.testing.assert_allclose(back[58:], source[58:], atol=1e-5)  # T
        Rb = Rotation.from_rotvec(back[55:58]).as_matrix()
        Rs = Rotation.from_rotvec(source[55:58]).as_matrix()
        np.testing.assert_allclose(Rb, Rs, atol=1e-5)


def test_annotation_is_the_closest_grasp_clear_of_the_table(built, boxes, hand):
    cfg, _ = built
    store = open_dataset(cfg.out)
    f = store.fields
    seen = set()
    for s in range(len(store)):
        key = (int(f["object_index"][s]), int(f["pose_id"][s]))
        if key in seen:
            continue
        seen.add(key)
        obj = boxes[key[0]]
        H = load_grasps(grasp_path(cfg.grasps, obj.object_id)).hand
        verts = hand_vertices(hand=hand, params=H)
        close = grasp_closeness(
            vertices=verts,
            contact_ids=hand.contact_vertex_ids.numpy(),
            query=MeshQuery(obj.vertices, obj.faces),
        )
        E = f["extrinsic"][s].astype(np.float64)
        world_pose = _inverse(E) @ f["object_pose"][s].astype(np.float64)
        c = choose_grasp(
            vertices=verts,
            closeness=close,
            rotation=world_pose[:3, :3],
            translation=world_pose[:3, 3],
            table_clearance=cfg.table_clearance,
        )
        assert c.index == int(f["grasp_index"][s])
        # The camera-frame hand stays clear of the camera-frame table plane.
        cam_verts = hand_vertices(hand=hand, params=f["hand"][s][None])[0]
        plane = f["table_plane"][s].astype(np.float64)
        assert (cam_verts @ plane[:3] + plane[3]).min() >= cfg.table_clearance - 1e-4


def _arrays(root):
    out = {}
    for p in sorted((root / "samples").glob("*.npy")) + sorted((root / "objects").glob("*.npy")):
        out[p.name] = np.load(p)
    for p in sorted((root / "splits").glob("*.json")) + [root / "card.json"]:
        out[p.name] = p.read_text()
    return out


def _assert_same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], str):
            assert a[k] == b[k], k
        else:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_shards_union_equals_unsharded_build(tmp_path, built, boxes, grasp_dir, hand, hand_spec):
    cfg, _ = built
    sharded = tiny_config(out=tmp_path / "sharded", grasp_dir=grasp_dir, hand_spec=hand_spec)
    r0 = build_dataset(config=sharded, objects=boxes, hand=hand, progress=False, shard=Shard(0, 2))
    assert r0.card is None and r0.units_mine == 3  # units 0, 2, 4 of 6
    assert not (tmp_path / "sharded" / "index.json").exists()
    r1 = build_dataset(config=sharded, objects=boxes, hand=hand, progress=False, shard=Shard(1, 2))
    assert r1.card is not None and r1.units_mine == 3
    _assert_same(_arrays(Path(cfg.out)), _arrays(tmp_path / "sharded"))


class _Killed(Exception):
    pass


def test_resume_after_a_kill_gives_the_same_dataset(
    tmp_path, built, boxes, grasp_dir, hand, hand_spec
):
    cfg, _ = built
    resumed = tiny_config(out=tmp_path / "resumed", grasp_dir=grasp_dir, hand_spec=hand_spec)
    done = []

    def kill_after_two(i, p):
        done.append((i, p))
        if len(done) == 2:
            raise _Killed

    with pytest.raises(_Killed):
        build_dataset(
            config=resumed, objects=boxes, hand=hand, progress=False, on_unit_done=kill_after_two
        )
    assert len(list((tmp_path / "resumed" / "units").glob("*.npz"))) == 2
    assert not list((tmp_path / "resumed" / "units").glob(".*"))  # no half-written files
    again = build_dataset(config=resumed, objects=boxes, hand=hand, progress=False)
    assert again.skipped == 2 and again.built == 4
    _assert_same(_arrays(Path(cfg.out)), _arrays(tmp_path / "resumed"))
    # A third run has nothing to do and rewrites identical files (finalize is idempotent).
    third = build_dataset(config=resumed, objects=boxes, hand=hand, progress=False)
    assert third.built == 0 and third.views_rendered == 0
    _assert_same(_arrays(Path(cfg.out)), _arrays(tmp_path / "resumed"))


def test_a_different_config_in_the_same_folder_is_refused(built, boxes, grasp_dir, hand, hand_spec):
    cfg, _ = built
    other = tiny_config(out=cfg.out, grasp_dir=grasp_dir, hand_spec=hand_spec, extra=["seed=7"])
    with pytest.raises(ValueError, match="other options"):
        build_dataset(config=other, objects=boxes, hand=hand, progress=False)


def test_missing_grasps_error_or_drop(tmp_path, boxes, grasp_dir, hand, hand_spec):
    empty = tmp_path / "no_grasps"
    empty.mkdir()
    cfg = tiny_config(out=tmp_path / "a", grasp_dir=empty, hand_spec=hand_spec)
    with pytest.raises(ValueError, match="no grasp file for box_0000"):
        build_dataset(config=cfg, objects=boxes[:1], hand=hand, progress=False)
    cfg = tiny_config(
        out=tmp_path / "b", grasp_dir=empty, hand_spec=hand_spec, extra=["missing_grasps=drop"]
    )
    r = build_dataset(config=cfg, objects=boxes[:1], hand=hand, progress=False)
    assert r.card.samples == 0 and r.card.dropped_scenes == {"missing_grasp_file": 2}


def test_scenes_without_a_valid_grasp_are_dropped_and_counted(
    tmp_path, boxes, grasp_dir, hand, hand_spec
):
    # A clearance larger than any hand-to-table gap rejects every grasp.
    cfg = tiny_config(
        out=tmp_path / "c", grasp_dir=grasp_dir, hand_spec=hand_spec, extra=["table_clearance=1.0"]
    )
    r = build_dataset(config=cfg, objects=boxes[:1], hand=hand, progress=False)
    assert r.card.samples == 0 and r.card.dropped_scenes == {"no_valid_grasp": 2}
    assert r.card.touching_table_share == 1.0


def _render(n_object, n_table, shape=(40, 50)):
    labels = np.full(shape, LABEL_NONE, dtype=np.uint8).reshape(-1)
    labels[:n_object] = LABEL_OBJECT
    labels[n_object : n_object + n_table] = LABEL_TABLE
    depth = np.where(labels == LABEL_NONE, np.inf, 0.5).astype(np.float32)
    return DepthRender(depth=depth.reshape(shape), labels=labels.reshape(shape))


def test_cloud_rule_for_sparse_views():
    intr = CameraIntrinsics.from_fov(width=50, height=40, hfov_deg=60.0)
    cloud = CloudConfig(
        object_points=100, table_points=80, min_object_pixels=20, min_table_pixels=10
    )
    rng = np.random.default_rng(0)
    v = sample_cloud(render=_render(19, 500), intrinsics=intr, cloud=cloud, rng=rng)
    assert v.points is None and v.drop_reason == "too_few_object_points"
    v = sample_cloud(render=_render(500, 9), intrinsics=intr, cloud=cloud, rng=rng)
    assert v.drop_reason == "too_few_table_points"
    # 30 object pixels < 100 wanted: all 30 used, the rest repeats; 500 table pixels: no repeats.
    v = sample_cloud(render=_render(30, 500), intrinsics=intr, cloud=cloud, rng=rng)
    assert v.points.shape == (180, 3) and v.points.dtype == np.float32
    obj = v.points[v.labels == LABEL_OBJECT]
    tab = v.points[v.labels == LABEL_TABLE]
    assert len(obj) == 100 and len(np.unique(obj, axis=0)) == 30
    assert len(tab) == 80 and len(np.unique(tab, axis=0)) == 80
    assert v.labels[:100].sum() < 100  # shuffled: the object points are not all first
