"""run_benchmark.py passes its sampling flags on to the eval step, in a form eval.py parses."""

from __future__ import annotations

import importlib.util
import shlex
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_dry_run_eval_command_carries_eta_diversity_and_repulsion():
    out = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "run_benchmark.py"), "--split", "view",
         "--dry-run", "--eta", "0.5", "--diversity-samples", "4", "--repulsion", "1.5"],
        capture_output=True, text=True, timeout=120, check=True,
    ).stdout  # fmt: skip
    line = next(s for s in out.splitlines() if "scripts/eval.py" in s)
    argv = shlex.split(line)
    argv = argv[argv.index("scripts/eval.py") + 1 :]
    spec = importlib.util.spec_from_file_location("eval_script", ROOT / "scripts" / "eval.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    args = module._parser().parse_args(argv)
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
