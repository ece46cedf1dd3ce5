"""Fixtures for the model tests: a tiny stand-in hand layer, a synthetic batch, a small config.

The stand-in has the hand layer's interface (``forward_vector(H) -> .vertices / .joints``,
``faces``, ``contact_vertex_ids``) over an ellipsoid "hand" of 162 vertices, so the model
tests run in seconds and do not depend on the open hand asset. Its vertices depend on all four
parameter groups: β scales the template, θ curls the "fingers" (vertices beyond 5 cm along x
bend towards −y), R rotates about the wrist at the origin, T translates.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import pytest
import torch
import trimesh
from torch import nn

from s2hgrasp.hand.lbs import axis_angle_to_matrix
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig
from s2hgrasp.models.synthetic import make_synthetic_batch, tiny_model_config


@dataclasses.dataclass
class StandInOutput:
    vertices: torch.Tensor
    joints: torch.Tensor


class StandInHand(nn.Module):
    def __init__(self) -> None:
        super().__init__()
        sphere = trimesh.creation.icosphere(subdivisions=2)
        v = torch.as_tensor(sphere.vertices, dtype=torch.float32)
        template = v * torch.tensor([0.09, 0.02, 0.045]) + torch.tensor([0.08, 0.0, 0.0])
        self.register_buffer("template", template, persistent=False)
        self.register_buffer(
            "faces", torch.as_tensor(sphere.faces, dtype=torch.long), persistent=False
        )
        self.register_buffer(
            "contact_vertex_ids", torch.nonzero(template[:, 1] < 0)[:, 0], persistent=False
        )

    def forward_vector(self, H: torch.Tensor) -> StandInOutput:
        betas, pose, orient, transl = H[:, :10], H[:, 10:55], H[:, 55:58], H[:, 58:61]
        v = self.template * (1 + 0.03 * betas[:, :1, None])  # (B, V, 3)
        curl = pose.view(-1, 15, 3)[:, :, 2].mean(-1)  # (B,)
        reach = torch.relu(self.template[:, 0] - 0.05) ** 2  # (V,)
        v = v + torch.stack(
            [torch.zeros_like(v[..., 0]), -curl[:, None] * reach * 20, torch.zeros_like(v[..., 0])],
            dim=-1,
        )
        R = axis_angle_to_matrix(orient)  # (B, 3, 3)
        v = v @ R.transpose(1, 2) + transl[:, None]
        return StandInOutput(vertices=v, joints=v[:, :21])


@pytest.fixture(scope="session")
def stand_in_hand() -> StandInHand:
    return StandInHand()


def small_config(**changes: object) -> S2HGraspConfig:
    """A narrow network for fast tests (same structure as the default)."""
    return dataclasses.replace(tiny_model_config(num_categories=5), **changes)


@pytest.fixture(scope="session")
def make_small_config():
    """The ``small_config`` factory, as a fixture (the tests folder is not a package)."""
    return small_config


@pytest.fixture()
def small_batch() -> dict[str, torch.Tensor]:
    return make_synthetic_batch(
        batch_size=4,
        num_points=256,
        num_full=256,
        num_categories=5,
        generator=torch.Generator().manual_seed(1),
    )


@pytest.fixture(scope="session")
def bench_model():
    """``scripts/bench_model.py`` loaded as a module (its reference code and row builders)."""
    script = Path(__file__).resolve().parents[2] / "scripts" / "bench_model.py"
    spec = importlib.util.spec_from_file_location("bench_model_script", script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # for its dataclasses
    spec.loader.exec_module(module)
    return module
