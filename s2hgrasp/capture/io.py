"""Reading one real capture: a point cloud file or a depth image with its intrinsics.

Point clouds (camera frame, OpenCV axes: x right, y down, z forward): ``.ply`` and ``.pcd``
through open3d, ``.xyz`` as whitespace-separated text (the first three columns; ``#`` starts a
comment), ``.npy`` holding an (N, 3) array and ``.npz`` holding one under the key ``points`` or
as its only array. A ``.ply`` is first checked against its own header (``check_ply``): a
truncated file or an ASCII file with ``nan`` / ``inf`` text is an error, because open3d
would silently fill the missing or unparsable rows.

Depth images: a 16-bit ``.png`` in millimetres (the usual sensor format; 0 marks a missing
pixel) or an ``.npy`` (H, W) float array in metres (0, NaN or inf mark a missing pixel). They
are back-projected with the pinhole intrinsics fx, fy, cx, cy (pixel centres at integer
coordinates, the OpenCV convention, as in ``s2hgrasp.scenes.raycast.backproject``), given as
the text ``"fx,fy,cx,cy"`` or a JSON file with those keys (or a 3×3 ``K``), optionally with
``width`` / ``height`` checked against the image.

Units: ``units=None`` takes each format's own unit (clouds and ``.npy`` depth: metres, PNG
depth: millimetres); ``"m"`` or ``"mm"`` states it. Points come back in metres as float32 (the
precision of sensors and of the model), so a cloud file and the depth image it came from read
to the same numbers. Whether the numbers look like the stated unit is checked later, in
``s2hgrasp.capture.preprocess.check_units``, after non-finite points are dropped.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Literal

import numpy as np

from s2hgrasp.capture.errors import InputError
from s2hgrasp.scenes.cameras import CameraIntrinsics
from s2hgrasp.scenes.raycast import backproject

__all__ = [
    "CLOUD_SUFFIXES",
    "DEPTH_SUFFIXES",
    "Capture",
    "depth_to_points",
    "parse_intrinsics",
    "read_capture",
    "read_depth_image",
    "read_point_cloud",
]

CLOUD_SUFFIXES: tuple[str, ...] = (".ply", ".pcd", ".xyz", ".npy", ".npz")
DEPTH_SUFFIXES: tuple[str, ...] = (".png", ".npy")
Units = Literal["m", "mm"]
_METRES_PER_UNIT = {"m": 1.0, "mm": 1e-3}


@dataclasses.dataclass(frozen=True)
class Capture:
    """One capture as read from disk, before any cleaning.

    points: (N, 3) float32, camera-frame metres (NaN / inf rows possible for clouds).
    kind: "cloud" or "depth". units: the unit the file was read in.
    intrinsics: the camera of a depth image (None for a cloud).
    """

    points: np.ndarray
    source: Path
    kind: Literal["cloud", "depth"]
    units: Units
    intrinsics: CameraIntrinsics | None


@contextlib.contextmanager
def quiet_native_output() -> Iterator[None]:
    """Silence C-level stdout/stderr (open3d and its PLY parser print their own warnings)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with open(os.devnull, "wb") as null:
        os.dup2(null.fileno(), 1)
        os.dup2(null.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)


def _check_file(path: Path) -> None:
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if not path.is_file():
        raise InputError(f"{path}: not a file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: the file is empty")


def _scale(units: Units | None, default: Units) -> tuple[Units, float]:
    chosen = default if units is None else units
    if chosen not in _METRES_PER_UNIT:
        raise InputError(f"unknown units {chosen!r}: use 'm' or 'mm'")
    return chosen, _METRES_PER_UNIT[chosen]


def _as_cloud(array: np.ndarray, path: Path) -> np.ndarray:
    array = np.asarray(array)
    if not np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.complexfloating):
        raise InputError(f"{path}: holds {array.dtype} values, not point coordinates")
    if array.ndim != 2 or array.shape[1] != 3:
        raise InputError(f"{path}: a point cloud must be an (N, 3) array, got {array.shape}")
    if len(array) == 0:
        raise InputError(f"{path}: the point cloud has no points")
    return array.astype(np.float64)


