"""Grasp files, resumable / shardable runs, the CLI's error path, and the annotation importer."""

from __future__ import annotations

import json
import pickle
import runpy
from pathlib import Path

import numpy as np
import pytest

from s2hgrasp.grasps.importer import AnnotationError, mano_to_vector, read_annotations
from s2hgrasp.grasps.io import GraspSet, grasp_path, iter_grasp_files, load_grasps, save_grasps
from s2hgrasp.grasps.pipeline import run_import, run_synthesis
from s2hgrasp.objects import make_object

ROOT = Path(__file__).resolve().parents[2]


def _set(k: int, object_id: str = "mug_0000") -> GraspSet:
    rng = np.random.default_rng(k)
    return GraspSet(
        hand=rng.normal(size=(k, 61)),
        hand_model="open",
        object_id=object_id,
        category="mug",
        seed=3,
        penetration_depth_cm=rng.random(k),
        penetration_volume_cm3=rng.random(k),
        displacement_cm=rng.random(k),
        contact=np.ones(k, bool),
        fingers_in_contact=np.full(k, 4),
        attempted=64,
    )


def test_grasp_file_round_trip_and_errors(tmp_path):
    g = _set(5)
    path = grasp_path(tmp_path, g.object_id)
    save_grasps(path, g)
    back = load_grasps(path)
    np.testing.assert_array_equal(back.hand, g.hand.astype(np.float32))
    assert back.hand.dtype == np.float32 and back.hand.shape == (5, 61)
    assert (back.object_id, back.category, back.seed, back.attempted) == ("mug_0000", "mug", 3, 64)
    np.testing.assert_array_equal(back.fingers_in_contact, g.fingers_in_contact)
    assert [p.name for p in tmp_path.iterdir()] == ["mug_0000.npz"]  # no temporary left
    empty = _set(0, "cup_0001")
    save_grasps(grasp_path(tmp_path, "cup_0001"), empty)
    assert len(load_grasps(grasp_path(tmp_path, "cup_0001"))) == 0
    np.savez(tmp_path / "bad.npz", hand=np.zeros((2, 60)))
    with pytest.raises(ValueError, match="lacks"):
        load_grasps(tmp_path / "bad.npz")
    with pytest.raises(ValueError, match="rows"):
        GraspSet(**{**vars(_set(3)), "contact": np.ones(2, bool)})


def _arrays(path: Path) -> dict[str, np.ndarray]:
    with np.load(path) as data:
        return {k: data[k] for k in data.files}


def test_resume_after_interruption_gives_the_same_files(tmp_path, fast_cfg):
    objects = [make_object("apple", 1), make_object("can", 1)]
    full, resumed = tmp_path / "full", tmp_path / "resumed"
    a = run_synthesis(objects=objects, out_dir=full, per_object=2, cfg=fast_cfg, progress=False)
    assert (a.done, a.skipped) == (2, 0) and a.kept == sum(
        len(load_grasps(p)) for p in iter_grasp_files(full)
    )
    # An interrupted run: the first object finished, the second killed mid-write (a stale
    # temporary file of atomic_path is left behind).
    run_synthesis(objects=objects[:1], out_dir=resumed, per_object=2, cfg=fast_cfg, progress=False)
    (resumed / ".can_0001.x1y2.tmp.npz").write_bytes(b"half a file")
    b = run_synthesis(objects=objects, out_dir=resumed, per_object=2, cfg=fast_cfg, progress=False)
    assert (b.done, b.skipped, b.objects) == (1, 1, 2)
    assert [p.name for p in iter_grasp_files(resumed)] == ["apple_0001.npz", "can_0001.npz"]
    for name in ("apple_0001.npz", "can_0001.npz"):
        x, y = _arrays(full / name), _arrays(resumed / name)
        assert x.keys() == y.keys()
        for k in x:
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)
    # A different config into the same folder is refused.
    other = type(fast_cfg)(**{**vars(fast_cfg), "seed": 1})
    with pytest.raises(ValueError, match="different config"):
        run_synthesis(objects=objects, out_dir=resumed, per_object=2, cfg=other, progress=False)


