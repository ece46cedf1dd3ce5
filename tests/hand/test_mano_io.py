"""Loading MANO-format files: chumpy pickles without chumpy, .npz, closed faces, clear errors."""

from __future__ import annotations

import os
import pickle
import sys

import numpy as np
import pytest
import torch
import trimesh
from hand_fixtures import fake_chumpy, make_synthetic_mano, paddle_tube

from s2hgrasp.hand import HandModelError, hand_model_name, load_hand, read_hand_file
from s2hgrasp.hand.mano_io import MANO_TIP_VERTEX_IDS, close_boundary_loops

_ARRAY_KEYS = ("v_template", "shapedirs", "posedirs", "J_regressor", "weights")


def test_chumpy_pickle_loads_without_chumpy(tmp_path, synthetic_mano, chumpy_pickle_writer):
    path = tmp_path / "MANO_RIGHT.pkl"
    chumpy_pickle_writer(path, synthetic_mano, chumpy_keys=("v_template", "shapedirs", "weights"))
    assert b"chumpy.ch" in path.read_bytes() and b"csc_matrix" in path.read_bytes()
    assert "chumpy" not in sys.modules
    model = read_hand_file(path)
    assert "chumpy" not in sys.modules
    assert model.name == "MANO_RIGHT"
    for key in _ARRAY_KEYS:
        np.testing.assert_array_equal(getattr(model, key), synthetic_mano[key], err_msg=key)
    np.testing.assert_array_equal(model.faces_open, synthetic_mano["f"])
    np.testing.assert_array_equal(model.tip_vertex_ids, synthetic_mano["tip_vertex_ids"])
    np.testing.assert_array_equal(model.hands_mean, synthetic_mano["hands_mean"])
    assert model.parents.tolist() == [-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14]


def test_pickle_and_npz_give_the_same_hand(
    tmp_path, synthetic_mano, synthetic_npz, chumpy_pickle_writer
):
    pkl = tmp_path / "hand.pkl"
    chumpy_pickle_writer(pkl, synthetic_mano, chumpy_keys=("shapedirs", "posedirs"))
    a = load_hand(pkl, dtype=torch.float64)
    b = load_hand(synthetic_npz, dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    H = torch.randn(3, 61, generator=g, dtype=torch.float64) * 0.3
    torch.testing.assert_close(a.forward_vector(H).vertices, b.forward_vector(H).vertices)
    assert torch.equal(a.faces, b.faces)
    for zone in a.contact_zones:
        assert torch.equal(a.contact_zones[zone], b.contact_zones[zone]), zone


def test_a_path_given_as_a_string_loads_the_same_hand(synthetic_npz):
    # what --hand and a config's hand value pass in, unconverted
    a = load_hand(str(synthetic_npz), dtype=torch.float64)
    b = load_hand(synthetic_npz, dtype=torch.float64)
    assert torch.equal(a.v_template, b.v_template) and torch.equal(a.faces, b.faces)
    assert hand_model_name(str(synthetic_npz)) == synthetic_npz.name  # no folder
    assert hand_model_name(synthetic_npz) == synthetic_npz.name
    assert hand_model_name("open") == "open"


def test_mano_sized_file_without_tip_ids_uses_smplx_tips(tmp_path, chumpy_pickle_writer):
    data = make_synthetic_mano(seed=1, pad_to=778)
    data.pop("tip_vertex_ids")
    path = tmp_path / "MANO_RIGHT.pkl"
    chumpy_pickle_writer(path, data, chumpy_keys=("v_template", "shapedirs"))
    assert read_hand_file(path).tip_vertex_ids.tolist() == list(MANO_TIP_VERTEX_IDS)
    small = make_synthetic_mano(seed=1)
    small.pop("tip_vertex_ids")
    chumpy_pickle_writer(path, small, chumpy_keys=())
    with pytest.raises(HandModelError, match="tip_vertex_ids"):
        read_hand_file(path)


def test_closed_faces_are_watertight(synthetic_hand, synthetic_mano):
    open_mesh = trimesh.Trimesh(
        synthetic_mano["v_template"], synthetic_hand.faces_open.numpy(), process=False
    )
    assert not open_mesh.is_watertight
    closed = trimesh.Trimesh(
        synthetic_mano["v_template"], synthetic_hand.faces.numpy(), process=False
    )
    assert closed.is_watertight and closed.is_winding_consistent and closed.volume > 0
    # Only caps were added, the file's faces come first, unchanged.
    n_open = len(synthetic_hand.faces_open)
    assert torch.equal(synthetic_hand.faces[:n_open], synthetic_hand.faces_open)
    # A closed mesh is returned unchanged.
    np.testing.assert_array_equal(close_boundary_loops(closed.faces), closed.faces)


def test_close_boundary_loops_two_holes_matches_volume():
    verts, faces = paddle_tube(n_rings=6, n_around=12)
    tip_centre = len(verts) - 1
    tube = faces[~np.any(faces == tip_centre, axis=1)]  # open at both ends
    closed = close_boundary_loops(tube)
    assert len(closed) == len(tube) + 2 * (12 - 2)
    mesh = trimesh.Trimesh(verts, closed, process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent
    # Flat planar caps: the volume is the prism's, n/2 sin(2π/n) a b L.
    expected = 12 / 2 * np.sin(2 * np.pi / 12) * 0.012 * 0.047 * 0.19
    assert mesh.volume == pytest.approx(expected, rel=1e-9)


def _write_npz(path, data):
    np.savez(path, **data)
    return path


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / "nope" / "MANO_RIGHT.pkl"
    with pytest.raises(HandModelError, match="MANO_RIGHT.pkl"):
        load_hand(path)
    with pytest.raises(HandModelError, match="not_a_hand"):
        load_hand("not_a_hand")


def test_garbage_is_not_a_pickle(tmp_path):
    path = tmp_path / "broken.pkl"
    path.write_bytes(b"this is not a pickle at all")
    with pytest.raises(HandModelError, match="broken.pkl"):
        load_hand(path)
    npz = tmp_path / "broken.npz"
    npz.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(HandModelError, match="broken.npz"):
        load_hand(npz)
    other = tmp_path / "hand.obj"
    other.write_text("v 0 0 0\n")
    with pytest.raises(HandModelError, match="hand.obj"):
        load_hand(other)


def test_pickle_of_arbitrary_classes_is_refused(tmp_path):
    class Evil:
        def __reduce__(self):
            return (os.system, ("echo pwned",))

    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"v_template": Evil()}, protocol=2))
    with pytest.raises(HandModelError, match="evil.pkl.*refusing"):
        load_hand(path)