_PLY_TYPE_BYTES = {
    **dict.fromkeys(("char", "int8", "uchar", "uint8"), 1),
    **dict.fromkeys(("short", "int16", "ushort", "uint16"), 2),
    **dict.fromkeys(("int", "int32", "uint", "uint32", "float", "float32"), 4),
    **dict.fromkeys(("double", "float64"), 8),
}
_PLY_MAX_HEADER_BYTES = 1 << 16
_PLY_NUMPY_TYPES = {
    **dict.fromkeys(("char", "int8"), "i1"),
    **dict.fromkeys(("uchar", "uint8"), "u1"),
    **dict.fromkeys(("short", "int16"), "i2"),
    **dict.fromkeys(("ushort", "uint16"), "u2"),
    **dict.fromkeys(("int", "int32"), "i4"),
    **dict.fromkeys(("uint", "uint32"), "u4"),
    **dict.fromkeys(("float", "float32"), "f4"),
    **dict.fromkeys(("double", "float64"), "f8"),
}


@dataclasses.dataclass(frozen=True)
class PlyElement:
    """One ``element`` of a PLY header. properties: (name, type) pairs; a list property's
    type is ``"list COUNT_TYPE ITEM_TYPE"``."""

    name: str
    count: int
    properties: tuple[tuple[str, str], ...]

    @property
    def has_lists(self) -> bool:
        return any(kind.startswith("list ") for _, kind in self.properties)

    def min_row_bytes(self) -> int:
        """Bytes of one binary row; for a list property, its count field only (a lower bound)."""
        total = 0
        for _, kind in self.properties:
            words = kind.split()
            total += _PLY_TYPE_BYTES[words[1] if words[0] == "list" else words[0]]
        return total


@dataclasses.dataclass(frozen=True)
class PlyHeader:
    """A parsed PLY header: the format, the elements in file order, the header's length."""

    format: str  # "ascii", "binary_little_endian" or "binary_big_endian"
    elements: tuple[PlyElement, ...]
    header_bytes: int


def read_ply_header(path: Path) -> PlyHeader:
    """Parse the header of a PLY file; InputError naming the file when it is not one."""
    with open(path, "rb") as handle:
        head = handle.read(_PLY_MAX_HEADER_BYTES)
    bad = f"{path}: cannot read a point cloud from it"
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        why = "not a PLY file" if not head.startswith(b"ply") else "no end_header line"
        raise InputError(f"{bad} ({why})")
    newline = head.find(b"\n", end)
    header_bytes = len(head) if newline < 0 else newline + 1
    fmt = None
    elements: list[PlyElement] = []
    for raw in head[:end].decode("ascii", errors="replace").splitlines()[1:]:
        words = raw.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format" and len(words) >= 2:
            fmt = words[1]
        elif words[0] == "element" and len(words) == 3 and words[2].isdigit():
            elements.append(PlyElement(name=words[1], count=int(words[2]), properties=()))
        elif words[0] == "property" and elements and _valid_property(words):
            last = elements[-1]
            kind = " ".join(words[1:-1])
            elements[-1] = dataclasses.replace(
                last, properties=(*last.properties, (words[-1], kind))
            )
        else:
            raise InputError(f"{bad} (unreadable header line {raw.strip()!r})")
    if fmt not in ("ascii", "binary_little_endian", "binary_big_endian"):
        raise InputError(f"{bad} (unknown PLY format {fmt!r})")
    return PlyHeader(format=fmt, elements=tuple(elements), header_bytes=header_bytes)


def _valid_property(words: list[str]) -> bool:
    if len(words) == 3:
        return words[1] in _PLY_TYPE_BYTES
    return (
        len(words) == 5
        and words[1] == "list"
        and words[2] in _PLY_TYPE_BYTES
        and words[3] in _PLY_TYPE_BYTES
    )


