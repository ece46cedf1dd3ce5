"""Clouds given in a frame other than the camera's: OpenGL camera axes, or a world frame.

Everything downstream of reading (the clean-up, the model, guidance) works in the capture's
camera frame with OpenCV axes (x right, y down, z forward; docs/design.md). Two other frames are
common in the clouds users have:

- **OpenGL camera axes** (x right, y up, the camera looking along −z): clouds exported by
  graphics and AR tools. The same camera with its y and z axes flipped: ``diag(1, −1, −1)``.
- **A world frame** (a robot's base, a table's): the cloud plus the camera's extrinsic E, the
  rigid world → camera transform, as a dataset sample stores it (``extrinsic``); E maps into
  the camera frame of ``axes``.

:func:`camera_from_input` gives the 4 × 4 rigid transform of the input frame into the OpenCV
camera frame; ``scripts/sample.py --axes opengl`` / ``--extrinsic`` move the cloud in with it,
sample, and write every file in the input frame again (:func:`move_grasps`,
:func:`move_scene`), so the grasps land where the user's cloud is. Transforms are applied
elementwise in float64, not by a BLAS product, so the same input gives the same bits on every
run.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np

from s2hgrasp.capture.errors import InputError
from s2hgrasp.config import check_one_of

__all__ = [
    "AXES",
    "camera_from_input",
    "invert_rigid",
    "move_grasps",
    "move_plane",
    "move_points",
    "move_scene",
    "parse_extrinsic",
    "rotate_points",
]

AXES: tuple[str, ...] = ("opencv", "opengl")
# OpenGL camera axes -> OpenCV camera axes (and back: the flip is its own inverse).
GL_TO_CV = np.diag([1.0, -1.0, -1.0, 1.0])
# How far from a rotation the 3 × 3 block of an extrinsic may be (|RᵀR − I|, det) before it is
# refused: float32 round trips of a rotation stay well under it, a scaled or sheared matrix not.
RIGID_TOLERANCE = 1e-4


def parse_extrinsic(value: str | Path | np.ndarray, *, scale: float = 1.0) -> np.ndarray:
    """A camera extrinsic (world → camera, 4 × 4 rigid) from a JSON file (a 4 × 4 list, or an
    object whose ``"extrinsic"`` is one), an ``.npy`` or text file of 16 numbers, 16
    comma-separated numbers (row-major) or an array. ``scale`` turns its translation into
    metres (0.001 for a cloud in millimetres). InputError, in one line, for anything else."""
    if isinstance(value, np.ndarray):
        matrix, what = value, "the extrinsic"
    else:
        matrix, what = _read_extrinsic(str(value)), f"--extrinsic {value}"
    try:
        matrix = np.asarray(matrix, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{what}: not a 4 × 4 matrix of numbers") from None
    if matrix.size != 16:
        raise InputError(f"{what}: needs 16 numbers (a 4 × 4 matrix), got {matrix.size}")
    matrix = matrix.reshape(4, 4)
    if not np.isfinite(matrix).all():
        raise InputError(f"{what}: holds NaN or inf")
    if not np.allclose(matrix[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise InputError(f"{what}: the last row must be 0 0 0 1, got {matrix[3].tolist()}")
    R = matrix[:3, :3]
    off = float(np.abs(R.T @ R - np.eye(3)).max())
    if off > RIGID_TOLERANCE or np.linalg.det(R) < 0:
        raise InputError(
            f"{what}: its 3 × 3 block is not a rotation (|RᵀR − I| = {off:.2g}, det "
            f"{np.linalg.det(R):.3g}); an extrinsic is rigid: world → camera"
        )
    out = matrix.copy()
    out[:3, 3] *= float(scale)
    return out


def _read_extrinsic(text: str) -> np.ndarray:
    path = Path(text)
    if "," in text and not path.is_file():
        try:
            return np.array([float(x) for x in text.split(",")])
        except ValueError:
            raise InputError(f"--extrinsic {text}: not 16 comma-separated numbers") from None
    if not path.is_file():
        raise InputError(f"--extrinsic {text}: no such file (or give 16 comma-separated numbers)")
    suffix = path.suffix.lower()
    try:
        if suffix == ".json":
            data = json.loads(path.read_text())
            if isinstance(data, dict):
                if "extrinsic" not in data:
                    raise InputError(f"--extrinsic {text}: the JSON object has no 'extrinsic'")
                data = data["extrinsic"]
            return np.asarray(data, dtype=np.float64)
        if suffix == ".npy":
            return np.load(path, allow_pickle=False)
        return np.loadtxt(path, dtype=np.float64)
    except InputError:
        raise
    except (ValueError, TypeError, OSError, json.JSONDecodeError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"--extrinsic {text}: cannot read a matrix from it ({reason})") from None


def camera_from_input(*, extrinsic: np.ndarray | None = None, axes: str = "opencv") -> np.ndarray:
    """The 4 × 4 rigid transform from the input's frame into the OpenCV camera frame:
    ``extrinsic`` (world → camera, camera axes ``axes``; None: the input is the camera frame)
    followed by the flip of OpenGL axes when ``axes`` is "opengl"."""
    check_one_of("axes", axes, AXES)
    T = np.eye(4) if extrinsic is None else np.asarray(extrinsic, dtype=np.float64)
    return GL_TO_CV @ T if axes == "opengl" else T.copy()


def rotate_points(points: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """(P, 3) float64 ``rotation @ p`` for every row, elementwise: a BLAS product can differ in
    the last bit from run to run, and the same capture must give the same grasps."""
    p = np.asarray(points, dtype=np.float64)
    return (p[:, None, :] * np.asarray(rotation, dtype=np.float64)[None]).sum(axis=2)


def invert_rigid(T: np.ndarray) -> np.ndarray:
    """The inverse of a 4 × 4 rigid transform: (Rᵀ, −Rᵀt)."""
    R, t = T[:3, :3], T[:3, 3]
    out = np.eye(4)
    out[:3, :3] = R.T
    out[:3, 3] = -rotate_points(t[None], R.T)[0]
    return out


def move_points(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """(N, 3) points -> R x + t, float32 (NaN rows stay NaN), elementwise in float64."""
    return (rotate_points(points, T[:3, :3]) + T[:3, 3]).astype(np.float32)


def move_plane(plane: np.ndarray, T: np.ndarray) -> np.ndarray:
    """A (4,) plane n·x + d = 0 -> the same plane after x -> R x + t: (R n, d − (R n)·t)."""
    p = np.asarray(plane, dtype=np.float64)
    n = rotate_points(p[None, :3], T[:3, :3])[0]
    return np.concatenate([n, [p[3] - float((n * T[:3, 3]).sum())]]).astype(np.asarray(plane).dtype)


def move_grasps(grasps, T: np.ndarray, *, hand):
    """A :class:`s2hgrasp.inference.GraspResult` after the rigid motion x -> R x + t: vertices
    and joints moved, each 61-vector by ``s2hgrasp.hand.params.transform_hand_params`` (the
    orientation acts about the wrist J0(β) of ``hand``, the layer the grasps were posed with),
    the regressed plane moved."""
    import torch

    from s2hgrasp.hand.params import transform_hand_params

    if len(grasps.hand) == 0:
        return grasps
    buffer = next(t for t in hand.buffers() if t.is_floating_point())
    H = torch.as_tensor(grasps.hand, dtype=buffer.dtype, device=buffer.device)
    with torch.no_grad():
        moved = transform_hand_params(
            H,
            rotation=torch.as_tensor(T[:3, :3], dtype=H.dtype, device=H.device)[None],
            translation=torch.as_tensor(T[:3, 3], dtype=H.dtype, device=H.device)[None],
            hand=hand,
        )
    return dataclasses.replace(
        grasps,
        hand=moved.cpu().numpy().astype(grasps.hand.dtype),
        vertices=np.stack([move_points(v, T) for v in grasps.vertices]),
        joints=np.stack([move_points(j, T) for j in grasps.joints]),
        table_plane=None if grasps.table_plane is None else move_plane(grasps.table_plane, T),
    )


def move_scene(scene, T: np.ndarray):
    """A :class:`s2hgrasp.capture.preprocess.PreparedScene` after x -> R x + t (points, object,
    table and obstacle clouds, table plane; ``view_rotation`` and the counts stay: they
    describe the camera)."""
    return dataclasses.replace(
        scene,
        points=move_points(scene.points, T),
        object_cloud=move_points(scene.object_cloud, T),
        table_cloud=move_points(scene.table_cloud, T),
        obstacle_cloud=move_points(scene.obstacle_cloud, T),
        table_plane=move_plane(scene.table_plane, T),
    )
