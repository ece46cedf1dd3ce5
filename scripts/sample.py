"""Sample grasps for one real capture: a point cloud or a depth image.

    python scripts/sample.py --input FILE [--checkpoint CKPT] [--num K] --out DIR
        [--intrinsics fx,fy,cx,cy | --intrinsics camera.json] [--units mm]
        [--guidance none|guided|refined] [--sampler ddim|dpmsolver++] [--steps S] [--eta E]
        [--repulsion W] [--best-of M] [--select energy|critic] [--distinct] [--seed N]
        [--config sample.yaml] [--overwrite]
        [key=value ...]

Every checkpoint that generates grasps works (S2HGrasp, GraspCVAE, PCN + GC, PCN + DG); a PCN
or a GSP pre-training checkpoint is refused. Guidance (default "refined": energy-guided
denoising, then test-time refinement; ``sampling.guidance.*`` overrides its settings) sees
only the capture: its object points and its RANSAC table plane. --eta sets the DDIM η (0:
deterministic steps; larger: more noise injected per step). --repulsion W (default 0, off; with
guidance guided or refined) adds a repulsive kernel between the K grasps (wrists within a few cm
and orientations within about 30° push apart), so they spread over different grasps.
--best-of M (default 1; with guidance guided or refined) draws M × K candidates and keeps the K
of least physics energy after guidance and refinement, at M times the sampling time; with
--select critic it keeps the K that the shipped holding critic (a network trained on simulated
grasps, which reads the hand and the observed object points) thinks likeliest to hold the
object, and grasps.json gives each grasp's probability (``refinement.holding``); --distinct
makes --best-of prefer candidates that differ (wrists 2 cm or orientations 30° apart) over
near-copies of those already kept.

Settings: without --config, the default model (named by --checkpoint or not) samples with its
settings file configs/sample/diverse.yaml, which it prints (its draws alone are near-copies of
one grasp; the file draws 4 × K candidates with a weak repulsion and settling, and keeps K
distinct ones chosen by the critic); ``--config configs/sample/single.yaml`` gives one draw per
grasp (the library's defaults, about half the sampling time). Any other checkpoint starts from the
library's defaults. The flags above change single fields of whichever settings are loaded.

FILE: a cloud (.ply, .pcd, .xyz, .npy, .npz) in camera-frame metres (OpenCV axes), or a depth
image (16-bit .png in mm, .npy in m) with --intrinsics. A cloud in OpenGL camera axes takes
--axes opengl; a cloud in a world frame (a robot's base) takes --extrinsic, the camera's
world -> camera transform: it is sampled in the camera's frame and every file (meshes, JSON,
cloud, viewer) is written in the input's frame, grasps.json's camera_to_input giving the
transform (the picture and the viewpoint describe the camera). ``key=value`` overrides reach every
field of ``s2hgrasp.capture.pipeline.SampleConfig`` (e.g. ``preprocess.cluster_eps=0.015``).
DIR receives grasp_NNN.obj, grasps.json, cloud.npz, scene.png and viewer.html, all at once at
the end, and a .s2hgrasp-sample marker. scene.png shows the object points, the table and every
hand from two viewpoints side by side, grasp k in colour k of a fixed palette (the viewer uses
the same colours); grasps.json's per_cloud_diversity gives the spread of the K grasps (wrist
spread, mean pairwise rotation, in-cloud σ², distinct grasps at 2 cm / 30°). When the default
model's K grasps are near-copies (at most 2 distinct of 4 or more), a printed note names its
default settings file (unless it was on) and the second shipped model with its settings file,
which draw different grasps; grasps.json's
viewpoint gives the camera's distance from the object points, its elevation above the
table, its roll and how far the object lies off its axis (a capture from a camera held turned or
aimed past the object is sampled in the view of an upright camera aimed at the object and the
grasps turned back; ``preprocess.level_view``), and when the default model sees the object from
lower than its training cameras (27°) a printed note names the second model too, which was
trained on cameras at 10–75°. An existing DIR
is replaced only with --overwrite, and only when sample.py wrote it (then only its own files
are replaced). Bad input exits with status 2 and one line on stderr, and writes nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from s2hgrasp.cli import (
    check_config_file,
    check_input_file,
    check_writable_dir,
    fail,
    main_wrapper,
)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--input", required=True, help="point cloud or depth image file")
    parser.add_argument("--out", required=True, help="output folder (created)")
    parser.add_argument(
        "--checkpoint", help="trained checkpoint (.pt; default: the shipped small model)"
    )
    parser.add_argument("--num", type=int, help="grasps to sample (default 8)")
    parser.add_argument("--intrinsics", help="fx,fy,cx,cy in pixels, or a JSON file")
    parser.add_argument("--units", choices=("m", "mm"), help="unit of the input (default m)")
    parser.add_argument(
        "--axes",
        choices=("opencv", "opengl"),
        help="camera axes of the cloud (or of the camera --extrinsic maps to): opencv (x right, "
        "y down, z forward; the default) or opengl (x right, y up, looking along -z)",
    )
    parser.add_argument(
        "--extrinsic",
        help="the cloud is in a world frame: the camera's extrinsic (world -> camera, 4x4) as a "
        "JSON / .npy / text file or 16 comma-separated numbers, translation in the cloud's units "
        "(metres for a depth image)",
    )
    parser.add_argument(
        "--guidance",
        choices=("none", "guided", "refined"),
        help="physics guidance: none, guided (energy-guided denoising) or refined (guided, "
        "then test-time refinement; the default)",
    )
    parser.add_argument(
        "--sampler", choices=("ddim", "dpmsolver++"), help="diffusion solver (default ddim)"
    )
    parser.add_argument("--steps", type=int, help="solver steps (default: the checkpoint's)")
    parser.add_argument("--eta", type=float, help="DDIM eta (default: the checkpoint's)")
    parser.add_argument(
        "--repulsion",
        type=float,
        help="weight of the repulsion between the K grasps in guidance (default: the settings "
        "file's; 0: off)",
    )
    parser.add_argument(
        "--best-of",
        type=int,
        help="draw this many candidates per grasp, keep the best ones (default: the settings "
        "file's; 1: no choice)",
    )
    parser.add_argument(
        "--select",
        choices=("energy", "critic"),
        help="how --best-of ranks: least energy or the holding critic (default: the settings "
        "file's)",
    )
    parser.add_argument(
        "--distinct",
        action="store_true",
        default=None,
        help="with --best-of: keep grasps that differ before near-copies of kept ones",
    )
    parser.add_argument("--seed", type=int, help="sampling seed (default 0)")
    parser.add_argument(
        "--config",
        help="YAML file of SampleConfig fields (default: configs/sample/diverse.yaml for the "
        "default model, the plain settings for any other checkpoint)",
    )
    parser.add_argument("--overwrite", action="store_true", help="replace a non-empty --out")
    parser.add_argument("overrides", nargs="*", help="key=value overrides of SampleConfig")
    return parser


def _check_args(args: argparse.Namespace) -> None:
    """What can be checked before torch is imported (seconds): files, --out, numbers."""
    from s2hgrasp.io import SAMPLE_OUTPUTS

    check_input_file(args.input, what="--input")
    if args.checkpoint is not None:
        check_input_file(args.checkpoint, what="--checkpoint")
    if args.intrinsics is not None and args.intrinsics.lower().endswith(".json"):
        check_input_file(args.intrinsics, what="--intrinsics")
    if args.config is not None:
        check_config_file(args.config)
    if args.extrinsic is not None and "," not in args.extrinsic:
        check_input_file(args.extrinsic, what="--extrinsic")
    for name in ("num", "steps", "best_of"):
        value = getattr(args, name)
        if value is not None and value < 1:
            fail(f"--{name.replace('_', '-')} must be at least 1, got {value}")
    for name in ("eta", "repulsion"):
        value = getattr(args, name)
        if value is not None and not value >= 0:
            fail(f"--{name} must be >= 0, got {value}")
    SAMPLE_OUTPUTS.check(args.out, overwrite=args.overwrite)
    check_writable_dir(args.out)


# The lowest elevation of the cameras the default model was trained on (the paper's lowest
# ring, 27° above the table); below it, on the medium benchmark's random cameras, its refined
# hands touched the object less often (68% of scenes below 22°, 100% above 32°).
DEFAULT_MODEL_LOWEST_CAMERA_DEG = 27.0


def _second_model() -> str:
    """The arguments that run the second shipped model with its settings file."""
    from s2hgrasp.pretrained import EDM_CHECKPOINT

    settings = Path(__file__).resolve().parents[1] / "configs" / "sample" / "edm_head.yaml"
    return f"--checkpoint {os.path.relpath(EDM_CHECKPOINT)} --config {os.path.relpath(settings)}"


SETTINGS = Path(__file__).resolve().parents[1] / "configs" / "sample"
# The default model's default settings (different grasps of one cloud) and the plain ones (one
# draw per grasp, about half the sampling time).
DIVERSE_SETTINGS = SETTINGS / "diverse.yaml"
SINGLE_SETTINGS = SETTINGS / "single.yaml"


def _is_default_model(checkpoint: str | None) -> bool:
    """Whether ``checkpoint`` (None: the default) is the shipped default model."""
    from s2hgrasp.pretrained import SHIPPED_CHECKPOINT

    return checkpoint is None or Path(checkpoint).resolve() == SHIPPED_CHECKPOINT.resolve()


def _settings_file(config: str | None, checkpoint: str | None) -> str | None:
    """The settings file sample.py loads: ``--config``, else for the default model its settings
    for different grasps (:data:`DIVERSE_SETTINGS`), else none (the plain settings: other
    checkpoints come with their own files, e.g. configs/sample/edm_head.yaml)."""
    if config is not None:
        return config
    return str(DIVERSE_SETTINGS) if _is_default_model(checkpoint) else None


def _copies_hint(
    distinct: int,
    grasps: int,
    checkpoint: str | None,
    *,
    chose_distinct: bool = False,
    guided: bool = True,
) -> str | None:
    """The line that points a user of the default model to its settings for different grasps
    (unless ``chose_distinct``: distinct selection among repelled candidates was on) and to the
    second model when the K grasps of the cloud are near-copies (at most 2 distinct of 4 or
    more): the default model draws one grasp per cloud unless asked for different ones. None
    otherwise, or for any other checkpoint. ``guided``: False when guidance was off, which
    the spreading and the choice need."""
    if not _is_default_model(checkpoint) or grasps < 4 or distinct > 2:
        return None
    if not guided:
        same_model = "its settings spread them only with guidance (leave out --guidance none), or "
    elif chose_distinct:
        same_model = ""
    else:
        same_model = (
            f"sample with --config {os.path.relpath(DIVERSE_SETTINGS)} (its default settings, "
            "one and a half to two and a half times the sampling time), or "
        )
    return (
        f"note: {distinct} distinct of {grasps} grasps: the default model draws one grasp per "
        f"cloud unless asked for different ones; {same_model}"
        f"run the second model: {_second_model()} (8 to 20 times the time per grasp)"
    )


def _object_choice_note(
    stats, select: str, obstacle_radius: float = 0.3, guided: bool = True
) -> str | None:
    """The line that says which object was grasped when the table held more than one of
    graspable size, and what near it the hands were kept out of (None when neither).
    guided: False when guidance was off (then nothing kept the hands out)."""
    obstacles = getattr(stats, "obstacle_points", 0)
    if guided:
        kept_out = (
            f"the hands are kept out of the {obstacles} points of other things within "
            f"{100 * obstacle_radius:.0f} cm of it (preprocess.obstacle_radius=0 ignores them)"
        )
    else:
        kept_out = (
            f"{obstacles} points of other things lie within {100 * obstacle_radius:.0f} cm of "
            "it, and only guidance keeps the hands out of them (leave out --guidance none)"
        )
    if stats.object_candidates < 2:
        return f"note: {kept_out}" if obstacles else None
    how = {
        "largest": "the largest",
        "centre": "the one nearest the image centre",
        "nearest": "the one nearest the camera",
    }[select]
    return (
        f"note: {stats.object_candidates} objects above the table; grasped {how} "
        f"({stats.object_points} points); preprocess.object_select=largest|centre|nearest "
        f"picks by size, by nearness to the image centre or to the camera"
        + (f"; {kept_out}" if obstacles else "")
    )


def _levelled_note(view: dict, stats) -> str:
    """What the camera line adds for a capture that was levelled or had its table filled in
    (step 9 of the clean-up)."""
    note = ""
    if view["levelled_turn_deg"] > 0.0:  # a turn was applied (preprocess.level_min_turn_deg)
        held = []
        if abs(view["roll_deg"]) >= 1.0:
            held.append(f"held turned {abs(view['roll_deg']):.0f}° about its axis")
        if view["object_off_axis_deg"] >= 1.0:
            held.append(f"the object {view['object_off_axis_deg']:.0f}° off its axis")
        note += (
            f"; {' with '.join(held) or 'held off upright'}: sampled as if upright and aimed "
            f"at the object ({view['levelled_turn_deg']:.0f}° turn)"
        )
    if stats.table_points_filled:
        note += (
            f"; the table beside the object filled in where the camera did not see it "
            f"({stats.table_points_filled} points of the fitted plane)"
        )
    return note


def _low_camera_hint(elevation_deg: float, checkpoint: str | None) -> str | None:
    """The line that points a user of the default model to the second one when the camera sat
    lower over the table than any the default model was trained on; None otherwise, or when
    the user chose another checkpoint."""
    if not _is_default_model(checkpoint) or not elevation_deg < DEFAULT_MODEL_LOWEST_CAMERA_DEG:
        return None
    return (
        f"note: the camera is {elevation_deg:.0f}° above the table, lower than the default "
        f"model's training cameras ({DEFAULT_MODEL_LOWEST_CAMERA_DEG:.0f}–57°); on such views of "
        "the benchmark its hands missed the object more often; the second model was trained on "
        f"cameras at 10–75°: {_second_model()}"
    )


@main_wrapper("sample.py")
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    _check_args(args)
    from s2hgrasp.capture.pipeline import SampleConfig, sample_capture
    from s2hgrasp.config import load_config

    settings = _settings_file(args.config, args.checkpoint)
    cfg = load_config(SampleConfig, settings, args.overrides)
    for name in ("num", "seed"):
        if getattr(args, name) is not None:
            setattr(cfg, name, getattr(args, name))
    for name in ("sampler", "steps", "eta"):
        if getattr(args, name) is not None:
            setattr(cfg.sampling, name, getattr(args, name))
    if args.guidance is not None:
        cfg.sampling.guidance.mode = args.guidance
    if args.repulsion is not None:
        cfg.sampling.guidance.weights.repulsion = args.repulsion
    if args.best_of is not None:
        cfg.sampling.guidance.best_of = args.best_of
    if args.select is not None:
        cfg.sampling.guidance.select = args.select
    if args.distinct is not None:
        cfg.sampling.guidance.distinct = True
    guidance = cfg.sampling.guidance
    # the recipe of configs/sample/diverse.yaml (or the user's own of the same kind) is on
    spread = guidance.distinct and guidance.best_of > 1 and guidance.weights.repulsion > 0
    asked = args.distinct is not None or args.config is not None
    if asked and guidance.distinct and (guidance.best_of <= 1 or guidance.mode == "none"):
        print(
            "note: distinct chooses among --best-of candidates of guided or refined sampling; "
            "here it changes nothing (e.g. --best-of 4, or --config configs/sample/diverse.yaml)"
        )
    if args.config is None and settings is not None:
        print(
            f"settings: {os.path.relpath(settings)} (the default model's: different grasps of "
            f"one cloud; --config {os.path.relpath(SINGLE_SETTINGS)} draws one per grasp in "
            "about half the sampling time)"
        )
    done = sample_capture(
        input_path=args.input,
        out_dir=args.out,
        checkpoint=args.checkpoint,
        units=args.units,
        intrinsics=args.intrinsics,
        config=cfg,
        overwrite=args.overwrite,
        extrinsic=args.extrinsic,
        axes=args.axes or "opencv",
    )
    s = done.scene.stats
    print(
        f"object {s.object_points} points, table {s.table_points_near_object} points "
        f"-> {len(done.scene.points)}; {len(done.grasps.hand)} grasps in {done.out_dir}"
    )
    if done.record["camera_to_input"] is not None:
        flags = (
            ("--extrinsic", args.extrinsic is not None),
            ("--axes opengl", args.axes == "opengl"),
        )
        given = " and ".join(flag for flag, on in flags if on)
        print(f"frame: sampled in the camera's frame, written in the input's ({given})")
    view = done.record["viewpoint"]
    print(
        f"camera: {view['distance_m']:.2f} m from the object points, "
        f"{view['elevation_deg']:.0f}° above the table" + _levelled_note(view, s)
    )
    hint = _low_camera_hint(view["elevation_deg"], args.checkpoint)
    if hint is not None:
        print(hint)
    choice = _object_choice_note(
        s,
        cfg.preprocess.object_select,
        obstacle_radius=cfg.preprocess.obstacle_radius,
        guided=cfg.sampling.guidance.mode != "none",
    )
    if choice is not None:
        print(choice)
    if s.cluster_eps > cfg.preprocess.cluster_eps:
        print(
            f"note: a sparse cloud: the object was found at a DBSCAN radius of "
            f"{100 * s.cluster_eps:.1f} cm, not preprocess.cluster_eps "
            f"({100 * cfg.preprocess.cluster_eps:.1f} cm); anything nearer to it than that is "
            "taken as part of it"
        )
    lattices = [
        name
        for name, count in (
            ("table", s.table_lattice_points),
            ("object", s.object_lattice_points),
        )
        if count
    ]
    if lattices:
        print(
            f"note: the cloud's {' and '.join(lattices)} points lie on no depth image's pixel "
            "lattice (voxel-downsampled, thinned or fused?): sampled again on one, as a camera "
            "would see them (preprocess.table_lattice=false / object_lattice=false keep them)"
        )
    g = done.grasps
    if g.guidance_mode != "none" and g.energy_after is not None:
        flagged = int(g.nonfinite.sum()) if g.nonfinite is not None else 0
        print(
            f"guidance {g.guidance_mode}: mean energy {float(g.energy_before.mean()):.4f} -> "
            f"{float(g.energy_after.mean()):.4f}"
            + (f"; {flagged} grasp(s) stopped at a non-finite energy" if flagged else "")
        )
    if g.holding is not None:
        print("holding critic, probability per grasp: " + " ".join(f"{p:.2f}" for p in g.holding))
    div = done.record.get("per_cloud_diversity")
    if div is not None:
        print(
            f"per-cloud diversity: {div['distinct']} distinct of {div['grasps']} grasps "
            f"(2 cm / 30°), wrist spread {100 * div['wrist_spread']:.1f} cm, mean pairwise "
            f"rotation {math.degrees(div['mean_pairwise_rotation']):.0f}°"
        )
        hint = _copies_hint(
            div["distinct"],
            div["grasps"],
            args.checkpoint,
            chose_distinct=spread,
            guided=guidance.mode != "none",
        )
        if hint is not None:
            print(hint)
    if done.png is not None:
        print(f"picture: {done.png}")
    print(f"viewer:  {done.html}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
