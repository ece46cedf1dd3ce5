"""run_benchmark.py passes its sampling flags on to the eval step, in a form eval.py parses."""

from __future__ import annotations

import importlib.util
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _script(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_script", ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_dry_run_eval_command_carries_eta_diversity_and_repulsion(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # run_benchmark.py changes into the repository; restored after
    argv = ["--split", "view", "--dry-run", "--eta", "0.5", "--diversity-samples", "4",
            "--repulsion", "1.5"]  # fmt: skip
    assert _script("run_benchmark").main(argv) == 0
    line = next(s for s in capsys.readouterr().out.splitlines() if "scripts/eval.py" in s)
    argv = shlex.split(line)
    argv = argv[argv.index("scripts/eval.py") + 1 :]
    args = _script("eval")._parser().parse_args(argv)
    assert (args.eta, args.diversity_samples, args.repulsion) == (0.5, 4, 1.5)
    assert args.split == "view" and args.checkpoint


def test_eval_refuses_negative_sampling_knobs_in_one_line(tmp_path):
    ckpt = tmp_path / "model.pt"
    ckpt.write_bytes(b"not read: the arguments fail first")
    for flag, value in (("--diversity-samples", "-1"), ("--eta", "-0.1"), ("--repulsion", "-2")):
        proc = subprocess.run(
            [sys.executable, str(ROOT / "scripts" / "eval.py"), "--checkpoint", str(ckpt),
             "--split", "view", "--out", str(tmp_path / "out"), flag, value],
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.strip().count("\n") == 0 and flag in proc.stderr


def test_eval_config_file_is_the_base_and_the_flags_apply_on_top():
    from s2hgrasp.config import load_config
    from s2hgrasp.guidance.config import GuidanceConfig
    from s2hgrasp.sampling import SamplingConfig

    ev = _script("eval")
    base = ["--checkpoint", "x.pt", "--split", "view"]
    # Without --config: the defaults, as built independently here.
    got = ev._sampling_config(
        ev._parser().parse_args([*base, "--eta", "0.5", "--guidance-set", "weights.fingertips=15"])
    )
    guidance = load_config(GuidanceConfig, None, ["mode=none", "weights.fingertips=15"])
    assert got == SamplingConfig(sampler="ddim", steps=None, eta=0.5, guidance=guidance)
    # With the edm head's settings file: its values, the other weights the tuned defaults.
    cfg = str(ROOT / "configs" / "sample" / "edm_head.yaml")
    got = ev._sampling_config(ev._parser().parse_args([*base, "--config", cfg]))
    assert got.eta == 1.0 and got.sampler == "ddim"
    g = got.guidance
    assert (g.mode, g.refine_steps, g.prior_weight, g.best_of) == ("none", 100, 0.3, 4)
    assert (g.weights.penetration, g.weights.surface_pull, g.weights.fingertips) == (3, 60, 60)
    assert g.weights.table == GuidanceConfig().weights.table
    # Flags on top of the file.
    argv = [*base, "--config", cfg, "--eta", "0", "--sampler", "dpmsolver++", "--steps", "10",
            "--guidance", "refined", "--guidance-set", "best_of=2"]  # fmt: skip
    got = ev._sampling_config(ev._parser().parse_args(argv))
    assert (got.eta, got.sampler, got.steps) == (0.0, "dpmsolver++", 10)
    assert (got.guidance.mode, got.guidance.best_of, got.guidance.refine_steps) == (
        "refined",
        2,
        100,
    )
