"""Reading captures: every cloud format to the same numbers, depth images back-projected by the
pinhole model (checked pixel by pixel), intrinsics in both forms, and one clear error for each
unreadable, empty or ill-shaped input."""

import json

import numpy as np
import open3d as o3d
import pytest
from PIL import Image

from s2hgrasp.capture import InputError, parse_intrinsics, read_capture
from s2hgrasp.capture.example import write_ply
from s2hgrasp.capture.io import read_depth_image, read_point_cloud

RNG = np.random.default_rng(0)
CLOUD = (RNG.normal(size=(500, 3)) * 0.1 + [0, 0, 0.6]).astype(np.float32)


def _o3d_write(path, points):
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points.astype(np.float64)))
    assert o3d.io.write_point_cloud(str(path), pc)


@pytest.mark.parametrize("fmt", ["ply", "ply_o3d", "pcd", "xyz", "npy", "npz", "npz_single"])
def test_every_cloud_format_reads_to_the_same_points(tmp_path, fmt):
    if fmt == "ply":
        path = tmp_path / "c.ply"
        write_ply(path, CLOUD)
    elif fmt == "ply_o3d":
        path = tmp_path / "c.ply"
        _o3d_write(path, CLOUD)
    elif fmt == "pcd":
        path = tmp_path / "c.pcd"
        _o3d_write(path, CLOUD)
    elif fmt == "xyz":
        path = tmp_path / "c.xyz"
        colours = np.full((len(CLOUD), 3), 128)  # extra columns are ignored
        np.savetxt(path, np.hstack([CLOUD, colours]), fmt="%.9g", header="x y z r g b")
    elif fmt == "npy":
        path = tmp_path / "c.npy"
        np.save(path, CLOUD.astype(np.float64))
    elif fmt == "npz":
        path = tmp_path / "c.npz"
        np.savez(path, points=CLOUD, colors=np.zeros((len(CLOUD), 3)))
    else:
        path = tmp_path / "c.npz"
        np.savez(path, CLOUD)
    cap = read_capture(path)
    assert cap.kind == "cloud" and cap.units == "m" and cap.intrinsics is None
    assert cap.points.dtype == np.float32
    np.testing.assert_array_equal(cap.points, CLOUD)


def _binary_ply(path, order, columns, rows, extra=b""):
    """A hand-written binary PLY: vertex element with the given (name, ply type, numpy type)."""
    dtype = np.dtype([(name, order + np_type) for name, _, np_type in columns])
    table = np.zeros(len(rows["x"]), dtype=dtype)
    for name, *_ in columns:
        table[name] = rows[name]
    fmt = "binary_little_endian" if order == "<" else "binary_big_endian"
    lines = ["ply", f"format {fmt} 1.0", f"element vertex {len(table)}"]
    lines += [f"property {kind} {name}" for name, kind, _ in columns]
    if extra:
        lines += ["element face 1", "property list uchar int vertex_indices"]
    head = ("\n".join([*lines, "end_header"]) + "\n").encode()
    path.write_bytes(head + table.tobytes() + extra)


@pytest.mark.parametrize(
    "order, xyz, with_colour, with_face",
    [("<", "float", False, False), ("<", "double", True, False), (">", "float", True, True)],
)
def test_binary_ply_fast_path_matches_open3d(
    tmp_path, monkeypatch, order, xyz, with_colour, with_face
):
    """The numpy reader of binary PLYs gives open3d's points, bit for bit, on layouts that
    cameras write (colour columns between and after x, y, z; doubles; big-endian; faces)."""
    np_xyz = "f4" if xyz == "float" else "f8"
    columns = [("x", xyz, np_xyz)]
    if with_colour:
        columns.append(("red", "uchar", "u1"))
    columns += [("y", xyz, np_xyz), ("z", xyz, np_xyz)]
    if with_colour:
        columns += [("green", "uchar", "u1"), ("blue", "uchar", "u1"), ("nx", "float", "f4")]
    rows = {"x": CLOUD[:, 0], "y": CLOUD[:, 1], "z": CLOUD[:, 2]}
    rows.update(red=7, green=8, blue=9, nx=0.5)
    face = np.array([3], np.uint8).tobytes() + np.array([0, 1, 2], order + "i4").tobytes()
    path = tmp_path / "c.ply"
    _binary_ply(path, order, columns, rows, extra=face if with_face else b"")

    def no_open3d(path):
        raise AssertionError("open3d was used for a layout the numpy reader handles")

    monkeypatch.setattr("s2hgrasp.capture.io._read_open3d", no_open3d)
    got = read_point_cloud(path)
    cloud = o3d.io.read_point_cloud(str(path), remove_nan_points=False)
    np.testing.assert_array_equal(got, np.asarray(cloud.points, dtype=np.float32))
    np.testing.assert_array_equal(got, CLOUD.astype(np.float64).astype(np.float32))


