"""s2hgrasp.cli and the owned --out folders of s2hgrasp.io, and the scripts' cheap refusals,
called in-process through each script's ``main(argv)``."""

import importlib.util
import json
import os
from pathlib import Path

import pytest

from s2hgrasp.cli import (
    CLIError,
    check_config_file,
    check_eval_dataset,
    check_input_file,
    check_writable_dir,
    error_line,
    main_wrapper,
)
from s2hgrasp.config import ConfigError
from s2hgrasp.io import EVAL_OUTPUTS, SAMPLE_OUTPUTS, OutputFolderError

REPO = Path(__file__).resolve().parents[2]
AS_ROOT = os.geteuid() == 0  # root writes into read-only folders


def script(name: str):
    spec = importlib.util.spec_from_file_location(f"{name}_script", REPO / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_main_wrapper_turns_expected_errors_into_one_line_and_status_2(capsys):
    @main_wrapper("demo.py", extra=(FloatingPointError,))
    def main(argv):
        kind = argv[0]
        if kind == "config":
            raise ConfigError("unknown config key a.b (valid keys of X: c)\nsecond line")
        if kind == "os":
            raise FileNotFoundError("  no   such\tfile ")
        if kind == "fp":
            raise FloatingPointError("loss is nan at step 3")
        if kind == "bug":
            raise KeyError("a bug: a traceback, not a one-liner")
        return 0

    assert main(["ok"]) == 0
    assert main(["config"]) == 2
    assert (
        capsys.readouterr().err == "demo.py: error: unknown config key a.b (valid keys of X: c)\n"
    )
    assert main(["os"]) == 2
    assert capsys.readouterr().err == "demo.py: error: no such file\n"
    assert main(["fp"]) == 2
    assert "loss is nan" in capsys.readouterr().err
    with pytest.raises(KeyError):
        main(["bug"])
    assert error_line(ValueError("")) == "ValueError"


def test_check_input_file(tmp_path):
    f = tmp_path / "a.ply"
    f.write_text("x")
    assert check_input_file(f) == f
    with pytest.raises(CLIError, match=r"^--input .*nope\.ply does not exist$"):
        check_input_file(tmp_path / "nope.ply", what="--input")
    with pytest.raises(CLIError, match="is not a file"):
        check_input_file(tmp_path)


def test_check_eval_dataset_reads_the_scene_set_of_a_dataset_evaluation(tmp_path):
    scenes = {"kind": "dataset", "root": "data/built/x", "split": "view", "subset": "test"}
    (tmp_path / "summary.json").write_text(json.dumps({"meta": {"scenes": scenes}}))
    assert check_eval_dataset(tmp_path) == scenes
    with pytest.raises(CLIError, match="summary.json .* does not exist"):
        check_eval_dataset(tmp_path / "elsewhere")
    for text, message in (
        ("not json", "is not an eval.py summary"),
        ("[1, 2]", "is not an eval.py summary"),
        (json.dumps({"meta": {}}), "is not an eval.py summary"),
        (json.dumps({"meta": {"scenes": "x"}}), "is not an eval.py summary"),
        (json.dumps({"meta": {"scenes": {"kind": "objects"}}}), "not an evaluation of a dataset"),
    ):
        (tmp_path / "summary.json").write_text(text)
        with pytest.raises(CLIError, match=message):
            check_eval_dataset(tmp_path)


def test_check_writable_dir_creates_nothing(tmp_path):
    deep = tmp_path / "a" / "b" / "c"
    assert check_writable_dir(deep) == deep
    assert list(tmp_path.iterdir()) == []  # neither the folders nor the probe file remain
    (tmp_path / "file").write_text("x")
    with pytest.raises(CLIError, match=r"file is not a folder"):
        check_writable_dir(tmp_path / "file" / "sub")
    with pytest.raises(CLIError, match=r"^--out /proc/x/y: cannot write in /proc"):
        check_writable_dir("/proc/x/y")


@pytest.mark.skipif(AS_ROOT, reason="root may write into a read-only folder")
def test_check_writable_dir_refuses_a_read_only_folder(tmp_path):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        with pytest.raises(CLIError, match="cannot write in"):
            check_writable_dir(ro / "out")
    finally:
        ro.chmod(0o755)


def test_check_config_file_parses_yaml_and_its_base(tmp_path):
    base = tmp_path / "base.yaml"
    base.write_text("a: 1\n")
    good = tmp_path / "good.yaml"
    good.write_text("_base_: base.yaml\nb: 2\n")
    assert check_config_file(good) == good
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [1, 2\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        check_config_file(bad)
    with pytest.raises(CLIError, match="does not exist"):
        check_config_file(tmp_path / "none.yaml")


def test_output_folder_rules(tmp_path):
    out = tmp_path / "o"
    SAMPLE_OUTPUTS.check(out, overwrite=False)  # new
    out.mkdir()
    SAMPLE_OUTPUTS.check(out, overwrite=False)  # empty
    (out / "grasp_000.obj").write_text("v")
    with pytest.raises(OutputFolderError, match="pass --overwrite"):
        SAMPLE_OUTPUTS.check(out, overwrite=False)
    SAMPLE_OUTPUTS.check(out, overwrite=True)  # only sample.py's names: an older sample folder
    (out / "mine.txt").write_text("m")
    with pytest.raises(OutputFolderError, match="not written by sample.py"):
        SAMPLE_OUTPUTS.check(out, overwrite=True)
    SAMPLE_OUTPUTS.mark(out)
    SAMPLE_OUTPUTS.check(out, overwrite=True)
    assert [p.name for p in SAMPLE_OUTPUTS.clear(out)] == ["grasp_000.obj"]
    assert sorted(p.name for p in out.iterdir()) == [".s2hgrasp-sample", "mine.txt"]
    assert not EVAL_OUTPUTS.owns("grasp_000.obj") and EVAL_OUTPUTS.owns("renders")


# -- eval.py -------------------------------------------------------------------------------


def _previous_eval(out: Path) -> None:
    (out / "renders").mkdir(parents=True)
    (out / "renders" / "OldMethod_best_0.png").write_bytes(b"png")
    (out / "table.md").write_text("old table\n")
    (out / "summary.json").write_text("{}\n")
    EVAL_OUTPUTS.mark(out)


def _eval_argv(tmp_path: Path, out: Path) -> list[str]:
    ckpt = tmp_path / "model.pt"
    ckpt.write_bytes(b"not read by these tests")
    return ["--checkpoint", str(ckpt), "--split", "view", "--out", str(out)]


def test_eval_refuses_an_existing_out_without_overwrite(tmp_path, capsys):
    out = tmp_path / "ev"
    _previous_eval(out)
    before = sorted(p.relative_to(out) for p in out.rglob("*"))
    assert script("eval").main(_eval_argv(tmp_path, out)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("eval.py: error: --out ")
    assert "pass --overwrite" in err
    assert sorted(p.relative_to(out) for p in out.rglob("*")) == before


def test_eval_overwrite_refuses_a_folder_eval_did_not_write(tmp_path, capsys):
    out = tmp_path / "paper"
    out.mkdir()
    (out / "draft.tex").write_text("x")
    assert script("eval").main([*_eval_argv(tmp_path, out), "--overwrite"]) == 2
    assert "not written by eval.py" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["draft.tex"]


def test_eval_overwrite_clears_only_the_previous_evaluation(tmp_path, capsys, monkeypatch):
    """The evaluation itself is replaced by a stand-in that writes a new table: what matters
    here is what is left in --out around it (no render of the previous run)."""
    import s2hgrasp.evaluation.run as evaluate

    out = tmp_path / "ev"
    _previous_eval(out)
    (out / "notes.txt").write_text("mine")
    seen = {}

    class Report:
        table_md = out / "table.md"

    class Run:
        report = Report()

    def fake_run(**kw):
        seen.update(kw)
        seen["left"] = sorted(p.name for p in out.iterdir())
        (out / "table.md").write_text("new table\n")
        return Run()

    monkeypatch.setattr(evaluate, "run_evaluation_cli", fake_run)
    monkeypatch.setattr(evaluate, "EvalOptions", lambda **kw: kw)  # its fields are not the point
    assert script("eval").main([*_eval_argv(tmp_path, out), "--overwrite"]) == 0
    assert seen["left"] == [".s2hgrasp-eval", "notes.txt"]  # renders/ and the tables went
    assert seen["out"] == str(out)
    assert sorted(p.name for p in out.iterdir()) == [".s2hgrasp-eval", "notes.txt", "table.md"]
    assert "new table" in capsys.readouterr().out


def test_eval_shards_share_a_folder_but_never_overwrite(tmp_path, capsys):
    out = tmp_path / "ev"
    argv = [*_eval_argv(tmp_path, out), "--shard", "0/2"]
    assert script("eval").main([*argv, "--overwrite"]) == 2
    assert "cannot be used with --shard" in capsys.readouterr().err
    _previous_eval(out)  # a finished report
    assert script("eval").main(argv) == 2
    assert "holds a finished evaluation" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--split", "view"], "give at least one --checkpoint"),
        (["--checkpoint", "/nonexistent.pt", "--split", "view"], "/nonexistent.pt does not exist"),
        (["--checkpoint", "{ckpt}"], "give exactly one of --split"),
        (["--checkpoint", "{ckpt}", "--objects", "/nonexistent"], "is not a folder"),
        (["--checkpoint", "{ckpt}", "--split", "view", "--out", "/proc/e"], "cannot write in"),
        (["--checkpoint", "{ckpt}", "--split", "view", "--shard", "1of2"], "K/N"),
        (["--checkpoint", "{ckpt}", "--split", "view", "--roles", "ours"], "--roles must"),
    ],
)
def test_eval_cheap_refusals_are_one_line(tmp_path, capsys, argv, message):
    ckpt = tmp_path / "m.pt"
    ckpt.write_bytes(b"x")
    argv = [a.replace("{ckpt}", str(ckpt)) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "out")]
    assert script("eval").main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("eval.py: error: ") and message in err, err
    assert not (tmp_path / "out").exists()