def check_ply(path: Path) -> None:
    """Check a PLY cloud against its own header before open3d reads it.

    open3d (rply) zero-fills or garbage-fills the rows a truncated file lacks, and on an
    ASCII token it cannot parse (``inf``) it fills the rest of the cloud with garbage, in
    both cases returning a cloud of the promised size. So: the vertex count the header
    promises must fit in the file's bytes (binary; rows of list properties counted at their
    minimum) or in its data lines (ASCII, one element per line), and every x, y, z of an
    ASCII file must be a finite number. InputError names the file and the counts.
    """
    header = read_ply_header(path)
    names = [e.name for e in header.elements]
    if "vertex" not in names:
        raise InputError(f"{path}: cannot read a point cloud from it (no 'element vertex')")
    at = names.index("vertex")
    vertex = header.elements[at]
    columns = [name for name, _ in vertex.properties]
    if not {"x", "y", "z"} <= set(columns):
        raise InputError(f"{path}: the PLY vertices have no x, y, z properties ({columns})")
    before = header.elements[:at]
    if header.format == "ascii":
        data = path.read_bytes()[header.header_bytes :]
        lines = [line for line in data.splitlines() if line.strip()]
        skip = sum(e.count for e in before)
        rows = lines[skip : skip + vertex.count]
        if len(rows) < vertex.count:
            raise InputError(
                f"{path}: truncated PLY: the header promises {vertex.count} vertices, the "
                f"file holds {len(rows)} vertex lines"
            )
        if not vertex.has_lists:
            _check_ascii_vertices(path, rows=rows, columns=columns)
        return
    available = path.stat().st_size - header.header_bytes
    stride = vertex.min_row_bytes()
    offset = sum(e.count * e.min_row_bytes() for e in before)
    found = max(0, available - offset) // stride if stride else vertex.count
    if found < vertex.count:
        raise InputError(
            f"{path}: truncated PLY: the header promises {vertex.count} vertices "
            f"({vertex.count * stride} bytes), the file holds {found} "
            f"({max(0, available - offset)} bytes of vertex data)"
        )


def _check_ascii_vertices(path: Path, *, rows: list[bytes], columns: list[str]) -> None:
    xyz = [columns.index(c) for c in ("x", "y", "z")]
    for i, row in enumerate(rows):
        words = row.split()
        if len(words) != len(columns):
            raise InputError(
                f"{path}: PLY vertex {i} has {len(words)} values, the header names "
                f"{len(columns)} ({' '.join(columns)})"
            )
    table = np.array([row.split() for row in rows])[:, xyz]  # (N, 3) byte strings
    try:
        values = table.astype(np.float64)
    except ValueError as exc:
        reason = " ".join(str(exc).split())[:80]
        raise InputError(f"{path}: PLY vertex coordinates are not numbers ({reason})") from None
    bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
    if len(bad):
        first = rows[bad[0]].decode("ascii", errors="replace").strip()
        raise InputError(
            f"non-finite coordinates in {path}: {len(bad)} of {len(rows)} vertices hold nan "
            f"or inf (first: vertex {bad[0]}, {first!r}); drop those points from the file"
        )


def _read_binary_ply(path: Path) -> np.ndarray | None:
    """x, y, z of a binary PLY whose first element is ``vertex`` with fixed-size rows, read
    with numpy (what depth cameras and open3d itself write); None for any other layout, which
    open3d reads. Run after :func:`check_ply`, so the rows the header promises are there."""
    header = read_ply_header(path)
    if header.format == "ascii" or not header.elements:
        return None
    vertex = header.elements[0]
    if vertex.name != "vertex" or vertex.has_lists:
        return None
    order = "<" if header.format == "binary_little_endian" else ">"
    dtype = np.dtype([(name, order + _PLY_NUMPY_TYPES[kind]) for name, kind in vertex.properties])
    rows = np.fromfile(path, dtype=dtype, count=vertex.count, offset=header.header_bytes)
    return np.stack([rows[c].astype(np.float64) for c in ("x", "y", "z")], axis=1)


def _read_open3d(path: Path) -> np.ndarray:
    import open3d as o3d

    with quiet_native_output():
        cloud = o3d.io.read_point_cloud(
            str(path), remove_nan_points=False, remove_infinite_points=False
        )
    points = np.asarray(cloud.points, dtype=np.float64)
    if len(points) == 0:
        raise InputError(f"{path}: cannot read a point cloud from it (unreadable or no points)")
    return points


def _read_xyz(path: Path) -> np.ndarray:
    try:
        data = np.loadtxt(path, comments="#", ndmin=2, dtype=np.float64)
    except (ValueError, UnicodeDecodeError) as exc:
        reason = " ".join(str(exc).split())[:120]
        raise InputError(f"{path}: not a text point cloud ({reason})") from None
    if data.size == 0:
        raise InputError(f"{path}: the point cloud has no points")
    if data.shape[1] < 3:
        raise InputError(f"{path}: needs at least 3 columns (x y z), got {data.shape[1]}")
    return data[:, :3]


