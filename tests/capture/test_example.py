"""The shipped example capture: small, reproducible by its script, and the cloud file and the
depth image describe the same capture."""

import filecmp
import json
from pathlib import Path

import numpy as np

from s2hgrasp.capture import read_capture
from s2hgrasp.capture.example import make_example_capture

EXAMPLES = Path(__file__).parents[2] / "data" / "examples"
FILES = ("duck_on_table.ply", "duck_on_table_depth.png", "duck_on_table_intrinsics.json")


def test_example_files_are_small_and_regenerate_identically(tmp_path):
    assert sum((EXAMPLES / f).stat().st_size for f in FILES) < 1_000_000
    made = make_example_capture(out_dir=tmp_path)
    for name in FILES:
        assert filecmp.cmp(tmp_path / name, EXAMPLES / name, shallow=False), name
    assert made.object_pixels > 1000  # enough for the model's 1000 object points


def test_cloud_and_depth_image_are_the_same_capture():
    cloud = read_capture(EXAMPLES / FILES[0])
    depth = read_capture(EXAMPLES / FILES[1], intrinsics=EXAMPLES / FILES[2])
    np.testing.assert_array_equal(cloud.points, depth.points)
    camera = json.loads((EXAMPLES / FILES[2]).read_text())
    assert (camera["width"], camera["height"]) == (depth.intrinsics.width, depth.intrinsics.height)
