"""Procedural library: closed solids, real-world sizes, topology, orientation, determinism."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest

from s2hgrasp.objects import CATEGORIES, SIZE_RANGES_CM, ObjectMesh, make_object

SEEDS = (0, 1, 2)

# Independent plausibility ranges (cm) for the bounding box (x, y, z) of real objects in the
# canonical frame; wider than the families' design ranges, taken from everyday objects.
PLAUSIBLE_CM = {
    "apple": ((6, 10), (6, 10), (5.5, 11)),
    "banana": ((13, 23), (3, 8), (2.5, 4.5)),
    "bottle": ((5.5, 9), (5.5, 9), (17, 32)),
    "bowl": ((11, 21), (11, 21), (4.5, 10)),
    "box": ((6, 21), (4, 13), (2.5, 13)),
    "can": ((5, 7), (5, 7), (9, 16.5)),
    "cup": ((6.5, 10), (6.5, 10), (7.5, 13)),
    "donut": ((7, 11), (7, 11), (1.8, 3.6)),
    "flashlight": ((11, 26), (2.5, 7), (2.5, 7)),
    "frying_pan": ((33, 52), (19, 30), (3, 9)),
    "hammer": ((24, 35), (9, 14), (2, 3.5)),
    "knife": ((18, 34), (1.8, 5), (1, 2)),
    "light_bulb": ((5, 7), (5, 7), (9.5, 12.5)),
    "mouse": ((9.5, 13), (5, 7.5), (3, 5)),
    "mug": ((9, 15), (7, 10), (8, 12)),
    "pen": ((12.5, 15.5), (0.8, 1.6), (0.7, 1.3)),
    "phone": ((13.5, 17), (6.5, 8), (0.6, 1.2)),
    "scissors": ((12, 22), (4, 10), (0.4, 1.2)),
    "screwdriver": ((13, 27), (2.2, 4), (2.2, 4)),
    "stapler": ((12, 21), (3, 5.5), (4, 7.5)),
    "teapot": ((18, 32), (11, 17), (11, 20)),
    "toothbrush": ((16.5, 19.5), (1, 1.6), (1.2, 3)),
    "wine_glass": ((5.5, 9.5), (5.5, 9.5), (14, 23)),
    "wrench": ((11, 26), (1.8, 5.5), (0.3, 0.9)),
}

# Through-holes of each shape: mug/teapot handles, the donut, the wrench's ring end, the two
# finger loops of scissors. Genus from Euler's formula checks that parts fused as designed.
GENUS = {"donut": 1, "mug": 1, "teapot": 1, "wrench": 1, "scissors": 2}

LYING = (
    "banana",
    "hammer",
    "knife",
    "pen",
    "phone",
    "scissors",
    "screwdriver",
    "toothbrush",
    "wrench",
    "flashlight",
)
OPEN_VESSELS = ("bowl", "cup", "mug", "wine_glass", "frying_pan")

CASES = [(c, s) for c in CATEGORIES for s in SEEDS]


@pytest.fixture(scope="module")
def objects() -> dict[tuple[str, int], ObjectMesh]:
    return {(c, s): make_object(c, s) for c, s in CASES}


def test_at_least_twenty_categories_in_stable_order() -> None:
    assert len(CATEGORIES) >= 20
    assert len(set(CATEGORIES)) == len(CATEGORIES)
    assert CATEGORIES[:5] == ("apple", "banana", "bottle", "bowl", "box")  # append-only
    assert set(PLAUSIBLE_CM) == set(CATEGORIES) == set(SIZE_RANGES_CM)


@pytest.mark.parametrize(("category", "seed"), CASES)
def test_closed_manifold_solid(objects, category: str, seed: int) -> None:
    obj = objects[category, seed]
    mesh = obj.to_trimesh()
    assert mesh.is_watertight and mesh.is_winding_consistent
    assert mesh.volume > 0
    assert mesh.body_count == 1
    assert obj.vertices.dtype == np.float64 and obj.faces.dtype == np.int64
    assert 100 <= len(obj.vertices) <= 8000
    # no degenerate triangles: every triangle has a height of at least 10 nm
    tri = obj.vertices[obj.faces]
    longest = np.linalg.norm(tri[:, [1, 2, 0]] - tri, axis=2).max(axis=1)
    area2 = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert (area2 / longest).min() > 1e-8
    assert len(np.unique(np.sort(obj.faces, axis=1), axis=0)) == len(obj.faces)
    # closed: every undirected edge used by exactly two faces, once in each direction
    edges = obj.faces[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    assert len(np.unique(edges, axis=0)) == len(edges)
    genus = (2 - mesh.euler_number) // 2
    assert genus == GENUS.get(category, 0)


@pytest.mark.parametrize(("category", "seed"), CASES)
def test_real_world_size_and_frame(objects, category: str, seed: int) -> None:
    obj = objects[category, seed]
    lo, hi = obj.vertices.min(axis=0), obj.vertices.max(axis=0)
    np.testing.assert_allclose(0.5 * (lo + hi), 0.0, atol=1e-12)  # bbox-centred
    size_cm = obj.extents * 100.0
    for axis, (value, (low, high)) in enumerate(zip(size_cm, PLAUSIBLE_CM[category], strict=True)):
        assert low <= value <= high, f"{category} seed {seed} axis {'xyz'[axis]}: {value:.1f} cm"
    assert obj.category == category and obj.category_id == CATEGORIES.index(category)
    assert obj.object_id == f"{category}_{seed:04d}" and obj.source == "procedural"


@pytest.mark.parametrize("category", LYING)
def test_lying_objects_long_along_x_thin_along_z(objects, category: str) -> None:
    for seed in SEEDS:
        ext = objects[category, seed].extents
        assert ext[0] == ext.max(), category
        if category != "toothbrush":  # lies bristles up
            assert ext[2] <= ext[1] + 1e-3, category


@pytest.mark.parametrize("category", OPEN_VESSELS)
def test_vessels_open_upwards(objects, category: str) -> None:
    for seed in SEEDS:
        mesh = objects[category, seed].to_trimesh()
        lo, hi = mesh.bounds
        probes = np.array([[0.0, 0.0, hi[2] - 0.01], [0.0, 0.0, lo[2] + 0.001]])
        if category == "wine_glass":  # the bowl sits on a stem: probe the stem, not the foot
            probes[1, 2] = lo[2] + 0.03
        inside = mesh.contains(probes)
        assert not inside[0], f"{category} {seed}: centre below the rim should be in the cavity"
        assert inside[1], f"{category} {seed}: the base should be solid"


def test_handles_and_spouts_sides(objects) -> None:
    for seed in SEEDS:
        for category in ("mug", "teapot"):
            v = objects[category, seed].vertices
            body_r = np.abs(v[:, 1]).max()  # the handle is thin in y; the body sets y extent
            assert v[:, 0].max() > body_r + 0.01, f"{category}: handle on +x"
        teapot = objects["teapot", seed].vertices
        assert -teapot[:, 0].min() > teapot[:, 0].max() - 0.02  # spout reaches far on -x


def test_same_seed_byte_identical_across_calls_and_processes() -> None:
    for category in CATEGORIES:
        a, b = make_object(category, 5), make_object(category, 5)
        assert a.vertices.tobytes() == b.vertices.tobytes()
        assert a.faces.tobytes() == b.faces.tobytes()
        assert a.content_hash() == b.content_hash()
    code = (
        "from s2hgrasp.objects import make_object;"
        "print(make_object('mug', 3).content_hash(), make_object('scissors', 8).content_hash())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == [
        make_object("mug", 3).content_hash(),
        make_object("scissors", 8).content_hash(),
    ]


def test_distinct_seeds_give_distinct_shapes() -> None:
    for category in CATEGORIES:
        meshes = [make_object(category, s) for s in (0, 1, 2)]
        assert len({m.content_hash() for m in meshes}) == 3, category
        sizes = np.stack([m.extents for m in meshes])
        assert np.abs(sizes[1:] - sizes[0]).max() > 1e-3, category  # > 1 mm somewhere


def test_content_hash_is_sha256_of_vertex_then_face_bytes() -> None:
    obj = make_object("can", 0)
    expected = hashlib.sha256(
        np.asarray(obj.vertices, np.float64).tobytes() + np.asarray(obj.faces, np.int64).tobytes()
    ).hexdigest()
    assert obj.content_hash() == expected
    assert not obj.vertices.flags.writeable and not obj.faces.flags.writeable
    mesh = obj.to_trimesh()
    np.testing.assert_array_equal(mesh.faces, obj.faces)  # no reordering on the way out
    mesh.vertices[0] += 1.0
    assert obj.content_hash() == expected  # to_trimesh copies


@pytest.mark.parametrize(
    ("category", "seed", "message"),
    [
        ("mugg", 0, "unknown object category"),
        ("mug", -1, "non-negative"),
        ("mug", True, "non-negative"),
        ("mug", 1.5, "non-negative"),
    ],
)
def test_bad_arguments(category, seed, message) -> None:
    with pytest.raises(ValueError, match=message):
        make_object(category, seed)
