"""Object specs: procedural and folder forms, ordering, and one-line errors for bad specs."""

from __future__ import annotations

import shutil
from pathlib import Path

import pybullet_data
import pytest

from s2hgrasp.objects import CATEGORIES, iter_objects, make_object, parse_object_spec
from s2hgrasp.objects.spec import parse_seeds


def test_procedural_all_with_range() -> None:
    spec = parse_object_spec("procedural:all:0-4")
    assert spec.kind == "procedural"
    assert spec.categories == CATEGORIES and spec.seeds == (0, 1, 2, 3, 4)


def test_procedural_list_yields_category_major_objects() -> None:
    objs = list(iter_objects("procedural:mug,cup:0,1,7"))
    assert [o.object_id for o in objs] == [
        "mug_0000",
        "mug_0001",
        "mug_0007",
        "cup_0000",
        "cup_0001",
        "cup_0007",
    ]
    assert objs[2].content_hash() == make_object("mug", 7).content_hash()


def test_seed_lists() -> None:
    assert parse_seeds("3") == (3,)
    assert parse_seeds("2,0-1, 5") == (2, 0, 1, 5)
    assert parse_seeds("1,1,0-2") == (1, 0, 2)  # duplicates dropped, first order kept


def test_folder_spec_with_units(tmp_path: Path) -> None:
    root = tmp_path / "shelf"
    (root / "cube").mkdir(parents=True)
    shutil.copyfile(Path(pybullet_data.getDataPath()) / "cube.obj", root / "cube" / "c.obj")
    (obj,) = iter_objects(f"folder:{root}:units=cm")
    assert obj.object_id == "cube/c"
    assert obj.extents.max() == pytest.approx(0.01)
    (bare,) = iter_objects(f"{root}:units=cm")  # a bare path works too
    assert bare.content_hash() == obj.content_hash()
    (obj2,) = iter_objects(f"folder:{root}", units="cm")  # keyword form
    assert obj2.extents.max() == pytest.approx(0.01)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("", "empty object spec"),
        ("procedural:mugg:0", "unknown object category 'mugg'"),
        ("procedural:mug,spoon,fork:0", "unknown object categories 'spoon', 'fork'"),
        ("procedural:mug:", "expected procedural:CATEGORIES:SEEDS"),
        ("procedural:mug", "expected procedural:CATEGORIES:SEEDS"),
        ("procedural:mug:0:1", "expected procedural:CATEGORIES:SEEDS"),
        ("procedural:mug:3-1", "bad seed range '3-1'"),
        ("procedural:mug:-2", "bad seed"),
        ("procedural:mug:a", "bad seed 'a'"),
        ("procedural::0", "expected procedural:CATEGORIES:SEEDS"),
        ("/no/such/folder", "neither procedural:CATEGORIES:SEEDS nor an existing folder"),
        ("folder:.:units=km", "bad units 'km'"),
    ],
)
def test_bad_specs_raise_one_line_value_error(spec: str, message: str) -> None:
    with pytest.raises(ValueError, match=message) as info:
        iter_objects(spec)  # raises at the call, before any iteration
    assert "\n" not in str(info.value)
