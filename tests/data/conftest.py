"""Fixtures for the dataset tests: a hand layer, box objects, their grasp files, a tiny build."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from data_fixtures import box_object, hand_model_name, tiny_config, write_box_grasps

from s2hgrasp.data.builder import build_dataset
from s2hgrasp.hand import load_hand


@pytest.fixture(scope="session")
def hand_spec() -> str:
    """The ``hand`` config value of the test builds: the shipped open hand."""
    return "open"


@pytest.fixture(scope="session")
def hand(hand_spec: str) -> torch.nn.Module:
    return load_hand(hand_spec)


@pytest.fixture(scope="session")
def boxes():
    return [
        box_object(extents=(0.06, 0.08, 0.12), object_id="box_0000", category="box", category_id=0),
        box_object(extents=(0.10, 0.07, 0.05), object_id="box_0001", category="box", category_id=0),
        box_object(extents=(0.05, 0.05, 0.09), object_id="can_0000", category="can", category_id=1),
    ]


@pytest.fixture(scope="session")
def grasp_dir(tmp_path_factory, boxes, hand, hand_spec) -> Path:
    folder = tmp_path_factory.mktemp("grasps")
    for obj in boxes:
        write_box_grasps(
            grasp_dir=folder, obj=obj, hand=hand, hand_model=hand_model_name(hand_spec)
        )
    return folder


@pytest.fixture(scope="session")
def built(tmp_path_factory, boxes, grasp_dir, hand, hand_spec):
    """One unsharded tiny build: (config, BuildResult)."""
    cfg = tiny_config(
        out=tmp_path_factory.mktemp("built") / "ds", grasp_dir=grasp_dir, hand_spec=hand_spec
    )
    result = build_dataset(config=cfg, objects=boxes, hand=hand, progress=False)
    return cfg, result
