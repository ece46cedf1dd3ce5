"""Headless rendering of triangle meshes and point clouds to PNG, on the CPU.

Uses pybullet's software rasteriser (TinyRenderer, ``p.ER_TINY_RENDERER`` in a
``p.DIRECT`` client), so it needs no display and no GPU. Meshes go to pybullet as arrays
(``createVisualShape(GEOM_MESH, vertices=, indices=, normals=)``, no OBJ files) with
area-weighted per-vertex normals (smooth shading), split into pieces below pybullet's
per-shape vertex limit; a point cloud becomes one mesh of small octahedra per colour. The
camera frames all geometry automatically from a viewing direction.

``render_meshes`` is the general entry (objects, grasps, clouds); ``render_open_hand_gallery``
draws the shipped open hand in its demo poses and shapes plus a contact sheet.
"""

from __future__ import annotations

import contextlib
import gc
import os
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np

from s2hgrasp.io import atomic_path


class RenderMesh(NamedTuple):
    """vertices: (V, 3) float metres; faces: (F, 3) int; rgba: 4 floats in [0, 1]."""

    vertices: np.ndarray
    faces: np.ndarray
    rgba: tuple[float, float, float, float]


class RenderPoints(NamedTuple):
    """points: (N, 3) float metres; rgba: 4 floats in [0, 1]; radius: metres."""

    points: np.ndarray
    rgba: tuple[float, float, float, float]
    radius: float = 0.002


@dataclass(frozen=True)
class View:
    """A camera looking at the centre of the scene's bounding box.

    direction: (3,) from the target toward the eye (any length); up: (3,) world up hint.
    fov_deg: vertical field of view; margin: extra room around the bounding sphere (×).
    """

    direction: tuple[float, float, float] = (0.4, -1.0, -0.6)
    up: tuple[float, float, float] = (1.0, 0.0, 0.0)
    fov_deg: float = 30.0
    margin: float = 1.08
    target: tuple[float, float, float] | None = None  # fixed look-at point (else bbox centre)
    distance: float | None = None  # fixed eye distance, metres (else fit the bounding sphere)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    sys.stdout.flush()
    saved = os.dup(1)
    with open(os.devnull, "wb") as null:
        os.dup2(null.fileno(), 1)
        try:
            yield
        finally:
            os.dup2(saved, 1)
            os.close(saved)


