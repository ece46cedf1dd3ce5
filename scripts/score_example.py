"""Score sampled grasps on the example capture against its true mesh, per guidance mode.

    python scripts/score_example.py [--checkpoint CKPT] [--num 16] [--modes none,guided,refined]
        [--procedural 0] [--real 0] [--cameras example] [--sim] [--true-surface] [--seed 0]
        [--threads 2] [--config sample.yaml] [--depth-noise M] [--flying-pixels P]
        [--camera-roll DEG] [--camera-aim-offset M] [--voxel M] [--preprocess-set KEY=VALUE ...]
        [--clutter GAP] [--clutter-sides left,right,behind] [--save-captures DIR]
        [--cloud-error] [--csv FILE] [key=value ...]

The example capture (``data/examples/duck_on_table.ply``) is pybullet's duck ray-cast by
``s2hgrasp.capture.example``; its mesh and camera are rebuilt here from the same code and
defaults, so the true object is known. ``--procedural N`` adds N procedural objects (seeds far
from any dataset's) rendered by the same camera and sensor model, upright on the table.
``--real N`` adds the first N of :data:`REAL_MESHES`: meshes shipped with pybullet (a scan of
the Stanford bunny, a teddy bear, a football, a cube and CAD objects of pybullet's random set),
none of which the project trains on, scaled to a hand-held size and put in their most likely
resting pose on the table (trimesh's stable poses), as a user's objects would stand.
``--cameras example,far,low,high,vga`` renders every scene from each of :data:`CAMERAS` (the
example's camera and four the datasets never use) and prints a mean per camera and over all. Each
scene goes through ``scripts/sample.py``'s own path (``prepare_scene``, then
``generate_grasps`` with the capture's labels and RANSAC plane) and its grasps are scored with
``s2hgrasp.metrics`` against the true mesh: penetration depth (cm), GraspTTA penetration volume
(cm³), table penetration, contact (a vertex within 5 mm), fingertips within 5 mm (distal
phalanx zones) and, with ``--sim``, the simulation displacement (cm; gravity along −table
normal, as ``scripts/eval.py``), and the spread of each scene's grasps
(``s2hgrasp.metrics.cloud_diversity``: wrist spread in cm, mean pairwise rotation in degrees,
distinct grasps among the ``--num``). ``key=value`` overrides reach ``SamplingConfig``
(``guidance.scale=0.03``), on top of the ``sampling`` section of a ``scripts/sample.py``
settings file given by ``--config`` (e.g. ``configs/sample/edm_head.yaml``; without it the
library's defaults, one draw per grasp, not ``scripts/sample.py``'s own settings for the default
model: ``--config configs/sample/diverse.yaml`` scores those); use them to tune
guidance on these scenes, never on a benchmark test split. ``--true-surface`` is a diagnostic:
guidance's completion is replaced by ``--true-surface-points`` (1024) points on the true mesh,
so the rows say how far a perfect completion would take guidance (an upper bound no user has;
with ``guidance.object_estimate=completion`` it is what guidance sees; raise
``guidance.surface_points`` with the count, or guidance keeps a random 1024 of them).

The sensor: ``--depth-noise`` sets the renders' depth noise (metres at 1 m, growing as z²; the
example's 0.0015 by default) and ``--flying-pixels P`` gives each depth-edge pixel that chance
of a flying pixel (``s2hgrasp.scenes.sensor``), as a real sensor would; ``--voxel M`` hands on
each capture voxel-downsampled to M metres (open3d ``voxel_down_sample``: one point per occupied
cell, their mean), as many robot pipelines do before a cloud reaches us; ``--preprocess-set``
changes the capture clean-up (``PreprocessConfig``: ``veil_angle_deg=null smooth_neighbours=0
flatten_table=false`` keeps every point as measured). ``--camera-roll DEG`` turns every camera
about its optical axis (90: a phone in portrait) and ``--camera-aim-offset M`` aims it M metres
to the right of the object, level, as a user's camera may be held
(``level_view=none centre_table=false`` samples such a capture as it comes). ``--clutter GAP``
stands a procedural can (6.4 cm across, 15 cm tall) GAP metres from every object on each of
``--clutter-sides`` (to its left and right and behind it, as the camera sees it), in the
render only: the object is picked with ``object_select=centre`` (the camera aims at it) unless
``--preprocess-set`` says otherwise, the cans reach guidance as the capture's obstacles, and
two more columns score the hands against the cans' true meshes by the same protocol (mean
penetration depth, cm, and the share of hands more than 5 mm into one).
A capture the clean-up refuses (as ``scripts/sample.py`` would, with the same one-line reason)
is left out of the table with that reason printed.
``--save-captures DIR`` also writes each rendered capture as ``DIR/CAMERA_SCENE.ply``, to run
``scripts/sample.py`` on it. ``--cloud-error``
prints, instead of sampling, how far the model's input object points lie from the true mesh.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import inspect
import math
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from s2hgrasp.cli import (
    check_config_file,
    check_input_file,
    check_writable_dir,
    fail,
    main_wrapper,
)

PROCEDURAL = ("box", "can", "mug", "bottle", "apple", "cup", "mouse", "banana")
PROCEDURAL_SEED = 90_001  # far from the dataset builder's object seeds
NEIGHBOUR_SEED = 95_001  # the --clutter cans'
CLUTTER_SIDES = ("left", "right", "behind")  # where --clutter stands them, as the camera sees
# (file in pybullet_data, longest side in metres) — watertight after merging vertices.
REAL_MESHES = (
    ("bunny.obj", 0.12),
    ("teddy2_VHACD_CHs.obj", 0.14),
    ("soccerball.obj", 0.08),
    ("cube.obj", 0.06),
    ("random_urdfs/000/000.obj", 0.10),
    ("random_urdfs/003/003.obj", 0.10),
    ("random_urdfs/010/010.obj", 0.10),
    ("random_urdfs/021/021.obj", 0.10),
    ("random_urdfs/042/042.obj", 0.10),
)


@dataclasses.dataclass(frozen=True)
class Sensor:
    """The depth sensor of the rendered captures: Gaussian depth noise (metres at 1 m, growing as
    z²; None: the example capture's) and the probability of a flying pixel at a depth edge
    (``s2hgrasp.scenes.sensor.add_flying_pixels``; 0: none, as in the example), and how it is
    held: turned by ``roll_deg`` about its optical axis (0: image up is world up, as every
    dataset camera; 90: a phone held in portrait) and aimed ``aim_offset`` metres to the right
    of the object's box centre, level (0: at it, as every dataset camera; the object then lies
    off the image centre); ``voxel``: metres, the cloud voxel-downsampled to that cell (0: as
    measured)."""

    depth_noise: float | None = None
    flying_pixels: float = 0.0
    roll_deg: float = 0.0
    aim_offset: float = 0.0
    voxel: float = 0.0


def _real_mesh(name: str, size: float) -> tuple[np.ndarray, np.ndarray]:
    """A pybullet_data mesh scaled to ``size`` (longest side) in its most likely resting pose on
    z = 0: (vertices (V, 3) metres, faces (F, 3))."""
    import os

    import pybullet_data
    import trimesh

    raw = trimesh.load(os.path.join(pybullet_data.getDataPath(), name), force="mesh")
    mesh = trimesh.Trimesh(raw.vertices, raw.faces, process=True)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    mesh.apply_scale(size / float(mesh.extents.max()))
    if not mesh.is_watertight:
        raise RuntimeError(f"{name}: not watertight after merging vertices")
    poses, prob = trimesh.poses.compute_stable_poses(mesh)
    if len(poses) and float(np.max(prob)) > 0:
        mesh.apply_transform(poses[int(np.argmax(prob))])
    v = np.asarray(mesh.vertices, dtype=np.float64)
    v = v - np.array([v[:, 0].mean(), v[:, 1].mean(), v[:, 2].min()])
    return v, np.asarray(mesh.faces)


# Cameras for --cameras: (horizontal distance from the object, height above the table, metres;
# image width, height, pixels; horizontal field of view, degrees), all at the example's
# azimuth, looking at the object's box centre. "example" is the example capture's own camera
# (the middle ring of the dataset's); the others are cameras the datasets never use: twice
# as far, low (15° elevation, below the lowest ring's 27°), high (about 70°, above the top
# ring's 57°), and a VGA sensor at 0.72 m and 34° (the top ring's distance at the lowest
# ring's elevation).
CAMERAS: dict[str, tuple[float, float, int, int, float]] = {
    "example": (0.40, 0.45, 256, 192, 45.0),
    "far": (0.80, 0.60, 256, 192, 45.0),
    "low": (0.55, 0.15, 256, 192, 45.0),
    "high": (0.20, 0.60, 256, 192, 45.0),
    "vga": (0.60, 0.45, 640, 480, 58.0),
}


def _camera(name: str) -> tuple[float, float, int, int, float]:
    """The example capture's defaults for "example" (checked against CAMERAS), else CAMERAS."""
    from s2hgrasp.capture.example import make_example_capture

    p = {k: v.default for k, v in inspect.signature(make_example_capture).parameters.items()}
    example = (p["distance"], p["camera_height"], p["width"], p["height"], p["hfov_deg"])
    if CAMERAS["example"] != example:
        raise RuntimeError(
            f"CAMERAS['example'] {CAMERAS['example']} is not the example's {example}"
        )
    return CAMERAS[name]