def test_units_mm_scales_to_metres(tmp_path):
    path = tmp_path / "mm.npy"
    np.save(path, CLOUD * 1000.0)
    np.testing.assert_allclose(read_point_cloud(path, units="mm"), CLOUD, rtol=1e-6)
    assert read_capture(path, units="mm").units == "mm"


def test_nan_rows_are_kept_for_the_preprocessor(tmp_path):
    pts = CLOUD.copy()
    pts[3] = np.nan
    path = tmp_path / "n.pcd"
    _o3d_write(path, pts)
    got = read_point_cloud(path)
    assert len(got) == len(pts) and np.isnan(got[3]).all()


@pytest.mark.parametrize(
    ("name", "content", "message"),
    [
        ("missing.ply", None, "no such file"),
        ("empty.ply", b"", "the file is empty"),
        ("bad.ply", b"not a ply at all\n", "cannot read a point cloud"),
        ("bad.pcd", b"garbage\x00\x01", "cannot read a point cloud"),
        ("bad.xyz", b"1 2 three\n", "not a text point cloud"),
        ("two.xyz", b"1 2\n3 4\n", "at least 3 columns"),
        ("bad.npy", b"\x93NUMPY garbage", "cannot read it as a numpy file"),
        ("c.txt", b"1 2 3\n", "unknown input format"),
    ],
)
def test_unreadable_inputs_give_one_clear_line(tmp_path, name, content, message, capfd):
    path = tmp_path / name
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(InputError, match=message) as err:
        read_capture(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)
    assert capfd.readouterr().err == ""  # open3d's own warnings are silenced


def test_bad_arrays(tmp_path):
    np.save(tmp_path / "four.npy", np.zeros((10, 4)))  # a 2-D non-(N, 3): a depth image
    with pytest.raises(InputError, match="depth image: pass --intrinsics"):
        read_capture(tmp_path / "four.npy")
    np.save(tmp_path / "empty.npy", np.zeros((0, 3)))
    with pytest.raises(InputError, match="has no points"):
        read_capture(tmp_path / "empty.npy")
    np.savez(tmp_path / "many.npz", a=np.zeros((3, 3)), b=np.zeros((3, 3)))
    with pytest.raises(InputError, match="name the cloud 'points'"):
        read_capture(tmp_path / "many.npz")
    np.save(tmp_path / "three_d.npy", np.zeros((2, 3, 3)))
    with pytest.raises(InputError, match=r"\(N, 3\) array"):
        read_capture(tmp_path / "three_d.npy")
    with pytest.raises(InputError, match="only for depth images"):
        read_capture(tmp_path / "empty.npy", intrinsics="1,1,0,0")


INTR = "500,520,31.5,23.5"


def _depth_png(tmp_path):
    depth_mm = np.zeros((48, 64), dtype=np.uint16)
    depth_mm[10:40, 5:60] = 600
    depth_mm[20, 30] = 1234
    path = tmp_path / "d.png"
    Image.fromarray(depth_mm).save(path)
    return path, depth_mm