def test_cli_bad_input_is_one_line(tmp_path, capsys):
    main = runpy.run_path(str(ROOT / "scripts" / "synthesize_grasps.py"), run_name="cli")["main"]
    base = ["--objects", "procedural:mug:0", "--out", str(tmp_path)]
    assert main([*base, "--shard", "3/2"]) == 2
    err = capsys.readouterr().err
    assert err.strip().count("\n") == 0 and "shard" in err
    assert main([*base, "no_such_key=1"]) == 2
    err = capsys.readouterr().err
    assert "no_such_key" in err and err.strip().count("\n") == 0
    assert main(["--objects", "procedural:no_such_category:0", "--out", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith("synthesize_grasps.py: error: ")


def test_mano_vector_layout_and_units():
    pose = np.arange(48, dtype=float) / 100
    g = {"pose": pose.tolist(), "shape": [0.5] * 10, "trans": [10.0, -20.0, 30.0]}
    h = mano_to_vector(grasp=g, unit_scale=1e-3, where="t")
    np.testing.assert_allclose(h[:10], 0.5)
    np.testing.assert_allclose(h[10:55], pose[3:])
    np.testing.assert_allclose(h[55:58], pose[:3])
    np.testing.assert_allclose(h[58:], [0.01, -0.02, 0.03])
    split = {"global_orient": pose[:3], "hand_pose": pose[3:], "transl": [0, 0, 0]}
    np.testing.assert_allclose(
        mano_to_vector(grasp=split, unit_scale=1.0, where="t")[10:58],
        np.concatenate([pose[3:], pose[:3]]),
    )
    with pytest.raises(AnnotationError, match="trans"):
        mano_to_vector(grasp={"pose": pose.tolist()}, unit_scale=1.0, where="t")
    with pytest.raises(AnnotationError, match="48"):
        mano_to_vector(grasp={"pose": [0.0] * 47, "trans": [0, 0, 0]}, unit_scale=1.0, where="t")


class _Evil:
    def __reduce__(self):
        return (print, ("pwned",))


def test_annotation_files_folder_json_and_safe_pickle(tmp_path):
    g = {"pose": [0.0] * 48, "trans": [1.0, 2.0, 3.0]}
    folder = tmp_path / "ann"
    folder.mkdir()
    (folder / "mug_0000.json").write_text(json.dumps({"units": "mm", "grasps": [g, g]}))
    (folder / "cup_0000.pkl").write_bytes(pickle.dumps([{k: np.asarray(v) for k, v in g.items()}]))
    ann = read_annotations(path=folder)
    assert ann.hands["mug_0000"].shape == (2, 61)
    np.testing.assert_allclose(ann.hands["mug_0000"][0, 58:], [0.001, 0.002, 0.003])
    np.testing.assert_allclose(ann.hands["cup_0000"][0, 58:], [1.0, 2.0, 3.0])
    (tmp_path / "evil.pkl").write_bytes(pickle.dumps({"mug_0000": [_Evil()]}))
    with pytest.raises(AnnotationError, match="not allowed"):
        read_annotations(path=tmp_path / "evil.pkl")
    (tmp_path / "bad.json").write_text(json.dumps({"mug_0000": {"units": "inch", "grasps": []}}))
    with pytest.raises(AnnotationError, match="units"):
        read_annotations(path=tmp_path / "bad.json")


def test_import_filters_annotations_like_synthesis(tmp_path, synth, scorer, fast_cfg):
    obj = make_object("can", 0)
    good = synth.synthesize_object(obj=obj, per_object=2, scorer=scorer).grasps
    assert len(good) >= 1
    grasps = []
    for h in good.hand.astype(np.float64):
        grasps.append(
            {
                "pose": np.concatenate([h[55:58], h[10:55]]).tolist(),
                "shape": h[:10].tolist(),
                "trans": (h[58:] * 1000).tolist(),
            }
        )
    far = dict(grasps[0], trans=[t + 1000.0 for t in grasps[0]["trans"]])  # 1 m away
    path = tmp_path / "oakink.json"
    path.write_text(json.dumps({obj.object_id: [*grasps, far]}))
    summary = run_import(
        annotations=path,
        objects=[obj],
        out_dir=tmp_path / "out",
        cfg=fast_cfg,
        units="mm",
        progress=False,
    )
    assert (summary.attempted, summary.kept) == (len(good) + 1, len(good))
    got = load_grasps(grasp_path(tmp_path / "out", obj.object_id))
    np.testing.assert_allclose(got.hand, good.hand, atol=1e-6)
    np.testing.assert_allclose(got.penetration_volume_cm3, good.penetration_volume_cm3)
    assert got.source.startswith("imported:")
    with pytest.raises(AnnotationError, match="unknown objects"):
        run_import(
            annotations=path,
            objects=[make_object("mug", 0)],
            out_dir=tmp_path / "o2",
            cfg=fast_cfg,
            progress=False,
        )


def test_contact_sheet_picks_round_robin_per_category():
    from s2hgrasp.grasps.sheet import pick_grasps

    a, b, c = _set(3, "mug_0000"), _set(1, "mug_0001"), _set(0, "mug_0002")
    d = GraspSet(**{**vars(_set(2, "cup_0000")), "category": "cup"})
    picked = pick_grasps(sets=[a, b, c, d], per_category=3)
    assert [(s.object_id, i) for s, i in picked] == [
        ("cup_0000", 0),
        ("cup_0000", 1),
        ("mug_0000", 0),
        ("mug_0001", 0),
        ("mug_0000", 1),
    ]