def _render(
    vertices: np.ndarray,
    faces: np.ndarray,
    camera: str = "example",
    sensor: Sensor = Sensor(),
    clutter: float | None = None,
    clutter_sides: tuple[str, ...] = CLUTTER_SIDES,
) -> tuple[np.ndarray, np.ndarray, SimpleNamespace | None]:
    """A mesh standing on z = 0 seen by one of :data:`CAMERAS` with the example capture's sensor
    model (depth noise, millimetre quantisation), or ``sensor``'s noise and flying pixels:
    (camera-frame cloud (N, 3), world -> camera extrinsic (4, 4), the neighbours or None).
    clutter: metres; a neighbour (:func:`_neighbours`) stands this far from the object on each
    of ``clutter_sides`` ("right", "left", "behind", as the camera sees it), in the render but
    not in the object (one mesh of them all); the camera aims at the object."""
    from s2hgrasp.capture.example import make_example_capture
    from s2hgrasp.capture.io import depth_to_points
    from s2hgrasp.scenes.cameras import CameraIntrinsics, look_at
    from s2hgrasp.scenes.raycast import SceneRaycaster
    from s2hgrasp.scenes.sensor import add_flying_pixels

    p = {k: v.default for k, v in inspect.signature(make_example_capture).parameters.items()}
    d, height, width, rows, hfov = _camera(camera)
    intr = CameraIntrinsics.from_fov(width=width, height=rows, hfov_deg=hfov)
    phi = math.radians(p["azimuth_deg"])
    target = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    eye = np.array([target[0] + d * math.cos(phi), target[1] + d * math.sin(phi), 0.0])
    eye[2] = height
    right = np.array([-math.sin(phi), math.cos(phi), 0.0])  # seen from eye, to the right
    neighbour = None
    if clutter is not None:
        away = np.array([-math.cos(phi), -math.sin(phi), 0.0])  # seen from eye, behind
        sides = {"right": right, "left": -right, "behind": away}
        neighbour = _neighbours(vertices, [sides[x] for x in clutter_sides], gap=clutter)
        faces = np.concatenate([faces, neighbour.faces + len(vertices)])
        vertices = np.concatenate([vertices, neighbour.vertices])
    caster = SceneRaycaster(object_vertices=vertices, object_faces=faces, nthreads=1)
    extrinsic = look_at(eye=eye, target=target + sensor.aim_offset * right)
    if sensor.roll_deg:
        a = math.radians(sensor.roll_deg)
        roll = np.eye(4)
        roll[:2, :2] = [[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]]
        extrinsic = roll @ extrinsic
    noise = p["depth_noise_std"] if sensor.depth_noise is None else sensor.depth_noise
    render = caster.render(
        intrinsics=intr,
        extrinsic=extrinsic,
        depth_noise_std=noise,
        rng=np.random.default_rng(p["seed"]),
    )
    depth = render.depth
    if sensor.flying_pixels > 0:
        depth = add_flying_pixels(
            depth, probability=sensor.flying_pixels, rng=np.random.default_rng(p["seed"] + 1)
        )
    depth_mm = np.where(np.isfinite(depth), np.round(depth * 1000.0), 0.0)
    depth_mm = np.clip(depth_mm, 0, 65535).astype(np.uint16)
    depth_m = (depth_mm.astype(np.float64) * 1e-3).astype(np.float32)
    depth_m[depth_mm == 0] = np.nan
    cloud = depth_to_points(depth=depth_m, intrinsics=intr)
    if sensor.voxel > 0:
        import open3d as o3d

        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(cloud.astype(np.float64)))
        cloud = np.asarray(pc.voxel_down_sample(sensor.voxel).points, dtype=np.float32)
    return cloud, extrinsic, neighbour


