"""score_grasp / score_grasps / summarize: batching, frames, subsets, errors."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh
from metric_shapes import box, sphere
from scipy.spatial.transform import Rotation

from s2hgrasp.metrics import GraspMetrics, score_grasp, score_grasps, summarize


def _grasps():
    """Six hands (spheres touching / pressing / far) on two objects, interleaved."""
    objs = [box((0.08, 0.06, 0.1)), trimesh.creation.cylinder(radius=0.03, height=0.1)]
    hand = sphere(0.025, subdivisions=3)
    offsets = [(0.06, 0, 0), (0, 0.05, 0.02), (0.3, 0, 0), (0.045, 0, 0), (0, 0, 0.07), (0, 0, 0.3)]
    hands = np.stack([hand.vertices + np.asarray(o) for o in offsets])
    return hands, hand.faces, [objs[i % 2] for i in range(len(offsets))]


def test_workers_give_the_same_results_in_input_order():
    hands, faces, objects = _grasps()
    plane = [0.0, 0.0, 1.0, 0.05]
    labels = np.zeros(hands.shape[1], dtype=np.int64)
    batch = score_grasps(
        hand_vertices=hands,
        hand_faces=faces,
        objects=objects,
        plane=plane,
        vertex_finger=labels,
        workers=2,
        chunk_size=2,
        progress=False,
    )
    single = [
        score_grasp(hand_vertices=h, hand_faces=faces, obj=o, plane=plane, vertex_finger=labels)
        for h, o in zip(hands, objects, strict=True)
    ]
    assert len(batch) == len(single)
    for b, s in zip(batch, single, strict=True):
        for field in dataclasses.fields(GraspMetrics):
            assert getattr(b, field.name) == pytest.approx(getattr(s, field.name), abs=1e-9)
    assert [m.contact for m in batch] == [True, True, False, True, True, False]


def test_object_pose_maps_the_scene_frame_into_the_object_frame():
    obj = box((0.08, 0.06, 0.1))
    hand = sphere(0.03, centre=(0.067, 0.01, 0.0), subdivisions=3)  # 3 mm into the side
    plane_obj = np.array([0.0, 0.0, 1.0, 0.05])  # table under the object, normal +z
    local = score_grasp(
        hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, plane=plane_obj
    )

    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_euler("xyz", [0.4, -1.1, 2.0]).as_matrix()
    pose[:3, 3] = [0.2, -0.1, 0.8]
    hand_scene = hand.vertices @ pose[:3, :3].T + pose[:3, 3]
    n = pose[:3, :3] @ plane_obj[:3]
    plane_scene = np.concatenate([n, [plane_obj[3] - n @ pose[:3, 3]]])
    scene = score_grasp(
        hand_vertices=hand_scene,
        hand_faces=hand.faces,
        obj=obj,
        plane=plane_scene,
        object_pose=pose,
    )
    for field in dataclasses.fields(GraspMetrics):
        a, b = getattr(local, field.name), getattr(scene, field.name)
        assert a == pytest.approx(b, abs=1e-5), field.name
    assert local.penetration_depth_cm == pytest.approx(0.3, abs=0.01)


def test_metric_subset_and_bad_arguments():
    obj = box((0.1, 0.1, 0.1))
    hand = sphere(0.02, centre=(0.06, 0, 0))
    m = score_grasp(
        hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, metrics=("contact",)
    )
    assert m.contact is True
    assert m.displacement_cm is None and m.penetration_volume_cm3 is None
    assert m.table_penetration_cm is None and m.fingers_in_contact is None
    with pytest.raises(ValueError, match="unknown metrics"):
        score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, metrics="depth")
    with pytest.raises(ValueError, match="hand_vertices"):
        score_grasp(hand_vertices=hand.vertices[:, :2], hand_faces=hand.faces, obj=obj)
    with pytest.raises(ValueError, match="gravity"):
        score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj, gravity=(0, 1))
    with pytest.raises(TypeError, match="vertices"):
        score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj="mug")
    with pytest.raises(ValueError, match="objects"):
        score_grasps(
            hand_vertices=hand.vertices[None], hand_faces=hand.faces, objects=[], progress=False
        )


def test_summarize_matches_numpy():
    rng = np.random.default_rng(0)
    values = rng.uniform(0, 2, size=(5, 5))
    contacts = [True, False, True, True, False]
    ms = [
        GraspMetrics(
            penetration_depth_cm=v[0],
            penetration_volume_cm3=v[1],
            intersection_volume_cm3=v[2],
            displacement_cm=v[3],
            contact=c,
            table_penetration_cm=v[4],
            fingers_in_contact=None,
        )
        for v, c in zip(values, contacts, strict=True)
    ]
    s = summarize(ms)
    assert s["num_grasps"] == 5
    assert s["contact_ratio_percent"] == pytest.approx(60.0)
    assert s["displacement_cm_mean"] == pytest.approx(values[:, 3].mean())
    assert s["displacement_cm_std"] == pytest.approx(values[:, 3].std())
    assert s["penetration_depth_cm_mean"] == pytest.approx(values[:, 0].mean())
    assert math.isnan(s["fingers_in_contact_mean"])
