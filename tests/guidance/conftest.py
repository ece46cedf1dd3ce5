"""Fixtures of the sampling-level guidance tests: a tiny untrained S2HGrasp network and two
synthetic scenes (modules that define their own ``hand`` keep it)."""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.hand import load_hand
from s2hgrasp.models.s2hgrasp_net import S2HGraspNet
from s2hgrasp.models.synthetic import make_synthetic_batch, tiny_model_config


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


@pytest.fixture(scope="module")
def net(hand):
    torch.manual_seed(0)
    return S2HGraspNet(tiny_model_config(denoiser_layers=1), hand).eval()


@pytest.fixture(scope="module")
def batch(hand):
    return make_synthetic_batch(
        batch_size=2, num_points=400, hand=hand, generator=torch.Generator().manual_seed(4)
    )


@pytest.fixture(scope="module")
def make_problem(net, batch):
    """config -> the guidance problem of both synthetic scenes (their labels and table plane,
    no completion), as sampling builds it."""
    from s2hgrasp.guidance import guided

    def make(config):
        return guided.guidance_problem(
            points=batch["points"],
            point_labels=batch["point_labels"],
            completion=None,
            table_plane=batch["table_plane"],
            model_plane=None,
            hand=net.hand,
            config=config,
            generator=torch.Generator().manual_seed(0),
        )

    return make
