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
    assert cfg.guidance.distinct is True  # the default model's settings file
    single = [*argv, "--config", str(script.SINGLE_SETTINGS)]
    with pytest.raises(SystemExit):
        script.main(single)
    assert seen["config"].sampling.guidance.distinct is False
    assert seen["config"].sampling.guidance.best_of == 3  # the flag beats the file
    with pytest.raises(SystemExit):
        script.main([*single, "--distinct"])
    assert seen["config"].sampling.guidance.distinct is True


def test_the_default_model_samples_with_its_settings_for_different_grasps(
    script, tmp_path, monkeypatch, capsys
):
    """With no --config the default model (named or not) loads configs/sample/diverse.yaml and
    says so; any other checkpoint starts from the plain settings; --config always wins."""
    import s2hgrasp.capture.pipeline as pipeline
    from s2hgrasp.capture.pipeline import SampleConfig
    from s2hgrasp.config import load_config
    from s2hgrasp.pretrained import SHIPPED_CHECKPOINT

    diverse, single = str(script.DIVERSE_SETTINGS), str(script.SINGLE_SETTINGS)
    assert script._settings_file(None, None) == diverse
    assert script._settings_file(None, str(SHIPPED_CHECKPOINT)) == diverse
    assert script._settings_file(None, str(tmp_path / "mine.pt")) is None
    assert script._settings_file(single, None) == single
    assert script._settings_file("edm.yaml", str(tmp_path / "mine.pt")) == "edm.yaml"

    seen = {}

    def fake(**kw):
        seen.update(kw)
        raise SystemExit(0)

    monkeypatch.setattr(pipeline, "sample_capture", fake)
    base = ["--input", str(EXAMPLE), "--out", str(tmp_path / "o")]
    with pytest.raises(SystemExit):
        script.main(base)
    assert seen["config"] == load_config(SampleConfig, diverse)
    assert "settings: " in capsys.readouterr().out
    with pytest.raises(SystemExit):
        script.main([*base, "--config", single])
    assert seen["config"] == SampleConfig()
    assert "settings: " not in capsys.readouterr().out


def test_the_single_draw_settings_are_the_library_defaults():
    """configs/sample/single.yaml, the way back from the default model's settings, holds
    exactly the library's defaults (what eval.py's @refined runs)."""
    from s2hgrasp.capture.pipeline import SampleConfig
    from s2hgrasp.config import load_config

    assert load_config(SampleConfig, REPO / "configs" / "sample" / "single.yaml") == SampleConfig()


def test_distinct_without_candidates_to_choose_from_says_so(script, tmp_path, monkeypatch, capsys):
    import s2hgrasp.capture.pipeline as pipeline

    def fake(**kw):
        raise SystemExit(0)

    monkeypatch.setattr(pipeline, "sample_capture", fake)
    base = ["--input", str(EXAMPLE), "--out", str(tmp_path / "o"), "--distinct"]
    single = ["--config", str(script.SINGLE_SETTINGS)]
    for extra, noted in (([*single], True), ([*single, "--best-of", "3"], False),
                         ([*single, "--best-of", "3", "--guidance", "none"], True),
                         ([], False), (["--best-of", "1"], True)):  # fmt: skip
        with pytest.raises(SystemExit):
            script.main([*base, *extra])
        assert ("changes nothing" in capsys.readouterr().out) is noted, extra
    # the default settings' own distinct, with guidance off: nothing asked, nothing said
    with pytest.raises(SystemExit):
        script.main([*base[:-1], "--guidance", "none"])
    assert "changes nothing" not in capsys.readouterr().out


def test_the_diverse_settings_keep_the_default_energy_but_repulsion(script, tmp_path, monkeypatch):
    """configs/sample/diverse.yaml changes the selection, the repulsion and settling and the
    solver (10 DPM-Solver++ steps, the last 2 guided), nothing else of the default guidance (a
    partial weights section must not reset the other weights)."""
    import dataclasses

    import s2hgrasp.capture.pipeline as pipeline
    from s2hgrasp.guidance.config import GuidanceConfig

    seen = {}

    def fake(**kw):
        seen.update(kw)
        raise SystemExit(0)

    monkeypatch.setattr(pipeline, "sample_capture", fake)
    argv = ["--input", str(EXAMPLE), "--out", str(tmp_path / "o"),
            "--config", str(script.DIVERSE_SETTINGS)]  # fmt: skip
    with pytest.raises(SystemExit):
        script.main(argv)
    g = seen["config"].sampling.guidance
    assert g.distinct and g.best_of > 1 and g.select == "critic" and g.weights.repulsion > 0
    default = GuidanceConfig()
    changed = {"best_of", "select", "distinct", "settle_steps", "weights", "last_steps"}
    for f in dataclasses.fields(GuidanceConfig):
        if f.name not in changed:
            assert getattr(g, f.name) == getattr(default, f.name), f.name
    w = dataclasses.replace(g.weights, repulsion=default.weights.repulsion)
    assert w == default.weights
    # 10 DPM-Solver++ steps, the last 2 guided, in place of the model's 50 DDIM steps
    sampling = seen["config"].sampling
    assert (sampling.sampler, sampling.steps, g.last_steps) == ("dpmsolver++", 10, 2)
    assert sampling.eta is None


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
    if path.name != "single.yaml":  # the library's defaults, spelled out (test above)
        assert cfg != defaults  # a settings file that changes nothing is a mistake
    # a partial weights section keeps guidance's other tuned weights
    w, d = cfg.sampling.guidance.weights, defaults.sampling.guidance.weights
    assert w.table == d.table and w.self_penetration == d.self_penetration
