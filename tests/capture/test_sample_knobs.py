"""sample.py's sampling knobs: --eta and --repulsion reach the sampling config; bad values are
one-line errors (exit 2) before the model is loaded."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLE = REPO / "data" / "examples" / "duck_on_table.ply"


@pytest.fixture(scope="module")
def script():
    spec = importlib.util.spec_from_file_location("sample_knobs", REPO / "scripts" / "sample.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_knobs_reach_the_sampling_config(script, tmp_path, monkeypatch):
    import s2hgrasp.capture.pipeline as pipeline

    seen = {}

    def fake(**kw):
        seen.update(kw)
        raise SystemExit(0)  # stop before sampling

    monkeypatch.setattr(pipeline, "sample_capture", fake)
    argv = ["--input", str(EXAMPLE), "--out", str(tmp_path / "o"), "--eta", "0.7",
            "--repulsion", "2.5", "--guidance", "guided"]  # fmt: skip
    with pytest.raises(SystemExit):
        script.main(argv)
    cfg = seen["config"].sampling
    assert cfg.eta == 0.7 and cfg.guidance.weights.repulsion == 2.5
    assert cfg.guidance.mode == "guided"


@pytest.mark.parametrize("flag", ["--eta", "--repulsion"])
def test_negative_knobs_are_refused(script, tmp_path, capsys, flag):
    argv = ["--input", str(EXAMPLE), "--out", str(tmp_path / "o"), flag, "-1"]
    assert script.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err
    assert not (tmp_path / "o").exists()
