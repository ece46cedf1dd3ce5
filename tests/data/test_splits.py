"""View-S2HGD and Object-S2HGD: disjointness, stratification, determinism, files."""

import dataclasses

import numpy as np
import pytest

from s2hgrasp.data.splits import load_split, object_split, save_split, view_split


@dataclasses.dataclass
class Obj:
    object_id: str
    category: str


def _table(counts):
    """Objects per category, and samples: every object has 10 poses × 3 views."""
    objects = [Obj(f"{c}_{i:04d}", c) for c, n in counts.items() for i in range(n)]
    obj_index = np.repeat(np.arange(len(objects)), 30)
    pose_id = np.tile(np.repeat(np.arange(10), 3), len(objects))
    return objects, obj_index, pose_id


def test_view_split_holds_out_whole_poses_of_seen_objects():
    objects, oi, pid = _table({"mug": 3, "cup": 2})
    s = view_split(object_index=oi, pose_id=pid, objects=objects, seed=0, test_fraction=0.2)
    assert len(s.train) + len(s.test) == len(oi)
    assert np.intersect1d(s.train, s.test).size == 0
    train_scenes = set(zip(oi[s.train], pid[s.train], strict=True))
    test_scenes = set(zip(oi[s.test], pid[s.test], strict=True))
    assert not train_scenes & test_scenes  # a test view never shares its pose with training
    assert set(oi[s.test]) == set(oi[s.train]) == set(range(5))  # same objects on both sides
    for i in range(5):
        assert len({p for o, p in test_scenes if o == i}) == 2  # 20% of 10 poses
    again = view_split(object_index=oi, pose_id=pid, objects=objects, seed=0, test_fraction=0.2)
    np.testing.assert_array_equal(s.test, again.test)
    other = view_split(object_index=oi, pose_id=pid, objects=objects, seed=1, test_fraction=0.2)
    assert not np.array_equal(s.test, other.test)


def test_object_split_is_stratified_and_disjoint():
    objects, oi, pid = _table({"mug": 10, "cup": 5, "bowl": 1})
    s = object_split(object_index=oi, objects=objects, seed=3, test_fraction=0.2)
    test_objs = set(oi[s.test])
    assert not test_objs & set(oi[s.train])
    held = [objects[i] for i in test_objs]
    assert sorted(o.object_id for o in held) == s.test_objects
    per_cat = {c: sum(o.category == c for o in held) for c in ("mug", "cup", "bowl")}
    assert per_cat == {"mug": 2, "cup": 1, "bowl": 0}  # a lone object stays in training
    assert len(s.train) + len(s.test) == len(oi)


def test_object_split_does_not_depend_on_object_order():
    objects, oi, _ = _table({"mug": 6, "cup": 4})
    s = object_split(object_index=oi, objects=objects, seed=0, test_fraction=0.3)
    perm = np.random.default_rng(0).permutation(len(objects))
    shuffled = [objects[i] for i in perm]
    # Sample k belonged to objects[oi[k]]; in the shuffled table that object is at inv[oi[k]].
    inv = np.argsort(perm)
    s2 = object_split(object_index=inv[oi], objects=shuffled, seed=0, test_fraction=0.3)
    assert s.test_objects == s2.test_objects


def test_split_files_round_trip(tmp_path):
    objects, oi, pid = _table({"mug": 2})
    s = view_split(object_index=oi, pose_id=pid, objects=objects, seed=0, test_fraction=0.5)
    save_split(tmp_path / "v.json", s)
    back = load_split(tmp_path / "v.json")
    np.testing.assert_array_equal(back.train, s.train)
    np.testing.assert_array_equal(back.test, s.test)
    assert back.test_objects == s.test_objects and back.name == "view_s2hgd"
    (tmp_path / "bad.json").write_text("{}")
    with pytest.raises(ValueError, match="malformed"):
        load_split(tmp_path / "bad.json")