def test_depth_png_back_projects_by_the_pinhole_model(tmp_path):
    path, depth_mm = _depth_png(tmp_path)
    cap = read_capture(path, intrinsics=INTR)
    assert cap.kind == "depth" and cap.units == "mm"
    assert len(cap.points) == int((depth_mm > 0).sum())  # zero pixels are missing
    v, u = np.nonzero(depth_mm)  # row-major, the reader's order
    z = depth_mm[v, u] / 1000.0
    expected = np.stack([(u - 31.5) / 500 * z, (v - 23.5) / 520 * z, z], axis=1)
    np.testing.assert_allclose(cap.points, expected, rtol=1e-6, atol=1e-7)
    k = np.flatnonzero((v == 20) & (u == 30))[0]
    np.testing.assert_allclose(
        cap.points[k], [-1.5 / 500 * 1.234, -3.5 / 520 * 1.234, 1.234], rtol=1e-6
    )


def test_depth_npy_in_metres_matches_the_png(tmp_path):
    path, depth_mm = _depth_png(tmp_path)
    depth_m = np.where(depth_mm > 0, depth_mm / 1000.0, np.nan)
    np.save(tmp_path / "d.npy", depth_m)
    a = read_capture(path, intrinsics=INTR).points
    b = read_capture(tmp_path / "d.npy", intrinsics=INTR).points
    np.testing.assert_allclose(a, b, rtol=1e-6)
    np.save(tmp_path / "d_mm.npy", depth_mm.astype(np.float32))
    c = read_capture(tmp_path / "d_mm.npy", intrinsics=INTR, units="mm").points
    np.testing.assert_allclose(a, c, rtol=1e-6)


def test_intrinsics_string_json_and_K_agree(tmp_path):
    a = parse_intrinsics(INTR, width=64, height=48)
    (tmp_path / "k.json").write_text(json.dumps({"fx": 500, "fy": 520, "cx": 31.5, "cy": 23.5}))
    b = parse_intrinsics(tmp_path / "k.json", width=64, height=48)
    K = [[500, 0, 31.5], [0, 520, 23.5], [0, 0, 1]]
    (tmp_path / "K.json").write_text(json.dumps({"K": K, "width": 64, "height": 48}))
    c = parse_intrinsics(str(tmp_path / "K.json"), width=64, height=48)
    assert a == b == c
    np.testing.assert_array_equal(a.K, K)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("500,520,31.5", "needs fx,fy,cx,cy"),
        ("a,b,c,d", "must be numbers"),
        ("-5,5,1,1", "must be positive"),
        ("nothere.json", "does not exist"),
    ],
)
def test_bad_intrinsics(spec, message):
    with pytest.raises(InputError, match=message):
        parse_intrinsics(spec, width=64, height=48)


def test_intrinsics_size_mismatch_and_missing(tmp_path):
    path, _ = _depth_png(tmp_path)
    (tmp_path / "k.json").write_text(json.dumps({"fx": 5, "fy": 5, "cx": 1, "cy": 1, "width": 640}))
    with pytest.raises(InputError, match="width 640 does not match the image's 64"):
        read_capture(path, intrinsics=tmp_path / "k.json")
    with pytest.raises(InputError, match="pass --intrinsics"):
        read_capture(path)


def test_bad_depth_images(tmp_path):
    Image.fromarray(np.zeros((8, 8, 3), dtype=np.uint8)).save(tmp_path / "rgb.png")
    with pytest.raises(InputError, match="single-channel 16-bit"):
        read_capture(tmp_path / "rgb.png", intrinsics=INTR)
    Image.fromarray(np.zeros((8, 8), dtype=np.uint16)).save(tmp_path / "zero.png")
    with pytest.raises(InputError, match="no valid pixel"):
        read_capture(tmp_path / "zero.png", intrinsics=INTR)
    (tmp_path / "junk.png").write_bytes(b"\x89PNG junk")
    with pytest.raises(InputError, match="cannot read the PNG"):
        read_depth_image(tmp_path / "junk.png")
    with pytest.raises(InputError, match="holds millimetres"):
        read_depth_image(tmp_path / "zero.png", units="m")