def _load_numpy(path: Path) -> np.ndarray:
    try:
        loaded = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        reason = " ".join(str(exc).split())[:120]
        raise InputError(f"{path}: cannot read it as a numpy file ({reason})") from None
    if isinstance(loaded, np.lib.npyio.NpzFile):
        with loaded:
            keys = list(loaded.keys())
            if "points" in keys:
                return loaded["points"]
            if len(keys) == 1:
                return loaded[keys[0]]
            raise InputError(
                f"{path}: holds arrays {keys}; name the cloud 'points' or store only one array"
            )
    return loaded


def read_point_cloud(path: str | Path, *, units: Units | None = None) -> np.ndarray:
    """Read a cloud file -> (N, 3) float32, camera-frame metres (non-finite rows kept).

    units: the file's length unit; None means metres.
    """
    path = Path(path)
    _check_file(path)
    _, scale = _scale(units, "m")
    suffix = path.suffix.lower()
    if suffix in (".ply", ".pcd"):
        points = None
        if suffix == ".ply":
            check_ply(path)
            points = _read_binary_ply(path)
        if points is None:
            points = _read_open3d(path)
    elif suffix == ".xyz":
        points = _read_xyz(path)
    elif suffix in (".npy", ".npz"):
        points = _as_cloud(_load_numpy(path), path)
    else:
        known = ", ".join(CLOUD_SUFFIXES)
        raise InputError(f"{path}: unknown point-cloud format {suffix!r} (use one of {known})")
    return (points * scale).astype(np.float32)


def read_depth_image(path: str | Path, *, units: Units | None = None) -> np.ndarray:
    """Read a depth image -> (H, W) float32 z-depth in metres, NaN where the pixel is missing.

    A 16-bit PNG is in millimetres (``units`` may only say "mm"); an ``.npy`` is in metres
    unless ``units="mm"``.
    """
    path = Path(path)
    _check_file(path)
    suffix = path.suffix.lower()
    if suffix == ".png":
        if units == "m":
            raise InputError(f"{path}: a 16-bit PNG depth image holds millimetres; drop --units m")
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(path) as image:
                raw = np.asarray(image)
        except (UnidentifiedImageError, OSError, ValueError) as exc:
            reason = " ".join(str(exc).split())[:120]
            raise InputError(f"{path}: cannot read the PNG ({reason})") from None
        if raw.ndim != 2 or raw.dtype not in (np.uint16, np.int32, np.uint32):
            raise InputError(
                f"{path}: a depth PNG must be single-channel 16-bit, got {raw.dtype} "
                f"with shape {raw.shape}"
            )
        _, scale = _scale("mm", "mm")
        depth = raw.astype(np.float64)
        depth[raw == 0] = np.nan
    elif suffix == ".npy":
        _, scale = _scale(units, "m")
        depth = np.asarray(_load_numpy(path))
        if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.number):
            raise InputError(f"{path}: a depth image must be an (H, W) array, got {depth.shape}")
        depth = depth.astype(np.float64)
        depth[~np.isfinite(depth) | (depth <= 0)] = np.nan
    else:
        raise InputError(f"{path}: unknown depth-image format {suffix!r} (use .png or .npy)")
    if depth.size == 0 or not np.isfinite(depth).any():
        raise InputError(f"{path}: the depth image has no valid pixel")
    return (depth * scale).astype(np.float32)


def _intrinsics_from_mapping(data: dict, source: str) -> tuple[list[float], dict]:
    if "K" in data:
        K = np.asarray(data["K"], dtype=np.float64)
        if K.shape != (3, 3):
            raise InputError(f"intrinsics {source}: K must be 3×3, got shape {K.shape}")
        values = [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]
    else:
        missing = [k for k in ("fx", "fy", "cx", "cy") if k not in data]
        if missing:
            raise InputError(f"intrinsics {source}: missing {', '.join(missing)} (or give K)")
        values = [data["fx"], data["fy"], data["cx"], data["cy"]]
    size = {k: data[k] for k in ("width", "height") if k in data}
    return values, size


