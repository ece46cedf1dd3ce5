"""build_dataset.py: a build that keeps no sample is an error, with the drop reasons."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

from data_fixtures import hand_model_name, write_box_grasps

from s2hgrasp.config import load_config
from s2hgrasp.data.config import BuildConfig
from s2hgrasp.objects import iter_objects

REPO = Path(__file__).parents[2]
TINY = REPO / "configs" / "data" / "tiny.yaml"


def _script():
    spec = importlib.util.spec_from_file_location("build_script", REPO / "scripts/build_dataset.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_no_grasp_clears_the_table_exits_2_with_the_reason(tmp_path, hand, hand_spec, capsys):
    objects = list(iter_objects(load_config(BuildConfig, TINY).objects))
    for obj in objects:
        write_box_grasps(
            grasp_dir=tmp_path / "g", obj=obj, hand=hand, hand_model=hand_model_name(hand_spec)
        )
    out = tmp_path / "ds"
    # Every hand vertex would have to be 1 m above the table: no grasp can clear it.
    argv = ["--config", str(TINY), "--no-progress", f"out={out}", f"grasps={tmp_path / 'g'}"]
    argv += [f"hand={hand_spec}", "settle.poses=1", "table_clearance=1.0"]
    code = _script().main(argv)
    captured = capsys.readouterr()
    assert code == 2
    err = captured.err.strip().splitlines()
    assert len(err) == 1, captured.err
    scenes = len(objects)  # one pose each
    assert f"0 samples: all {scenes} scenes were dropped" in err[0]
    assert f"{scenes} no_valid_grasp: every grasp touches the table" in err[0]
    assert "100% of (grasp, pose) pairs" in err[0]
    card = json.loads((out / "card.json").read_text())  # the card agrees with the message
    assert card["samples"] == 0 and card["dropped_scenes"] == {"no_valid_grasp": scenes}
    assert "dataset tiny" in captured.out  # the card is still printed


def test_a_normal_build_still_exits_0(tmp_path, hand, hand_spec, capsys):
    objects = list(iter_objects("procedural:box:0"))
    write_box_grasps(
        grasp_dir=tmp_path / "g", obj=objects[0], hand=hand, hand_model=hand_model_name(hand_spec)
    )
    argv = ["--config", str(TINY), "--no-progress", f"out={tmp_path / 'ds'}"]
    argv += [f"grasps={tmp_path / 'g'}", f"hand={hand_spec}", "settle.poses=1"]
    argv += ["objects=procedural:box:0", "cameras.per_ring=2"]
    code = _script().main(argv)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert json.loads((tmp_path / "ds" / "card.json").read_text())["samples"] > 0