def _neighbours(vertices: np.ndarray, sides: list[np.ndarray], *, gap: float) -> SimpleNamespace:
    """The neighbours of ``--clutter``, one mesh: on each side (a horizontal unit vector), a
    procedural can (6.4 cm across, 15 cm tall, a seed no dataset uses) standing on z = 0,
    ``gap`` metres beyond the object's farthest point that way, its axis in line with the
    object's box centre."""
    from s2hgrasp.objects import make_object

    can = make_object("can", NEIGHBOUR_SEED)
    v = np.asarray(can.vertices, dtype=np.float64)
    v = v - np.array([*(0.5 * (v.min(axis=0) + v.max(axis=0)))[:2], v[:, 2].min()])
    f = np.asarray(can.faces)
    centre = 0.5 * (vertices.min(axis=0) + vertices.max(axis=0))
    parts_v, parts_f = [], []
    for side in sides:
        reach = float(((vertices[:, :2] - centre[:2]) @ side[:2]).max())  # the object's edge
        radius = float((v[:, :2] @ side[:2]).max())
        offset = centre[:2] + (reach + gap + radius) * side[:2]
        parts_f.append(f + len(parts_v) * len(v))
        parts_v.append(v + np.array([*offset, 0.0]))
    return SimpleNamespace(vertices=np.concatenate(parts_v), faces=np.concatenate(parts_f))


