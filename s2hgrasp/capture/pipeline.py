"""One real capture in, grasps out: the library side of ``scripts/sample.py``.

``sample_capture`` reads the input (``s2hgrasp.capture.io``), prepares the model's cloud
(``s2hgrasp.capture.preprocess``), samples grasps (``s2hgrasp.inference.generate_grasps``) and
writes into ``out_dir``:

- ``grasp_000.obj`` … one closed hand mesh per grasp, camera frame, metres;
- ``grasps.json``: every grasp's 61-vector and its named fields (betas, hand_pose,
  global_orient, transl), the wrist and fingertip positions, its clearance above the table
  plane and its distance to the object points, plus the table plane, the input, the
  preprocessing counts, the sampling settings and ``per_cloud_diversity``, the spread of the K
  grasps (:func:`per_cloud_block`; null for K = 1); all camera frame (OpenCV), metres / radians;
- ``cloud.npz``: the model's input cloud (``points``, ``labels``, ``table_plane``) and the
  points of the other things on the table the hands were kept out of (``obstacle_points``);
- ``scene.png``: the object points, the table and every hand from two viewpoints side by side,
  grasp k in colour k of ``s2hgrasp.viz.palette`` (``s2hgrasp.viz.grasp_views``);
- ``viewer.html``: the same scene in a self-contained interactive viewer, the same colours.

Nothing partial is ever left: all files are written into a hidden staging folder, which is
renamed onto ``out_dir`` only when everything succeeded (a failure removes it). Bad input raises
``InputError`` before anything is written. ``out_dir`` also gets a ``.s2hgrasp-sample`` marker;
an ``out_dir`` that exists and is not empty is refused unless ``overwrite``, and even then
unless sample.py wrote it, in which case only sample.py's own files are replaced.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
from torch import nn

from s2hgrasp.capture.errors import InputError
from s2hgrasp.capture.io import Capture, Units, read_capture
from s2hgrasp.capture.preprocess import PreparedScene, PreprocessConfig, prepare_scene
from s2hgrasp.config import check_one_of, config_to_dict
from s2hgrasp.hand.params import BETAS, GLOBAL_ORIENT, HAND_POSE, TRANSL
from s2hgrasp.inference import GraspResult, generate_grasps
from s2hgrasp.sampling import SamplingConfig, generator_refusal
from s2hgrasp.viz.palette import (
    OBJECT_POINTS_RGB,
    OBSTACLE_POINTS_RGB,
    TABLE_POINTS_RGB,
    grasp_color,
)

__all__ = [
    "OBJECT_RGB",
    "SampleConfig",
    "SampleOutputs",
    "describe_grasps",
    "load_sampling_model",
    "per_cloud_block",
    "sample_capture",
    "write_outputs",
]

OBJECT_RGB = OBJECT_POINTS_RGB
TABLE_RGB = TABLE_POINTS_RGB


@dataclasses.dataclass
class SampleConfig:
    """What ``scripts/sample.py`` can set (``key=value`` overrides reach every field).

    num: grasps K; sampling: the solver, its steps / η (None: the checkpoint's defaults) and the
    physics guidance (``sampling.guidance.mode``: "refined" by default, the best of the modes
    on the shipped example); seed: the sampling seed (the preprocessing has its own,
    ``preprocess.seed``). These are the library's defaults, one draw per grasp
    (``configs/sample/single.yaml``); ``scripts/sample.py`` loads the default model's settings
    for different grasps (``configs/sample/diverse.yaml``) over them unless ``--config`` names
    another file.
    """

    num: int = 8
    sampling: SamplingConfig = dataclasses.field(default_factory=SamplingConfig)
    seed: int = 0
    device: str = "auto"  # "auto": CUDA when available, else the CPU
    render_png: bool = True
    preprocess: PreprocessConfig = dataclasses.field(default_factory=PreprocessConfig)


@dataclasses.dataclass(frozen=True)
class SampleOutputs:
    """What ``sample_capture`` produced: the folder, its files and the results (record: the
    content of grasps.json)."""

    out_dir: Path
    meshes: tuple[Path, ...]
    grasps_json: Path
    cloud: Path
    png: Path | None
    html: Path
    scene: PreparedScene
    grasps: GraspResult
    record: dict[str, Any] = dataclasses.field(default_factory=dict)


def load_sampling_model(checkpoint: str | Path, *, device: str = "auto") -> nn.Module:
    """The network of a checkpoint, rebuilt by the one loader (``load_checkpoint``)."""
    import torch

    from s2hgrasp.engine.checkpoint import load_checkpoint

    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"

    path = Path(checkpoint)
    if not path.is_file():
        raise InputError(f"checkpoint {path} does not exist")
    loaded = load_checkpoint(path, device=device)
    refusal = generator_refusal(loaded.model, loaded.cfg)
    if refusal is not None:
        raise InputError(f"checkpoint {path} is {refusal}")
    return loaded.model


def _check_out_dir(out_dir: Path, *, overwrite: bool) -> None:
    """A new or empty ``out_dir``; with ``overwrite``, also one that sample.py wrote before."""
    from s2hgrasp.io import SAMPLE_OUTPUTS, OutputFolderError

    try:
        SAMPLE_OUTPUTS.check(out_dir, overwrite=overwrite)
    except OutputFolderError as exc:
        raise InputError(str(exc)) from None


def describe_grasps(*, grasps: GraspResult, scene: PreparedScene) -> list[dict[str, Any]]:
    """Per grasp: the 61-vector, its named fields and a few derived facts (camera frame).

    ``min_height_above_table``: lowest hand vertex above the table plane (negative: below it);
    ``min_distance_to_object``: nearest hand vertex to any object point.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(scene.object_cloud.astype(np.float64))
    out = []
    for k, H in enumerate(grasps.hand):
        verts = grasps.vertices[k].astype(np.float64)
        out.append(
            {
                "index": k,
                "mesh": f"grasp_{k:03d}.obj",
                "hand": H.tolist(),
                "betas": H[BETAS].tolist(),
                "hand_pose": H[HAND_POSE].tolist(),
                "global_orient": H[GLOBAL_ORIENT].tolist(),
                "transl": H[TRANSL].tolist(),
                "wrist": grasps.joints[k, 0].tolist(),
                "fingertips": grasps.joints[k, 16:21].tolist(),
                "min_height_above_table": float(scene.heights(verts).min()),
                "min_distance_to_object": float(tree.query(verts)[0].min()),
                "refinement": _refinement(grasps, k),
            }
        )
    return out


def per_cloud_block(grasps: GraspResult) -> dict[str, Any] | None:
    """The spread of the K grasps of this one cloud (``s2hgrasp.metrics.cloud_diversity``), for
    grasps.json; None for K = 1.

    wrist_spread: metres, RMS distance of the wrist joints from their mean;
    mean_pairwise_rotation: radians, mean angle between two grasps' global orientations;
    axis_var / angle_var: σ²_axis / σ²_angle of the finger joints within the cloud (raw, the
    tables print them ×10⁻²); distinct: clusters under complete linkage where two grasps are one
    when their wrists are within ``same_wrist`` (2 cm) AND their orientations within
    ``same_angle`` (30°); at_least_3_distinct: distinct ≥ 3.
    """
    from s2hgrasp.metrics.diversity import MIN_DISTINCT, SAME_ANGLE, SAME_WRIST, cloud_diversity

    K = len(grasps.hand)
    if K < 2:
        return None
    H = np.asarray(grasps.hand, dtype=np.float64)
    d = cloud_diversity(
        wrist=np.asarray(grasps.joints[:, 0], dtype=np.float64),
        global_orient=H[:, GLOBAL_ORIENT],
        hand_pose=H[:, HAND_POSE],
    )
    return {
        "grasps": K,
        "wrist_spread": d.wrist_spread,
        "mean_pairwise_rotation": d.rotation_spread,
        "axis_var": d.axis_var,
        "angle_var": d.angle_var,
        "distinct": d.distinct,
        "at_least_3_distinct": d.distinct >= MIN_DISTINCT,
        "same_wrist": SAME_WRIST,
        "same_angle": SAME_ANGLE,
    }


def _finite_or_none(x: np.ndarray | None, k: int) -> float | None:
    return None if x is None or not np.isfinite(x[k]) else float(x[k])


def _refinement(grasps: GraspResult, k: int) -> dict[str, Any] | None:
    """Grasp k's refinement record (None when guidance was off): steps run, whether a
    non-finite energy stopped it (the last finite sample was kept), energy before and after,
    and with ``guidance.select: critic`` the holding critic's probability that it holds."""
    if grasps.nonfinite is None:
        return None
    out: dict[str, Any] = {
        "steps": grasps.refine_steps,
        "nonfinite": bool(grasps.nonfinite[k]),
        "energy_before": _finite_or_none(grasps.energy_before, k),
        "energy_after": _finite_or_none(grasps.energy_after, k),
    }
    if grasps.holding is not None:
        out["holding"] = _finite_or_none(grasps.holding, k)
    return out


CAMERA_FRAME = "camera (OpenCV: x right, y down, z forward), metres, radians"
INPUT_FRAME = (
    "the input's own (camera_to_input maps the OpenCV camera frame the grasps were sampled in "
    "to it), metres, radians"
)


@dataclasses.dataclass(frozen=True)
class InputFrame:
    """The files' frame when the input was not in the OpenCV camera frame
    (``s2hgrasp.capture.frames``): ``to_input`` (4 × 4, camera -> input) and the scene and
    grasps moved into it."""

    to_input: np.ndarray
    scene: PreparedScene
    grasps: GraspResult


def _write_obj(path: Path, vertices: np.ndarray, faces: np.ndarray, *, frame: str) -> None:
    lines = [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in vertices]
    lines += [f"f {a} {b} {c}" for a, b, c in np.asarray(faces) + 1]
    path.write_text(f"# s2hgrasp hand, {frame}\n" + "\n".join(lines) + "\n")


def _render_png(path: Path, *, scene: PreparedScene, grasps: GraspResult) -> None:
    """scene.png, 800 × 600: every grasp (colour k for grasp k) with the object points and the
    table around them, from two viewpoints side by side (``s2hgrasp.viz.grasp_views``)."""
    from s2hgrasp.capture.io import quiet_native_output

    with quiet_native_output():  # pybullet prints its build time when first imported
        import pybullet  # noqa: F401

    from s2hgrasp.viz.grasp_views import grasp_views_image
    from s2hgrasp.viz.render import save_png

    obj = scene.points[scene.labels == 1]
    image = grasp_views_image(
        object_points=obj,
        table_points=scene.points[scene.labels == 0],
        hand_vertices=grasps.vertices,
        hand_faces=grasps.faces,
        up=np.asarray(scene.table_plane[:3], dtype=np.float64),
        toward_sensor=-obj.mean(axis=0).astype(np.float64),  # the camera sits at the origin
        plane_offset=float(scene.table_plane[3]),
        width=800,
        height=600,
        obstacle_points=scene.obstacle_cloud,
    )
    save_png(image=image, path=path)


def _viewpoint_block(scene: PreparedScene) -> dict[str, Any]:
    """Where the capture's camera stood and how it was held: its distance from the object points'
    centroid (m), its elevation above the fitted table plane, its roll (the angle in the image
    from the image's up to the table's up; 0 for an upright camera, ±90 in portrait) and how far
    off its optical axis the object lies (degrees), and the rotation to the levelled view the
    model sampled in (``PreprocessConfig.level_view``)."""
    from s2hgrasp.scenes.cameras import rotation_angle_deg, viewpoint

    distance, elevation = viewpoint(object_points=scene.object_cloud, table_plane=scene.table_plane)
    n = np.asarray(scene.table_plane, dtype=np.float64)[:3]
    centre = scene.object_cloud.astype(np.float64).mean(axis=0)
    off_axis = math.degrees(math.atan2(math.hypot(centre[0], centre[1]), centre[2]))
    R = np.asarray(scene.view_rotation, dtype=np.float64)
    return {
        "distance_m": distance,
        "elevation_deg": elevation,
        "roll_deg": math.degrees(math.atan2(-n[0], -n[1])),
        "object_off_axis_deg": off_axis,
        "levelled_turn_deg": rotation_angle_deg(R),
        "view_rotation": R.tolist(),
    }


def write_outputs(
    folder: Path,
    *,
    scene: PreparedScene,
    grasps: GraspResult,
    header: dict[str, Any],
    render_png: bool = True,
    input_frame: InputFrame | None = None,
) -> dict[str, Any]:
    """Write every output file into ``folder`` (an empty, private folder); returns the JSON.

    ``scene`` and ``grasps`` are in the camera frame; with ``input_frame`` the meshes, the cloud,
    the planes, the 61-vectors and the viewer are written in the input's frame instead (the
    viewpoint and the picture, which describe the camera, stay in its frame).
    """
    from s2hgrasp.viz.html_viewer import ViewerMesh, ViewerPoints, write_viewer

    camera_scene, camera_grasps = scene, grasps
    frame = CAMERA_FRAME
    if input_frame is not None:
        scene, grasps, frame = input_frame.scene, input_frame.grasps, INPUT_FRAME
    for k, verts in enumerate(grasps.vertices):
        _write_obj(folder / f"grasp_{k:03d}.obj", verts, grasps.faces, frame=frame)
    np.savez_compressed(
        folder / "cloud.npz",
        points=scene.points,
        labels=scene.labels,
        table_plane=scene.table_plane.astype(np.float32),
        obstacle_points=scene.obstacle_cloud,
    )
    record = {
        **header,
        "frame": frame,
        "camera_to_input": None if input_frame is None else input_frame.to_input.tolist(),
        "hand_vector": "61 = betas (10) | hand_pose (45, axis-angle, MANO joint order) | "
        "global_orient (3, about the wrist) | transl (3); vertices = LBS(betas, pose) + transl",
        "table_plane": scene.table_plane.tolist(),
        "table_plane_note": "n·x + d = 0 from RANSAC on the input, n toward the camera (up)",
        "table_plane_predicted": None if grasps.table_plane is None
        else grasps.table_plane.tolist(),
        "object_centroid": scene.object_cloud.mean(axis=0).astype(float).tolist(),
        "viewpoint": _viewpoint_block(camera_scene),
        "preprocess_counts": dataclasses.asdict(scene.stats),
        "sampling": {"num": len(grasps.hand), "sampler": grasps.sampling.sampler,
                     "steps": grasps.steps, "eta": grasps.eta, "seed": grasps.seed,
                     "guidance_applied": grasps.guidance_mode,
                     "guidance": config_to_dict(grasps.sampling.guidance)},
        "per_cloud_diversity": per_cloud_block(grasps),
        "grasps": describe_grasps(grasps=grasps, scene=scene),
    }  # fmt: skip
    (folder / "grasps.json").write_text(json.dumps(record, indent=2) + "\n")
    if render_png:
        _render_png(folder / "scene.png", scene=camera_scene, grasps=camera_grasps)
    write_viewer(
        folder / "viewer.html",
        title=f"s2hgrasp: {header.get('input', {}).get('path', 'scene')}",
        points=[
            ViewerPoints("object points", scene.points[scene.labels == 1], OBJECT_RGB),
            ViewerPoints("table points", scene.points[scene.labels == 0], TABLE_RGB),
            *(
                [ViewerPoints("obstacle points", scene.obstacle_cloud, OBSTACLE_POINTS_RGB)]
                if len(scene.obstacle_cloud)
                else []
            ),
        ],
        meshes=[
            ViewerMesh(f"grasp {k}", v, grasps.faces, grasp_color(k))
            for k, v in enumerate(grasps.vertices)
        ],
    )
    return record


def _staging_dir(out_dir: Path) -> Path:
    """A private folder on ``out_dir``'s file system for the outputs until they are complete:
    inside ``out_dir`` when it exists (so ``--out .`` works: the folder itself, which may be the
    current one, is never replaced), else beside it."""
    from s2hgrasp.io import SAMPLE_OUTPUTS

    out_dir = Path(os.path.abspath(out_dir))
    base = out_dir if out_dir.is_dir() else out_dir.parent
    base.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f"{SAMPLE_OUTPUTS.marker}.tmp-", dir=base))
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o777 & ~umask)  # mkdtemp makes it private; the result is an ordinary folder
    return tmp


