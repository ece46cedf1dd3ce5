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