def _scenes(
    procedural: int,
    real: int = 0,
    camera: str = "example",
    sensor: Sensor = Sensor(),
    clutter: float | None = None,
    clutter_sides: tuple[str, ...] = CLUTTER_SIDES,
) -> list[tuple]:
    """(name, cloud, mesh vertices (world), faces, extrinsic, neighbour or None) of the duck and
    the objects, seen by ``camera`` (one of :data:`CAMERAS`) through ``sensor`` (the example's
    by default), with ``clutter``'s neighbours round each (:func:`_render`)."""
    from s2hgrasp.capture.example import duck_mesh
    from s2hgrasp.capture.io import read_capture
    from s2hgrasp.objects import make_object

    v, f = duck_mesh()
    cloud, extrinsic, near = _render(v, f, camera, sensor, clutter, clutter_sides)
    if camera == "example" and sensor == Sensor() and clutter is None:
        shipped = read_capture("data/examples/duck_on_table.ply").points
        if shipped.shape != cloud.shape or not np.allclose(shipped, cloud, atol=1e-6):
            raise RuntimeError("the duck example no longer matches its generator")
    out = [("duck", cloud, v, f, extrinsic, near)]
    for i in range(procedural):
        obj = make_object(PROCEDURAL[i % len(PROCEDURAL)], PROCEDURAL_SEED + i)
        v = np.asarray(obj.vertices, dtype=np.float64)
        v = v - np.array([0.0, 0.0, v[:, 2].min()])
        cloud, extrinsic, near = _render(
            v, np.asarray(obj.faces), camera, sensor, clutter, clutter_sides
        )
        out.append((obj.object_id, cloud, v, np.asarray(obj.faces), extrinsic, near))
    for name, size in REAL_MESHES[:real]:
        v, f = _real_mesh(name, size)
        cloud, extrinsic, near = _render(v, f, camera, sensor, clutter, clutter_sides)
        label = name.rsplit("/", 1)[-1].split(".")[0].split("_")[0][:14]
        out.append((label, cloud, v, f, extrinsic, near))
    return out


def _tip_labels(hand) -> np.ndarray:
    """(V,) int: finger 0..4 for the distal-phalanx zone vertices, −1 elsewhere."""
    from s2hgrasp.hand.zones import fingertip_labels

    return fingertip_labels(zones=hand.contact_zones, num_vertices=hand.num_vertices)


def _true_surface(mesh, extrinsic: np.ndarray, count: int = 1024) -> np.ndarray:
    """(count, 3) points on the true mesh (area-weighted, seeded), camera frame
    (``--true-surface``)."""
    import trimesh

    tm = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    pts, _ = trimesh.sample.sample_surface(tm, count, seed=0)
    return np.asarray(pts) @ extrinsic[:3, :3].T + extrinsic[:3, 3]


