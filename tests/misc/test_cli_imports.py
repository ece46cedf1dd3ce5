"""A script's bad-argument path and its --help never import the heavy packages.

Each case runs one script in a fresh interpreter (``runpy``, as ``python scripts/X.py`` does)
and reports its exit status and which of torch / open3d / trimesh / pybullet got imported. A
top-level heavy import in a script, or in a module it reaches before checking its arguments,
makes this fail; the test does not depend on timing.
"""

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "open3d", "trimesh", "pybullet", "scipy")

RUNNER = """
import json, runpy, sys
path, args, heavy = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
sys.argv = [path, *args]
status = 0
try:
    runpy.run_path(path, run_name="__main__")
except SystemExit as exc:
    status = exc.code
print(json.dumps({"status": status, "heavy": sorted(m for m in heavy if m in sys.modules)}))
"""

CASES = [
    ("sample", ["--help"], 0, None),
    ("sample", ["--input", "/nonexistent.ply", "--out", "{tmp}/o"], 2, "does not exist"),
    ("sample", ["--input", "{ply}", "--out", "/proc/s2h/x"], 2, "cannot write in /proc"),
    ("sample", ["--input", "{ply}", "--out", "{tmp}/o", "--num", "0"], 2, "--num must be"),
    ("eval", ["--checkpoint", "/nonexistent.pt", "--split", "view"], 2, "does not exist"),
    (
        "eval",
        ["--checkpoint", "{ply}", "--split", "view", "--config", "/nonexistent.yaml"],
        2,
        "does not exist",
    ),
    (
        "eval",
        ["--checkpoint", "{ply}", "--split", "view", "--guidance-set", "object_estimate"],
        2,
        "--guidance-set takes KEY=VALUE",
    ),
    ("train", ["--config", "/nonexistent.yaml"], 2, "does not exist"),
    ("train", ["--resume", "/nonexistent.pt"], 2, "does not exist"),
    ("build_dataset", ["--config", "/nonexistent.yaml"], 2, "does not exist"),
    (
        "synthesize_grasps",
        ["--objects", "procedural:box:0", "--out", "/proc/g", "--config", "{grasp_cfg}"],
        2,
        "--out /proc/g: cannot write in /proc",
    ),
    ("export_checkpoint", ["/nonexistent.pt", "{tmp}/x.pt"], 2, "does not exist"),
    ("run_benchmark", ["--split", "view", "--out", "/proc/b"], 2, "cannot write in /proc"),
    ("plot_training", ["{tmp}/no_run"], 2, "does not exist"),
    ("plot_tradeoff", ["{tmp}/no_eval", "--out", "{tmp}/t.png"], 2, "does not exist"),
    ("compare_methods", ["{tmp}/no_eval:A", "{tmp}/no_eval:B"], 2, "does not exist"),
    ("score", ["/nonexistent.obj", "/nonexistent.obj"], 2, "file not found"),
    ("score", ["{ply}", "{ply}", "--plane", "0,0,1"], 2, "--plane needs 4"),
    ("render_hand", ["--size", "8"], 2, "--size must be"),
    ("render_hand", ["--out", "{ply}"], 2, "is not a folder"),
    ("bench_sample", ["--input", "/nonexistent.ply"], 2, "does not exist"),
    ("bench_sample", ["--input", "{ply}", "--num", "0"], 2, "--num must be"),
    ("bench_hand", ["--threads", "0"], 2, "--threads must be"),
    ("bench_hand", ["--hand", "/nonexistent.pkl"], 2, "does not exist"),
    ("bench_dataset", ["--root", "/nonexistent"], 2, "is not a folder"),
    ("render_samples", ["--root", "/nonexistent", "--out", "{tmp}/o"], 2, "is not a folder"),
    ("render_objects", ["--out", "/proc/x.png"], 2, "cannot write in /proc"),
    ("grasp_report", ["--grasps", "/nonexistent"], 2, "is not a folder"),
    ("make_example_cloud", ["--out", "/proc/ex"], 2, "cannot write in /proc"),
    ("diagnose_denoiser", ["/nonexistent.pt"], 2, "does not exist"),
    ("diagnose_denoiser", ["{ply}", "--scenes", "0"], 2, "--scenes must be"),
    ("score_example", ["--checkpoint", "/nonexistent.pt"], 2, "does not exist"),
    ("score_example", ["--config", "/nonexistent.yaml"], 2, "does not exist"),
    ("score_example", ["--cameras", "example,nowhere"], 2, "unknown nowhere"),
    ("score_example", ["--true-surface-points", "3"], 2, "--true-surface-points must be"),
    ("score_example", ["--flying-pixels", "1.5"], 2, "--flying-pixels must be in [0, 1]"),
    ("score_example", ["--depth-noise", "-0.001"], 2, "--depth-noise must be >= 0"),
    ("score_example", ["--camera-roll", "nan"], 2, "--camera-roll must be finite"),
    ("score_example", ["--camera-aim-offset", "0.8"], 2, "--camera-aim-offset must be within"),
    ("score_example", ["--preprocess-set", "smooth_neighbours=2"], 2, "smooth_neighbours must"),
    ("diagnose_holding", ["/nonexistent_eval"], 2, "does not exist"),
    ("diagnose_holding", ["{tmp}", "--raw", "A"], 2, "does not exist"),
    ("diagnose_cameras", ["/nonexistent_eval"], 2, "does not exist"),
    ("diagnose_sim_noise", ["/nonexistent_eval"], 2, "does not exist"),
    ("diagnose_cameras", ["{tmp}/no_eval/grasps.csv", "--bins", "0"], 2, "does not exist"),
    (
        "import_grasps",
        ["--annotations", "/nonexistent.json", "--objects", "procedural:box:0", "--out", "x"],
        2,
        "does not exist",
    ),
]


@pytest.mark.parametrize(("name", "args", "status", "message"), CASES)
def test_bad_arguments_fail_before_heavy_imports(tmp_path, name, args, status, message):
    ply = tmp_path / "cloud.ply"
    ply.write_text("ply\n")
    fill = {"{tmp}": str(tmp_path), "{ply}": str(ply),
            "{grasp_cfg}": str(REPO / "configs" / "grasps" / "default.yaml")}  # fmt: skip
    for key, value in fill.items():
        args = [a.replace(key, value) for a in args]
    proc = subprocess.run(
        [sys.executable, "-c", RUNNER, str(REPO / "scripts" / f"{name}.py"), json.dumps(args),
         json.dumps(HEAVY)],
        capture_output=True, text=True, timeout=120, cwd=tmp_path,
    )  # fmt: skip
    report = json.loads(proc.stdout.strip().splitlines()[-1])
    assert report["status"] == status, proc.stderr
    assert report["heavy"] == [], f"{name} imported {report['heavy']} before failing"
    if message is not None:
        err = proc.stderr.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"{name}.py: error: ") and message in err[0]
    assert not (tmp_path / "o").exists()
