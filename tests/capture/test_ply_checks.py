"""PLY clouds are checked against their own header: a truncated file or ``nan`` text in an
ASCII file is one clear error, not a cloud that open3d silently zero- or garbage-fills."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from s2hgrasp.capture import InputError
from s2hgrasp.capture.example import write_ply
from s2hgrasp.capture.io import read_ply_header, read_point_cloud

REPO = Path(__file__).parents[2]
CLOUD = (np.random.default_rng(1).normal(size=(200, 3)) * 0.1 + [0, 0, 0.6]).astype(np.float32)


def _ascii_ply(path: Path, rows: list[str], *, count: int | None = None) -> None:
    header = (
        "ply\nformat ascii 1.0\ncomment written by the test\n"
        f"element vertex {len(rows) if count is None else count}\n"
        "property float x\nproperty float y\nproperty float z\nproperty uchar red\n"
        "element face 0\nproperty list uchar int vertex_indices\nend_header\n"
    )
    path.write_text(header + "".join(f"{r}\n" for r in rows))


def _rows(points: np.ndarray) -> list[str]:
    return [f"{x:.9g} {y:.9g} {z:.9g} 7" for x, y, z in points]


def test_complete_files_still_read_exactly(tmp_path):
    write_ply(tmp_path / "b.ply", CLOUD)
    np.testing.assert_array_equal(read_point_cloud(tmp_path / "b.ply"), CLOUD)
    _ascii_ply(tmp_path / "a.ply", _rows(CLOUD))
    np.testing.assert_array_equal(read_point_cloud(tmp_path / "a.ply"), CLOUD)


def test_header_is_parsed(tmp_path):
    _ascii_ply(tmp_path / "a.ply", _rows(CLOUD[:5]))
    header = read_ply_header(tmp_path / "a.ply")
    assert header.format == "ascii"
    assert [(e.name, e.count) for e in header.elements] == [("vertex", 5), ("face", 0)]
    assert [n for n, _ in header.elements[0].properties] == ["x", "y", "z", "red"]
    assert header.elements[1].has_lists and not header.elements[0].has_lists
    text = (tmp_path / "a.ply").read_bytes()
    assert text[: header.header_bytes].endswith(b"end_header\n")


@pytest.mark.parametrize("cut_bytes", [1, 12, 12 * 50 + 5])
def test_truncated_binary_names_promised_and_found_counts(tmp_path, cut_bytes):
    path = tmp_path / "cut.ply"
    write_ply(path, CLOUD)
    path.write_bytes(path.read_bytes()[:-cut_bytes])
    found = (12 * len(CLOUD) - cut_bytes) // 12  # 3 float32 = 12 bytes a vertex
    with pytest.raises(InputError) as err:
        read_point_cloud(path)
    message = str(err.value)
    assert str(path) in message and "truncated" in message and "\n" not in message
    assert f"promises {len(CLOUD)} vertices" in message and f"holds {found} " in message


def test_truncated_ascii_names_promised_and_found_counts(tmp_path):
    path = tmp_path / "cut.ply"
    _ascii_ply(path, _rows(CLOUD[:150]), count=len(CLOUD))
    with pytest.raises(InputError, match=f"promises {len(CLOUD)} vertices.* holds 150 vertex"):
        read_point_cloud(path)


@pytest.mark.parametrize("token", ["nan", "NaN", "inf", "-inf"])
def test_ascii_non_finite_coordinates_are_their_own_error(tmp_path, token):
    rows = _rows(CLOUD)
    rows[17] = f"0.1 {token} 0.6 7"
    path = tmp_path / "nan.ply"
    _ascii_ply(path, rows)
    with pytest.raises(InputError) as err:
        read_point_cloud(path)
    message = str(err.value)
    assert message.startswith(f"non-finite coordinates in {path}: 1 of {len(CLOUD)} vertices")
    assert "vertex 17" in message


def test_ascii_words_that_are_not_numbers(tmp_path):
    rows = _rows(CLOUD)
    rows[3] = "0.1 abc 0.6 7"
    _ascii_ply(tmp_path / "w.ply", rows)
    with pytest.raises(InputError, match="not numbers"):
        read_point_cloud(tmp_path / "w.ply")


def test_sample_cli_exits_2_on_a_truncated_ply(tmp_path, capsys):
    spec = importlib.util.spec_from_file_location("sample_script", REPO / "scripts" / "sample.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    path = tmp_path / "cut.ply"
    write_ply(path, CLOUD)
    path.write_bytes(path.read_bytes()[:-100])
    out = tmp_path / "run"
    code = script.main(["--input", str(path), "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("sample.py: error: "), err
    assert "truncated PLY" in err and f"promises {len(CLOUD)} vertices" in err
    assert not out.exists()