@contextlib.contextmanager
def _completion_replaced(points: np.ndarray | None):
    """With ``points`` (--true-surface), guidance's completion is those points instead of the
    model's: a diagnostic of what the completion costs, never a generator's input."""
    if points is None:
        yield
        return
    import torch

    import s2hgrasp.guidance.guided as guided

    real = guided.guidance_problem

    def patched(**kwargs):
        ref = kwargs["points"]
        kwargs["completion"] = torch.as_tensor(points, dtype=ref.dtype, device=ref.device)[None]
        return real(**kwargs)

    guided.guidance_problem = patched
    try:
        yield
    finally:
        guided.guidance_problem = real


def _scored(grasps, mesh, metrics, *, faces, plane, tips, extrinsic) -> list:
    """``s2hgrasp.metrics.score_grasps`` of one scene's grasps against ``mesh`` (world frame,
    placed by ``extrinsic``), gravity against the table normal as the protocol says."""
    from s2hgrasp.metrics import score_grasps

    return score_grasps(
        hand_vertices=grasps.vertices.astype(np.float64),
        hand_faces=faces,
        objects=[mesh] * len(grasps.hand),
        plane=plane,
        vertex_finger=tips,
        object_poses=np.stack([extrinsic] * len(grasps.hand)),
        gravity=None,  # the protocol's 9.8 m/s² against the table normal
        metrics=metrics,
        workers=0,
        progress=False,
    )


# The per-scene columns of the printed table and of --csv, in order after mode, camera, scene.
COLUMNS = (
    "wall_s",
    "depth_cm",
    "volume_cm3",
    "table_ok_pct",
    "contact_pct",
    "three_tips_pct",
    "gap_mm",
    "clearance_mm",
    "displacement_cm",
    "wrist_spread_cm",
    "rotation_deg",
    "distinct",
)


# With --clutter, after COLUMNS: the mean penetration depth of the hands into the neighbour
# (cm) and the share of hands more than NEIGHBOUR_HIT_CM into it.
CLUTTER_COLUMNS = ("neighbour_depth_cm", "neighbour_hit_pct")
NEIGHBOUR_HIT_CM = 0.5


def _write_csv(path: str, records: list[tuple], *, clutter: bool = False) -> None:
    """(mode, camera, scene, *COLUMNS[, *CLUTTER_COLUMNS]) rows to ``path``, written whole or
    not at all."""
    import csv

    from s2hgrasp.io import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(
            ("mode", "camera", "scene", *COLUMNS, *(CLUTTER_COLUMNS if clutter else ()))
        )
        for mode, camera, name, row in records:
            writer.writerow((mode, camera, name, *(f"{float(x):.6g}" for x in row)))


def _print_cloud_error(scenes: list[tuple]) -> None:
    """How far the model's input object points lie from the true surface, per scene and camera
    (mm; the share of points more than 2 and 5 mm off), with the clean-up's point counts."""
    from s2hgrasp.geometry import MeshQuery

    print(
        f"{'camera':8s} {'scene':14s} {'object pts':>10s} {'veil pts':>8s} {'mean mm':>8s} "
        f"{'>2mm %':>7s} {'>5mm %':>7s}"
    )
    rows: dict[str, list[tuple]] = {}
    for camera, name, scene, mesh, extrinsic, _plane, _truth, _near in scenes:
        pts = scene.points[scene.labels == 1].astype(np.float64)
        world = (pts - extrinsic[:3, 3]) @ extrinsic[:3, :3]
        d = MeshQuery(mesh.vertices, mesh.faces, nthreads=1).distance(world)
        row = (
            scene.stats.object_points,
            scene.stats.veil_points,
            1000 * d.mean(),
            100 * np.mean(d > 0.002),
            100 * np.mean(d > 0.005),
        )
        rows.setdefault(camera, []).append(row)
        print(
            f"{camera:8s} {name:14s} {row[0]:10d} {row[1]:8d} {row[2]:8.3f} {row[3]:7.2f} "
            f"{row[4]:7.2f}",
            flush=True,
        )
    groups = list(rows.items())
    if len(rows) > 1:
        groups.append(("all", [r for group in rows.values() for r in group]))
    for camera, group in groups:
        r = np.mean(group, axis=0)
        print(
            f"{camera:8s} {'mean':14s} {r[0]:10.1f} {r[1]:8.1f} {r[2]:8.3f} {r[3]:7.2f} {r[4]:7.2f}"
        )