def test_pickle_that_is_not_a_dict(tmp_path):
    path = tmp_path / "list.pkl"
    path.write_bytes(pickle.dumps([1, 2, 3], protocol=2))
    with pytest.raises(HandModelError, match="list.pkl.*dict"):
        load_hand(path)


@pytest.mark.parametrize("key", ["v_template", "shapedirs", "posedirs", "weights", "f"])
def test_missing_key(tmp_path, synthetic_mano, key):
    data = {k: v for k, v in synthetic_mano.items() if k != key}
    path = _write_npz(tmp_path / "hand.npz", data)
    with pytest.raises(HandModelError, match=f"hand.npz: missing key '{key}'"):
        load_hand(path)


@pytest.mark.parametrize(
    ("key", "bad", "message"),
    [
        ("J_regressor", lambda a: a[:15], "J_regressor' has shape"),
        ("shapedirs", lambda a: a[:, :, :5], "shapedirs has 5 components"),
        ("posedirs", lambda a: a[:, :, :100], "posedirs' has shape"),
        ("weights", lambda a: 2 * a, "rows summing to 1"),
        ("f", lambda a: a + 10_000, "must index"),
        ("kintree_table", lambda a: a[:, ::-1], "kintree_table"),
        ("v_template", lambda a: np.where(a > 0.1, np.nan, a), "non-finite"),
    ],
)
def test_malformed_arrays(tmp_path, synthetic_mano, key, bad, message):
    data = dict(synthetic_mano)
    data[key] = bad(data[key])
    path = _write_npz(tmp_path / "bad_hand.npz", data)
    with pytest.raises(HandModelError, match="bad_hand.npz") as info:
        load_hand(path)
    assert message in str(info.value)


def test_chumpy_expression_without_x_is_a_clear_error(tmp_path, synthetic_mano):
    data = dict(synthetic_mano)
    with fake_chumpy() as (Ch, add):
        data["shapedirs"] = add(Ch(data["shapedirs"]), Ch(data["shapedirs"]))
        payload = pickle.dumps(data, protocol=2)
    path = tmp_path / "expr.pkl"
    path.write_bytes(payload)
    with pytest.raises(HandModelError, match="expr.pkl: key 'shapedirs' is a chumpy expression"):
        read_hand_file(path)
    # The same expression under a key the layer does not use is no obstacle.
    data = dict(synthetic_mano)
    with fake_chumpy() as (Ch, add):
        data["J_regressor_prior"] = add(Ch(data["J_regressor"]), Ch(data["J_regressor"]))
        path.write_bytes(pickle.dumps(data, protocol=2))
    np.testing.assert_array_equal(read_hand_file(path).shapedirs, synthetic_mano["shapedirs"])