@contextlib.contextmanager
def _gc_paused() -> Iterator[None]:
    """Pause the cyclic garbage collector: turning arrays into the nested lists pybullet takes
    allocates ~10^4 lists per mesh, which sets off collections that walk the whole heap (torch
    makes it large) and cost ten times the conversion itself."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def _vertex_normals(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted unit vertex normals: vertices (V, 3), faces (F, 3) -> (V, 3)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    fn = np.cross(b - a, c - a)  # area-weighted
    ids = faces.reshape(-1)
    vn = np.stack(
        [
            np.bincount(ids, weights=np.repeat(fn[:, k], 3), minlength=len(vertices))
            for k in range(3)
        ],
        axis=1,
    )
    norm = np.linalg.norm(vn, axis=1, keepdims=True)
    return vn / np.where(norm > 0, norm, 1.0)


# pybullet refuses a visual shape of more than 131072 vertices; stay well below it.
_MAX_SHAPE_VERTICES = 65536


def _mesh_pieces(
    vertices: np.ndarray, faces: np.ndarray, max_vertices: int = _MAX_SHAPE_VERTICES
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Split a mesh into pieces of at most ``max_vertices`` vertices (faces kept whole, each
    piece re-indexed): yields (vertices (V', k), faces (F', 3))."""
    if len(vertices) <= max_vertices:
        yield vertices, faces
        return
    per_piece = max(max_vertices // 3, 1)
    for start in range(0, len(faces), per_piece):
        f = faces[start : start + per_piece]
        used, inverse = np.unique(f.reshape(-1), return_inverse=True)
        yield vertices[used], inverse.reshape(-1, 3)


def _octahedra(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """One octahedron of circumradius ``radius`` per point: (6N, 3) vertices, (8N, 3) faces."""
    corners = radius * np.array(
        [[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], dtype=float
    )
    tris = np.array(
        [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    )
    verts = (points[:, None, :] + corners[None]).reshape(-1, 3)
    faces = (tris[None] + 6 * np.arange(len(points))[:, None, None]).reshape(-1, 3)
    return verts, faces


def render_meshes(
    *,
    meshes: Sequence[RenderMesh | tuple[np.ndarray, np.ndarray, Sequence[float]]],
    point_clouds: Sequence[RenderPoints] = (),
    view: View | None = None,
    width: int = 640,
    height: int = 480,
    background: tuple[int, int, int] = (255, 255, 255),
    shadow: bool = False,
) -> np.ndarray:
    """Rasterise meshes and point clouds with TinyRenderer; returns an (H, W, 3) uint8 image.

    meshes: (vertices (V, 3) metres, faces (F, 3), rgba) triples; point_clouds: RenderPoints.
    """
    import pybullet as p
    from pybullet_utils import bullet_client

    view = View() if view is None else view
    items = [RenderMesh(*m) for m in meshes]
    for cloud in point_clouds:
        pts = np.asarray(cloud.points, dtype=np.float64).reshape(-1, 3)
        if len(pts):
            items.append(RenderMesh(*_octahedra(pts, cloud.radius), cloud.rgba))
    if not items:
        raise ValueError("render_meshes: nothing to draw (no meshes and no points)")
    all_v = np.concatenate([np.asarray(m.vertices, dtype=np.float64) for m in items])
    lo, hi = all_v.min(axis=0), all_v.max(axis=0)
    centre = 0.5 * (lo + hi)
    radius = max(0.5 * float(np.linalg.norm(hi - lo)), 1e-3)
    direction = np.asarray(view.direction, dtype=np.float64)
    direction = direction / np.linalg.norm(direction)
    half_fov = np.deg2rad(min(view.fov_deg, view.fov_deg * width / height)) / 2.0
    distance = view.margin * radius / np.sin(half_fov)
    if view.target is not None:
        centre = np.asarray(view.target, dtype=np.float64)
    if view.distance is not None:
        distance = float(view.distance)
        radius = max(radius, distance / 2)
    eye = centre + distance * direction

    with _quiet_stdout():  # pybullet's C code prints its argv on connect
        client = bullet_client.BulletClient(connection_mode=p.DIRECT)
    try:
        for m in items:
            v = np.asarray(m.vertices, dtype=np.float64).reshape(-1, 3)
            f = np.asarray(m.faces, dtype=np.int64).reshape(-1, 3)
            # normals and positions travel together, so a piece keeps its smooth shading
            vn = np.concatenate([v, _vertex_normals(v, f)], axis=1)  # (V, 6)
            for piece, piece_faces in _mesh_pieces(vn, f):
                with _gc_paused():
                    shape = client.createVisualShape(
                        p.GEOM_MESH,
                        vertices=piece[:, :3].tolist(),
                        normals=piece[:, 3:].tolist(),
                        indices=piece_faces.reshape(-1).tolist(),
                        rgbaColor=list(m.rgba),
                        meshScale=[1, 1, 1],
                    )
                client.createMultiBody(baseMass=0, baseVisualShapeIndex=shape)
        view_matrix = client.computeViewMatrix(
            cameraEyePosition=eye.tolist(),
            cameraTargetPosition=centre.tolist(),
            cameraUpVector=list(view.up),
        )
        proj = client.computeProjectionMatrixFOV(
            fov=view.fov_deg,
            aspect=width / height,
            nearVal=max(distance - 2 * radius, 1e-3),
            farVal=distance + 2 * radius,
        )
        light = (eye - centre) + 0.6 * radius * np.cross(direction, np.asarray(view.up, float))
        _, _, rgba, _, seg = client.getCameraImage(
            width=width,
            height=height,
            viewMatrix=view_matrix,
            projectionMatrix=proj,
            renderer=p.ER_TINY_RENDERER,
            lightDirection=light.tolist(),
            lightColor=[1.0, 1.0, 1.0],
            lightAmbientCoeff=0.35,
            lightDiffuseCoeff=0.75,
            lightSpecularCoeff=0.1,
            shadow=int(shadow),
        )
    finally:
        client.disconnect()
    image = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()
    empty = np.asarray(seg).reshape(height, width) < 0
    image[empty] = background
    return image


def save_png(*, image: np.ndarray, path: str | Path) -> Path:
    """Write an (H, W, 3) uint8 image as PNG, atomically; returns the path."""
    from PIL import Image

    path = Path(path)
    with atomic_path(path) as tmp:
        Image.fromarray(np.asarray(image, dtype=np.uint8)).save(tmp, format="PNG")
    return path


def contact_sheet(
    *, images: Sequence[np.ndarray], labels: Sequence[str], columns: int = 4
) -> np.ndarray:
    """Tile equally sized (H, W, 3) images in a grid with a caption under each."""
    from PIL import Image, ImageDraw

    if not images or len(images) != len(labels):
        raise ValueError("contact_sheet: need one label per image and at least one image")
    h, w = images[0].shape[:2]
    caption = 22
    rows = (len(images) + columns - 1) // columns
    sheet = Image.new("RGB", (columns * w, rows * (h + caption)), (255, 255, 255))
    draw = ImageDraw.Draw(sheet)
    for i, (img, label) in enumerate(zip(images, labels, strict=True)):
        r, c = divmod(i, columns)
        sheet.paste(Image.fromarray(img), (c * w, r * (h + caption)))
        draw.text((c * w + 8, r * (h + caption) + h + 4), label, fill=(0, 0, 0))
    return np.asarray(sheet)


SKIN_RGBA = (0.93, 0.75, 0.62, 1.0)


@dataclass(frozen=True)
class HandGallery:
    """PNG paths written by ``render_open_hand_gallery``: one per view, and the contact sheet."""

    images: tuple[Path, ...]
    contact_sheet: Path


def render_open_hand_gallery(*, out_dir: str | Path, size: int = 480) -> HandGallery:
    """Render the shipped open hand: flat, fist, pinch and β0 = ±2, finger length ±2.

    Skinning goes through ``s2hgrasp.hand.load_hand("open")``; the demo poses come from
    ``s2hgrasp.hand.open_hand.demo_pose``. Writes ``<out_dir>/<name>.png`` and
    ``<out_dir>/contact_sheet.png``.
    """
    import torch

    from s2hgrasp.hand import load_hand
    from s2hgrasp.hand.open_hand import OpenHandAsset, demo_pose

    out_dir = Path(out_dir)
    hand = load_hand("open")
    asset = OpenHandAsset.load()
    faces = hand.faces.cpu().numpy()
    palm_view = View(direction=(0.45, -1.0, -0.55), up=(1.0, 0.0, 0.0))
    side_view = View(direction=(0.25, -0.35, -1.0), up=(1.0, 0.0, 0.0))
    cases: list[tuple[str, str, dict[int, float], View]] = [
        ("flat", "flat", {}, palm_view),
        ("flat_back", "flat", {}, View(direction=(0.3, 1.0, 0.5), up=(1.0, 0.0, 0.0))),
        ("fist", "fist", {}, side_view),
        ("pinch", "pinch", {}, side_view),
        ("scale_minus2", "flat", {0: -2.0}, palm_view),
        ("scale_plus2", "flat", {0: 2.0}, palm_view),
        ("finger_length_minus2", "flat", {3: -2.0}, palm_view),
        ("finger_length_plus2", "flat", {3: 2.0}, palm_view),
    ]
    rest = (
        hand(
            betas=torch.zeros(1, 10),
            hand_pose=torch.zeros(1, 45),
            global_orient=torch.zeros(1, 3),
            transl=torch.zeros(1, 3),
        )
        .vertices[0]
        .detach()
        .cpu()
        .numpy()
    )
    lo, hi = rest.min(axis=0), rest.max(axis=0)
    # shape variants share one camera, so their sizes compare
    shape_view = View(
        direction=palm_view.direction,
        up=palm_view.up,
        target=tuple(0.5 * (lo + hi)),
        distance=1.25 * 0.5 * float(np.linalg.norm(hi - lo)) / np.sin(np.deg2rad(15.0)),
    )
    cases = [(n, p, b, shape_view if b else v) for n, p, b, v in cases]
    poses = {name: demo_pose(asset=asset, name=name) for name in ("flat", "fist", "pinch")}
    images, labels, paths = [], [], []
    for name, pose_name, beta, view in cases:
        betas = torch.zeros(1, 10)
        for k, value in beta.items():
            betas[0, k] = value
        out = hand(
            betas=betas,
            hand_pose=torch.as_tensor(poses[pose_name], dtype=torch.float32)[None],
            global_orient=torch.zeros(1, 3),
            transl=torch.zeros(1, 3),
        )
        vertices = out.vertices[0].detach().cpu().numpy().astype(np.float64)
        image = render_meshes(
            meshes=[RenderMesh(vertices, faces, SKIN_RGBA)], view=view, width=size, height=size
        )
        paths.append(save_png(image=image, path=out_dir / f"{name}.png"))
        images.append(image)
        labels.append(name.replace("_", " ") + (f"  beta={beta}" if beta else ""))
    sheet = save_png(
        image=contact_sheet(images=images, labels=labels, columns=4),
        path=out_dir / "contact_sheet.png",
    )
    return HandGallery(images=tuple(paths), contact_sheet=sheet)