def _publish(tmp: Path, out_dir: Path) -> None:
    """Move the finished ``tmp`` folder's files into ``out_dir``.

    A new ``out_dir``: one rename of the whole folder. An existing one (empty, or a previous
    sample.py folder): its old outputs are removed and the new files renamed in, one by one;
    files that sample.py did not write are left alone.
    """
    from s2hgrasp.io import SAMPLE_OUTPUTS

    out_dir = Path(os.path.abspath(out_dir))
    SAMPLE_OUTPUTS.mark(tmp)
    if tmp.parent != out_dir:
        os.replace(tmp, out_dir)
        return
    new = {p.name for p in tmp.iterdir()}
    SAMPLE_OUTPUTS.clear(out_dir, keep=new | {tmp.name})
    for name in sorted(new):
        os.replace(tmp / name, out_dir / name)
    tmp.rmdir()


def sample_capture(
    *,
    input_path: str | Path,
    out_dir: str | Path,
    model: nn.Module | None = None,
    checkpoint: str | Path | None = None,
    units: Units | None = None,
    intrinsics: str | Path | None = None,
    config: SampleConfig | None = None,
    overwrite: bool = False,
    extrinsic: str | Path | np.ndarray | None = None,
    axes: str = "opencv",
) -> SampleOutputs:
    """Read, prepare, sample and write (see the module docstring); ``model`` or ``checkpoint``.

    A cloud in a world frame comes with its camera's ``extrinsic`` (world -> camera, 4 × 4, a
    file, 16 comma-separated numbers or an array; translation in the cloud's units), a cloud
    in OpenGL camera axes with ``axes="opengl"`` (``s2hgrasp.capture.frames``): it is sampled
    in the OpenCV camera frame and every file is written in the input's frame again (the
    returned ``scene`` and ``grasps`` too). A depth image with an ``extrinsic`` is read in its
    camera's frame, as always, and written in the world frame the extrinsic names (its
    translation in metres). Raises ``InputError`` for bad input, with nothing written.
    """
    config = SampleConfig() if config is None else config
    out_dir = Path(out_dir)
    if config.num < 1:
        raise InputError(f"--num must be at least 1, got {config.num}")
    _check_out_dir(out_dir, overwrite=overwrite)
    from s2hgrasp.capture import frames

    check_one_of("axes", axes, frames.AXES)
    capture: Capture = read_capture(input_path, units=units, intrinsics=intrinsics)
    to_camera = None
    if extrinsic is not None or axes != "opencv":
        if capture.kind == "depth" and axes != "opencv":
            raise InputError(
                "--axes is for point clouds: a depth image's points are in its camera's own "
                "frame (OpenCV axes, from --intrinsics)"
            )
        E = None
        if extrinsic is not None:
            # in the cloud's units; a depth image's (whose pixels may be mm) in metres
            mm = capture.kind == "cloud" and capture.units == "mm"
            E = frames.parse_extrinsic(extrinsic, scale=0.001 if mm else 1.0)
        to_camera = frames.camera_from_input(extrinsic=E, axes=axes)
        if capture.kind == "cloud":  # a depth image's points are the camera's already
            moved = frames.move_points(capture.points, to_camera)
            capture = dataclasses.replace(capture, points=moved)
    scene = prepare_scene(capture.points, units=capture.units, config=config.preprocess)
    if model is None:
        if checkpoint is None:
            from s2hgrasp.pretrained import SHIPPED_CHECKPOINT

            if not SHIPPED_CHECKPOINT.is_file():
                raise InputError(
                    f"no model: pass --checkpoint CKPT ({SHIPPED_CHECKPOINT} is missing)"
                )
            checkpoint = SHIPPED_CHECKPOINT
        model = load_sampling_model(checkpoint, device=config.device)
    grasps = generate_grasps(
        scene.points,
        model,
        num=config.num,
        config=config.sampling,
        seed=config.seed,
        point_labels=scene.labels,
        table_plane=scene.table_plane,
        view_rotation=scene.view_rotation,
        obstacle_points=scene.obstacle_cloud,
    )
    header = {
        "input": {
            "path": str(capture.source),
            "kind": capture.kind,
            "units": capture.units,
            "intrinsics": None
            if capture.intrinsics is None
            else dataclasses.asdict(capture.intrinsics),
            "axes": axes,
            "camera_from_input": None if to_camera is None else to_camera.tolist(),
        },
        "checkpoint": None if checkpoint is None else str(checkpoint),
        "hand_model": getattr(getattr(model, "cfg", None), "hand_model", None),
        "config": config_to_dict(config),
    }
    input_frame = None
    if to_camera is not None:
        to_input = frames.invert_rigid(to_camera)
        input_frame = InputFrame(
            to_input=to_input,
            scene=frames.move_scene(scene, to_input),
            grasps=frames.move_grasps(grasps, to_input, hand=model.hand),
        )
    tmp = _staging_dir(out_dir)
    try:
        record = write_outputs(
            tmp,
            scene=scene,
            grasps=grasps,
            header=header,
            render_png=config.render_png,
            input_frame=input_frame,
        )
        _publish(tmp, out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    names = [f"grasp_{k:03d}.obj" for k in range(len(grasps.hand))]
    return SampleOutputs(
        out_dir=out_dir,
        meshes=tuple(out_dir / n for n in names),
        grasps_json=out_dir / "grasps.json",
        cloud=out_dir / "cloud.npz",
        png=out_dir / "scene.png" if config.render_png else None,
        html=out_dir / "viewer.html",
        scene=scene if input_frame is None else input_frame.scene,
        grasps=grasps if input_frame is None else input_frame.grasps,
        record=record,
    )