@main_wrapper("score_example.py")
def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--checkpoint", help="checkpoint (default: the shipped small model)")
    p.add_argument("--num", type=int, default=16, help="grasps per scene")
    p.add_argument("--modes", default="none,guided,refined", help="guidance modes to compare")
    p.add_argument("--procedural", type=int, default=0, help="procedural objects to add")
    p.add_argument(
        "--real", type=int, default=0, help=f"pybullet meshes to add (0-{len(REAL_MESHES)})"
    )
    p.add_argument("--sim", action="store_true", help="also score the simulation displacement")
    p.add_argument(
        "--true-surface",
        action="store_true",
        help="diagnostic upper bound: guidance's completion is points of the true mesh",
    )
    p.add_argument(
        "--true-surface-points",
        type=int,
        default=1024,
        help="points of the true mesh for --true-surface (default 1024)",
    )
    p.add_argument(
        "--cameras",
        default="example",
        help=f"comma-separated cameras to render every scene with ({', '.join(CAMERAS)})",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=2, help="torch threads (timing)")
    p.add_argument("--config", help="scripts/sample.py settings (YAML); its sampling section")
    p.add_argument("overrides", nargs="*", help="key=value overrides of SamplingConfig")
    p.add_argument(
        "--depth-noise",
        type=float,
        help="depth noise of the rendered captures, metres at 1 m (default: the example's 0.0015)",
    )
    p.add_argument(
        "--flying-pixels",
        type=float,
        default=0.0,
        help="probability of a flying pixel at each depth-edge pixel of the renders (default 0)",
    )
    p.add_argument(
        "--camera-roll",
        type=float,
        default=0.0,
        metavar="DEG",
        help="turn every camera by DEG about its optical axis (default 0; 90: portrait)",
    )
    p.add_argument(
        "--camera-aim-offset",
        type=float,
        default=0.0,
        metavar="M",
        help="aim every camera M metres to the right of the object (default 0)",
    )
    p.add_argument(
        "--voxel",
        type=float,
        default=0.0,
        metavar="M",
        help="voxel-downsample every capture to M metres before sampling (default 0: as measured)",
    )
    p.add_argument(
        "--preprocess-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a PreprocessConfig field for every capture (e.g. veil_angle_deg=null)",
    )
    p.add_argument(
        "--cloud-error",
        action="store_true",
        help="print how far the model's input object points lie from the true mesh, and stop",
    )
    p.add_argument(
        "--clutter",
        type=float,
        metavar="GAP",
        help="stand a can GAP metres from every object on each --clutter-sides (neighbours the "
        "hands must keep out of; the object is picked with object_select=centre unless set)",
    )
    p.add_argument(
        "--clutter-sides",
        default=",".join(CLUTTER_SIDES),
        help=f"where --clutter stands its cans, as the camera sees ({','.join(CLUTTER_SIDES)})",
    )
    p.add_argument(
        "--save-captures",
        metavar="DIR",
        help="also write every rendered capture as DIR/CAMERA_SCENE.ply (for scripts/sample.py)",
    )
    p.add_argument("--csv", help="also write every scene's row of the table to this CSV file")
    args = p.parse_args(argv)
    if args.clutter is not None and not (
        math.isfinite(args.clutter) and 0.0 <= args.clutter <= 0.3
    ):
        fail(f"--clutter must be between 0 and 0.3 m, got {args.clutter}")
    sides = tuple(x.strip() for x in args.clutter_sides.split(",") if x.strip())
    if not sides or any(x not in CLUTTER_SIDES for x in sides) or len(set(sides)) < len(sides):
        fail(f"--clutter-sides: pick distinct sides from {', '.join(CLUTTER_SIDES)}")
    if args.depth_noise is not None and not (
        math.isfinite(args.depth_noise) and args.depth_noise >= 0
    ):
        fail(f"--depth-noise must be >= 0, got {args.depth_noise}")
    if not (math.isfinite(args.voxel) and 0.0 <= args.voxel <= 0.05):
        fail(f"--voxel must be between 0 and 0.05 m, got {args.voxel}")
    if not 0.0 <= args.flying_pixels <= 1.0:
        fail(f"--flying-pixels must be in [0, 1], got {args.flying_pixels}")
    if not math.isfinite(args.camera_roll):
        fail(f"--camera-roll must be finite, got {args.camera_roll}")
    if not (math.isfinite(args.camera_aim_offset) and abs(args.camera_aim_offset) <= 0.5):
        fail(f"--camera-aim-offset must be within ±0.5 m, got {args.camera_aim_offset}")
    if not 0 <= args.real <= len(REAL_MESHES):
        fail(f"--real must be between 0 and {len(REAL_MESHES)}")
    cameras = [c.strip() for c in args.cameras.split(",") if c.strip()]
    unknown = [c for c in cameras if c not in CAMERAS]
    if unknown or not cameras:
        fail(
            f"--cameras: unknown {', '.join(unknown) or '(none given)'}; "
            f"pick from {', '.join(CAMERAS)}"
        )
    if args.true_surface_points < 16:
        fail(f"--true-surface-points must be >= 16, got {args.true_surface_points}")
    from s2hgrasp.capture.preprocess import PreprocessConfig
    from s2hgrasp.config import ConfigError, load_config

    settings = tuple(args.preprocess_set)
    if args.clutter is not None and not any(x.startswith("object_select=") for x in settings):
        settings = ("object_select=centre", *settings)  # the camera aims at the object
    try:
        preprocess = load_config(PreprocessConfig, None, settings)
        preprocess.validate()
    except (ConfigError, ValueError) as exc:
        fail(f"--preprocess-set: {exc}")
    if args.csv:
        if Path(args.csv).is_dir():
            fail(f"--csv {args.csv} is a folder")
        check_writable_dir(Path(args.csv).parent, what="--csv")
    if args.save_captures:
        Path(args.save_captures).mkdir(parents=True, exist_ok=True)
        check_writable_dir(Path(args.save_captures), what="--save-captures")
    if args.checkpoint:
        check_input_file(args.checkpoint, what="checkpoint")
    if args.config:
        check_config_file(args.config)
    import torch

    from s2hgrasp.capture.errors import InputError
    from s2hgrasp.capture.pipeline import load_sampling_model
    from s2hgrasp.capture.preprocess import prepare_scene
    from s2hgrasp.data.builder import table_plane_in_camera
    from s2hgrasp.evaluation.run import per_cloud_diversity
    from s2hgrasp.inference import generate_grasps
    from s2hgrasp.pretrained import SHIPPED_CHECKPOINT
    from s2hgrasp.sampling import SamplingConfig

    torch.set_num_threads(args.threads)
    if args.config:
        from s2hgrasp.capture.pipeline import SampleConfig

        overrides = tuple(f"sampling.{o}" for o in args.overrides)
        base = load_config(SampleConfig, args.config, overrides).sampling
    else:
        base = load_config(SamplingConfig, None, tuple(args.overrides))
    model = load_sampling_model(args.checkpoint or SHIPPED_CHECKPOINT, device="cpu")
    tips = _tip_labels(model.hand)
    faces = model.hand.faces.cpu().numpy()
    scenes = []
    for camera in cameras:
        sensor = Sensor(
            depth_noise=args.depth_noise,
            flying_pixels=args.flying_pixels,
            roll_deg=args.camera_roll,
            aim_offset=args.camera_aim_offset,
            voxel=args.voxel,
        )
        rendered = _scenes(args.procedural, args.real, camera, sensor, args.clutter, sides)
        for name, cloud, v, f, extrinsic, near in rendered:
            if args.save_captures:
                from s2hgrasp.capture.example import write_ply

                write_ply(Path(args.save_captures) / f"{camera}_{name}.ply", cloud)
            try:
                scene = prepare_scene(cloud, units="m", config=preprocess)
            except InputError as err:  # as sample.py would refuse it: said, and left out
                print(f"skipped {camera} {name}: {err}", flush=True)
                continue
            mesh = SimpleNamespace(vertices=v, faces=f)
            truth = (
                _true_surface(mesh, extrinsic, args.true_surface_points)
                if args.true_surface
                else None
            )
            plane = table_plane_in_camera(extrinsic)
            scenes.append((camera, name, scene, mesh, extrinsic, plane, truth, near))
    if not scenes:
        fail("every capture was refused by the clean-up (the lines above say why)")
    if args.cloud_error:
        _print_cloud_error(scenes)
        return 0
    header = (
        f"{'mode':8s} {'camera':8s} {'scene':14s} {'wall s':>7s} {'depth cm':>8s} {'vol cm3':>8s} "
        f"{'table ok%':>9s} {'contact%':>8s} {'3tips%':>7s} {'dist mm':>8s} {'clear mm':>8s}"
        f" {'disp cm':>7s} {'wrist cm':>8s} {'rot deg':>7s} {'distinct':>8s}"
        + (f" {'nbr cm':>7s} {'nbr hit%':>8s}" if args.clutter is not None else "")
    )
    metric_names = ("penetration_depth", "penetration_volume", "contact", "table_penetration")
    if args.sim:
        metric_names += ("displacement",)
    print(header)
    records: list[tuple] = []
    for mode in args.modes.split(","):
        config = dataclasses.replace(
            base, guidance=dataclasses.replace(base.guidance, mode=mode.strip())
        )
        rows: dict[str, list[tuple]] = {c: [] for c in cameras}
        for camera, name, scene, mesh, extrinsic, plane, truth, near in scenes:
            t0 = time.perf_counter()
            with _completion_replaced(truth):
                g = generate_grasps(
                    scene.points,
                    model,
                    num=args.num,
                    config=config,
                    seed=args.seed,
                    point_labels=scene.labels,
                    table_plane=scene.table_plane,
                    view_rotation=scene.view_rotation,
                    obstacle_points=scene.obstacle_cloud,
                )
            wall = time.perf_counter() - t0
            posed = dict(faces=faces, plane=plane, tips=tips, extrinsic=extrinsic)
            m = _scored(g, mesh, metric_names, **posed)
            from scipy.spatial import cKDTree

            div = per_cloud_diversity(hands=np.asarray(g.hand)[None], hand=model.hand)[0]
            tree = cKDTree(scene.object_cloud.astype(np.float64))
            dist = [tree.query(v.astype(np.float64))[0].min() for v in g.vertices]
            clear = [scene.heights(v).min() for v in g.vertices]
            row = (
                wall,
                np.mean([x.penetration_depth_cm for x in m]),
                np.mean([x.penetration_volume_cm3 for x in m]),
                100 * np.mean([x.table_penetration_cm <= 0.5 for x in m]),
                100 * np.mean([bool(x.contact) for x in m]),
                100 * np.mean([x.fingers_in_contact >= 3 for x in m]),
                1000 * np.mean(dist),
                1000 * np.mean(clear),
                np.mean([x.displacement_cm for x in m]) if args.sim else float("nan"),
                100 * div.wrist_spread,
                np.rad2deg(div.rotation_spread),
                div.distinct,
            )
            if near is not None:  # how far the hands go into the neighbour, the same protocol
                into = _scored(g, near, ("penetration_depth",), **posed)
                depth = np.array([x.penetration_depth_cm for x in into])
                row = (*row, depth.mean(), 100 * np.mean(depth > NEIGHBOUR_HIT_CM))
            rows[camera].append(row)
            records.append((mode.strip(), camera, name, row))
            print(
                f"{mode:8s} {camera:8s} {name:14s} {row[0]:7.2f} {row[1]:8.3f} {row[2]:8.3f} "
                f"{row[3]:9.1f} {row[4]:8.1f} {row[5]:7.1f} {row[6]:8.2f} {row[7]:8.2f} "
                f"{row[8]:7.2f} {row[9]:8.2f} {row[10]:7.1f} {row[11]:8d}"
                + (f" {row[12]:7.3f} {row[13]:8.1f}" if near is not None else ""),
                flush=True,
            )
        groups = [(c, rows[c]) for c in cameras]
        if len(cameras) > 1:
            groups.append(("all", [r for c in cameras for r in rows[c]]))
        for camera, group in groups:
            if len(group) < 2:
                continue
            r = np.mean(group, axis=0)
            print(
                f"{mode:8s} {camera:8s} {'mean':14s} {r[0]:7.2f} {r[1]:8.3f} {r[2]:8.3f} "
                f"{r[3]:9.1f} {r[4]:8.1f} {r[5]:7.1f} {r[6]:8.2f} {r[7]:8.2f} {r[8]:7.2f} "
                f"{r[9]:8.2f} {r[10]:7.1f} {r[11]:8.2f}"
                + (f" {r[12]:7.3f} {r[13]:8.1f}" if len(r) > len(COLUMNS) else ""),
                flush=True,
            )
    if args.csv:
        _write_csv(args.csv, records, clutter=args.clutter is not None)
        print(f"wrote {args.csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
