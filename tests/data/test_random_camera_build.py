"""A build with random cameras (``cameras.distance_range``): each view's camera lies in the
configured distance and elevation ranges of the object, its cloud still lies on the posed mesh
and the table, the cameras are re-derived exactly from (object, pose) as evaluation needs, and
the paper's rings keep the fingerprint that builds made before random cameras have."""

from pathlib import Path

import numpy as np
import pytest
from data_fixtures import tiny_config

from s2hgrasp.config import load_config
from s2hgrasp.data.builder import (
    build_dataset,
    scene_camera_rig,
    scene_resting_pose,
    unit_fingerprint,
)
from s2hgrasp.data.card import format_card
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.data.storage import open_dataset
from s2hgrasp.geometry import MeshQuery

ROOT = Path(__file__).resolve().parents[2]
RANDOM = ["cameras.distance_range=[0.3,0.9]", "cameras.elevation_range_deg=[12,70]"]


@pytest.fixture(scope="module")
def random_build(tmp_path_factory, boxes, grasp_dir, hand, hand_spec):
    cfg = tiny_config(
        out=tmp_path_factory.mktemp("random_cams") / "ds",
        grasp_dir=grasp_dir,
        hand_spec=hand_spec,
        extra=RANDOM,
    )
    result = build_dataset(config=cfg, objects=boxes, hand=hand, progress=False)
    return cfg, result


def test_each_view_camera_lies_in_the_ranges_and_its_cloud_on_the_mesh(random_build, boxes):
    cfg, result = random_build
    store = open_dataset(cfg.out)
    f = store.fields
    assert len(store) > 0
    dists, elevs = [], []
    for s in range(len(store)):
        obj = boxes[int(f["object_index"][s])]
        E = f["extrinsic"][s].astype(np.float64)
        pose = f["object_pose"][s].astype(np.float64)  # object -> camera
        world_to_cam_R, world_to_cam_t = E[:3, :3], E[:3, 3]
        eye = -world_to_cam_R.T @ world_to_cam_t
        cam_v = obj.vertices @ pose[:3, :3].T + pose[:3, 3]
        world_v = (cam_v - world_to_cam_t) @ world_to_cam_R
        assert world_v[:, 2].min() == pytest.approx(0.0, abs=1e-5)  # resting on the table
        target = 0.5 * (world_v.min(axis=0) + world_v.max(axis=0))
        rel = eye - target
        dists.append(np.linalg.norm(rel))
        elevs.append(np.degrees(np.arcsin(rel[2] / dists[-1])))
        pts = np.asarray(f["points"][s], dtype=np.float64)
        lab = np.asarray(f["point_labels"][s])
        in_object = (pts[lab == 1] - pose[:3, 3]) @ pose[:3, :3]
        assert MeshQuery(obj.vertices, obj.faces).distance(in_object).max() <= 1e-3
        plane = f["table_plane"][s].astype(np.float64)
        assert np.abs(pts[lab == 0] @ plane[:3] + plane[3]).max() <= 1e-3
    dists, elevs = np.asarray(dists), np.asarray(elevs)
    assert dists.min() >= 0.3 - 1e-6 and dists.max() <= 0.9 + 1e-6
    assert elevs.min() >= 12.0 - 1e-6 and elevs.max() <= 70.0 + 1e-6
    assert dists.std() > 0.05 and elevs.std() > 5.0
    assert "random distances 0.30-0.90 m" in format_card(result.card)


def test_cameras_are_re_derived_from_object_and_pose(random_build, boxes):
    cfg, _ = random_build
    store = open_dataset(cfg.out)
    f = store.fields
    for s in range(0, len(store), 5):
        obj = boxes[int(f["object_index"][s])]
        pose_id = int(f["pose_id"][s])
        rest = scene_resting_pose(obj=obj, pose_id=pose_id, config=cfg)
        world = obj.vertices @ rest.rotation.T + rest.translation
        rig = scene_camera_rig(
            world_vertices=world, config=cfg, object_id=obj.object_id, pose_id=pose_id
        )
        np.testing.assert_allclose(
            rig.extrinsics[int(f["view_id"][s])], f["extrinsic"][s], atol=1e-6
        )


def test_random_and_ring_cameras_differ_and_rings_keep_the_old_fingerprint(random_build, built):
    ring_cfg, _ = built
    random_cfg, _ = random_build
    assert unit_fingerprint(random_cfg) != unit_fingerprint(ring_cfg)
    # configs/data/medium.yaml's fingerprint as the builder computed it before random cameras
    # existed (data/built/medium_table/build.json of that build): adding the fields must not
    # make such builds look like another configuration.
    medium = load_config(BuildConfig, ROOT / "configs" / "data" / "medium.yaml")
    assert unit_fingerprint(medium) == "f0fa8630591cba94"


@pytest.mark.parametrize(
    "extra, match",
    [
        (["cameras.distance_range=[0.9,0.3]"], "distance_range"),
        (["cameras.distance_range=[0.3,0.9]", "cameras.elevation_range_deg=[10,95]"], "elevation"),
    ],
)
def test_impossible_camera_ranges_are_refused(tmp_path, grasp_dir, hand_spec, extra, match):
    cfg = tiny_config(out=tmp_path / "ds", grasp_dir=grasp_dir, hand_spec=hand_spec, extra=extra)
    with pytest.raises(ValueError, match=match):
        cfg.validate()
