"""Real captures: read a point cloud or depth image, find the table and the object, sample grasps.

``read_capture`` (``io.py``) reads the file, ``prepare_scene`` (``preprocess.py``) turns it into
the model's cloud, ``sample_capture`` (``pipeline.py``) runs the whole of ``scripts/sample.py``;
every bad input raises ``InputError`` (``errors.py``) with one clear line.
"""

from s2hgrasp.capture.errors import InputError
from s2hgrasp.capture.io import Capture, parse_intrinsics, read_capture
from s2hgrasp.capture.preprocess import PreparedScene, PreprocessConfig, prepare_scene

__all__ = [
    "Capture",
    "InputError",
    "PreparedScene",
    "PreprocessConfig",
    "parse_intrinsics",
    "prepare_scene",
    "read_capture",
]
