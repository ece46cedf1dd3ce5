"""sample.py's sampling knobs: --eta, --repulsion and --best-of reach the sampling config; bad
values are one-line errors (exit 2) before the model is loaded."""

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
            "--repulsion", "2.5", "--guidance", "guided", "--best-of", "3"]  # fmt: skip
    with pytest.raises(SystemExit):
        script.main(argv)
    cfg = seen["config"].sampling
    assert cfg.eta == 0.7 and cfg.guidance.weights.repulsion == 2.5
    assert cfg.guidance.mode == "guided" and cfg.guidance.best_of == 3


@pytest.mark.parametrize("flag", ["--eta", "--repulsion"])
def test_negative_knobs_are_refused(script, tmp_path, capsys, flag):
    argv = ["--input", str(EXAMPLE), "--out", str(tmp_path / "o"), flag, "-1"]
    assert script.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and flag in err
    assert not (tmp_path / "o").exists()


def test_best_of_below_one_is_refused(script, tmp_path, capsys):
    argv = ["--input", str(EXAMPLE), "--out", str(tmp_path / "o"), "--best-of", "0"]
    assert script.main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--best-of" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("path", sorted((REPO / "configs" / "sample").glob("*.yaml")), ids=str)
def test_shipped_sample_settings_load_and_validate(path):
    from s2hgrasp.capture.pipeline import SampleConfig
    from s2hgrasp.config import load_config

    cfg = load_config(SampleConfig, path)
    cfg.sampling.validate()
    defaults = SampleConfig()
    assert cfg != defaults  # a settings file that changes nothing is a mistake
    # a partial weights section keeps guidance's other tuned weights
    w, d = cfg.sampling.guidance.weights, defaults.sampling.guidance.weights
    assert w.table == d.table and w.self_penetration == d.self_penetration