def parse_intrinsics(spec: str | Path, *, width: int, height: int) -> CameraIntrinsics:
    """Intrinsics from ``"fx,fy,cx,cy"`` (pixels) or a JSON file, for an image of that size.

    A JSON file holds fx, fy, cx, cy (or a 3×3 ``K``) and optionally width / height, which
    must then match the image.
    """
    text = str(spec)
    size: dict = {}
    if text.lower().endswith(".json") or Path(text).is_file():
        path = Path(text)
        if not path.is_file():
            raise InputError(f"intrinsics file {path} does not exist")
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise InputError(f"intrinsics file {path} is not JSON ({exc})") from None
        if not isinstance(data, dict):
            raise InputError(f"intrinsics file {path} must hold a JSON object")
        values, size = _intrinsics_from_mapping(data, str(path))
    else:
        parts = text.split(",")
        if len(parts) != 4:
            raise InputError(f"--intrinsics needs fx,fy,cx,cy or a JSON file, got {text!r}")
        values = parts
    try:
        fx, fy, cx, cy = (float(v) for v in values)
    except (TypeError, ValueError):
        raise InputError(f"intrinsics {text}: fx, fy, cx, cy must be numbers") from None
    if not all(np.isfinite([fx, fy, cx, cy])) or fx <= 0 or fy <= 0:
        raise InputError(f"intrinsics {text}: fx and fy must be positive and all values finite")
    for key, actual in (("width", width), ("height", height)):
        if key in size and int(size[key]) != actual:
            raise InputError(
                f"intrinsics {text}: {key} {size[key]} does not match the image's {actual}"
            )
    return CameraIntrinsics(width=width, height=height, fx=fx, fy=fy, cx=cx, cy=cy)


def depth_to_points(*, depth: np.ndarray, intrinsics: CameraIntrinsics) -> np.ndarray:
    """Back-project the valid pixels (row-major order) of an (H, W) depth image in metres.

    Returns (N, 3) float32 camera-frame metres; missing pixels (NaN, inf, <= 0) are skipped.
    """
    if depth.shape != (intrinsics.height, intrinsics.width):
        raise InputError(
            f"depth image is {depth.shape[1]}×{depth.shape[0]}, the intrinsics are for "
            f"{intrinsics.width}×{intrinsics.height}"
        )
    flat = depth.reshape(-1)
    pixels = np.flatnonzero(np.isfinite(flat) & (flat > 0))
    return backproject(depth=depth, intrinsics=intrinsics, pixels=pixels).astype(np.float32)


def _is_depth(path: Path, intrinsics: str | Path | None) -> bool:
    """A PNG, or a 2-D ``.npy`` whose rows are not 3-vectors (an (N, 3) array is a cloud)."""
    suffix = path.suffix.lower()
    if suffix == ".png":
        return True
    if suffix != ".npy":
        return False
    # An .npy is a depth image when it is 2-D and not (N, 3); peek at the header only.
    try:
        array = np.load(path, mmap_mode="r", allow_pickle=False)
    except (ValueError, OSError, EOFError):
        return intrinsics is not None  # let the chosen reader report the problem
    return array.ndim == 2 and array.shape[1] != 3


def read_capture(
    path: str | Path, *, units: Units | None = None, intrinsics: str | Path | None = None
) -> Capture:
    """Read a cloud or a depth image, picked by suffix (an ``.npy`` by its shape).

    intrinsics: ``"fx,fy,cx,cy"`` or a JSON path, required for a depth image and refused for a
    cloud.
    """
    path = Path(path)
    _check_file(path)
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES + DEPTH_SUFFIXES:
        known = ", ".join(sorted(set(CLOUD_SUFFIXES + DEPTH_SUFFIXES)))
        raise InputError(f"{path}: unknown input format {suffix!r} (use one of {known})")
    if _is_depth(path, intrinsics):
        if intrinsics is None:
            raise InputError(f"{path} is a depth image: pass --intrinsics fx,fy,cx,cy or a JSON")
        depth = read_depth_image(path, units=units)
        camera = parse_intrinsics(intrinsics, width=depth.shape[1], height=depth.shape[0])
        points = depth_to_points(depth=depth, intrinsics=camera)
        chosen: Units = "mm" if suffix == ".png" else (units or "m")
        return Capture(points=points, source=path, kind="depth", units=chosen, intrinsics=camera)
    if intrinsics is not None:
        raise InputError(f"{path} is a point cloud: --intrinsics is only for depth images")
    points = read_point_cloud(path, units=units)
    return Capture(points=points, source=path, kind="cloud", units=units or "m", intrinsics=None)
