"""Shared fixtures for the grasp-synthesis tests: the shipped open hand and a tiny config."""

from __future__ import annotations

from pathlib import Path

import pytest

from s2hgrasp.config import load_config
from s2hgrasp.grasps.synthesize import GraspScorer, GraspSynthesizer, SynthConfig
from s2hgrasp.hand import load_hand

FAST_CONFIG = Path(__file__).resolve().parents[2] / "configs" / "grasps" / "fast.yaml"


@pytest.fixture(scope="session")
def hand():
    return load_hand("open")


@pytest.fixture(scope="session")
def fast_cfg() -> SynthConfig:
    return load_config(SynthConfig, FAST_CONFIG)


@pytest.fixture(scope="session")
def synth(hand, fast_cfg) -> GraspSynthesizer:
    return GraspSynthesizer(hand=hand, cfg=fast_cfg, hand_model="open")


@pytest.fixture(scope="session")
def scorer(hand, synth, fast_cfg) -> GraspScorer:
    return GraspScorer(
        hand_faces=hand.faces.numpy(),
        vertex_finger=synth.finger_labels,
        gravity=fast_cfg.filter.gravity,
    )