def test_benchmark_eval_command_replaces_its_own_table():
    from s2hgrasp.evaluation.benchmark import eval_command

    assert "--overwrite" in eval_command("view", out=Path("outputs/x"))


# -- the other scripts' cheap refusals ---------------------------------------------------


def test_export_checkpoint_refusals(tmp_path, capsys):
    main = script("export_checkpoint").main
    assert main([str(tmp_path / "none.pt"), str(tmp_path / "o.pt")]) == 2
    assert "checkpoint" in capsys.readouterr().err
    src = tmp_path / "src.pt"
    src.write_bytes(b"x")
    assert main([str(src), "/proc/x/o.pt"]) == 2
    assert capsys.readouterr().err.startswith("export_checkpoint.py: error: dst /proc/x")


def test_synthesize_and_build_refuse_unwritable_out_and_bad_yaml(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text("a: [\n")
    synth = script("synthesize_grasps").main
    assert synth(["--objects", "procedural:box:0", "--out", "/proc/g"]) == 2
    assert "--out /proc/g: cannot write in /proc" in capsys.readouterr().err
    assert synth(["--objects", "procedural:box:0", "--out", "g", "--config", str(bad)]) == 2
    assert "not valid YAML" in capsys.readouterr().err
    build = script("build_dataset").main
    assert build(["--config", str(bad)]) == 2
    assert "not valid YAML" in capsys.readouterr().err
    good = tmp_path / "good.yaml"
    good.write_text("out: /proc/built\n")
    assert build(["--config", str(good)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("build_dataset.py: error: out /proc/built: cannot write in /proc")


def test_train_refuses_an_unwritable_run_directory(tmp_path, capsys):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(json.dumps({"run": {"out_dir": "/proc/runs", "name": "x"}}))
    assert script("train").main(["--config", str(cfg)]) == 2
    assert "run directory /proc/runs/x: cannot write in /proc" in capsys.readouterr().err
