"""The per-timestep denoiser report on stand-ins with known answers and on a real network."""

from __future__ import annotations

from types import SimpleNamespace

import pytest
import torch

from s2hgrasp.diffusion.normalization import HandNormalizer, default_bounds
from s2hgrasp.diffusion.schedule import make_schedule
from s2hgrasp.evaluation.denoiser import denoiser_error_by_timestep, format_timestep_errors
from s2hgrasp.models.s2hgrasp_net import build_model

TIMESTEPS = (0, 100, 500, 999)


class StandIn:
    """A diffusion model whose denoiser copies its input (``copy``) or returns zeros."""

    def __init__(self, copy: bool):
        self.copy = copy
        self.schedule = make_schedule("cosine", 1000)
        self.normalizer = HandNormalizer(*default_bounds(transl_bound=0.25))

    def sampling_context(self, points, *, num_grasps):
        return SimpleNamespace(centroid=points.mean(1))

    def denoise(self, x, t, context):
        if not self.copy:
            return torch.zeros_like(x)
        return x / self.schedule.alphas_cumprod[t].to(x.dtype).sqrt()


def _scenes(B=8):
    g = torch.Generator().manual_seed(0)
    points = torch.randn(B, 64, 3, generator=g) * 0.03 + torch.tensor([0.0, 0.0, 0.45])
    hands = torch.zeros(B, 61)
    hands[:, 55:58] = 0.1 * torch.randn(B, 3, generator=g)  # global orientation
    hands[:, 58:] = points.mean(1) + 0.05 * torch.randn(B, 3, generator=g)
    return points, hands


def test_a_copying_denoiser_makes_the_copy_error():
    points, hands = _scenes()
    rows = denoiser_error_by_timestep(StandIn(copy=True), points, hands, timesteps=TIMESTEPS)
    for r in rows:
        assert r.error == pytest.approx(r.copy_error, rel=1e-4, abs=1e-9)
    # The copy error is (1 − ᾱ)/ᾱ · E ε² ≈ (1 − ᾱ)/ᾱ; its noise response twice that.
    a = make_schedule("cosine", 1000).alphas_cumprod[500].item()
    mid = rows[2]
    assert mid.copy_error == pytest.approx((1 - a) / a, rel=0.35)
    assert mid.noise_response == pytest.approx(2 * mid.copy_error, rel=0.5)
    assert rows[0].copy_error < 1e-3 < rows[-1].copy_error


def test_a_denoiser_that_ignores_its_input_has_one_error_and_no_noise_response():
    points, hands = _scenes()
    model = StandIn(copy=False)
    rows = denoiser_error_by_timestep(model, points, hands, timesteps=TIMESTEPS)
    H0 = hands.clone()
    H0[:, 58:] -= points.mean(1)
    want = float(model.normalizer.normalize(H0).square().mean())  # ‖0 − x0‖²
    assert [r.error for r in rows] == pytest.approx([want] * len(rows))
    assert all(r.noise_response == 0 for r in rows)
    table = format_timestep_errors(rows)
    assert table.count("\n") == len(rows) + 1 and "| 999 |" in table


def test_real_network_and_bad_input(stand_in_hand, make_small_config):
    model = build_model(make_small_config(), hand=stand_in_hand).eval()
    points, hands = _scenes(3)
    rows = denoiser_error_by_timestep(model, points, hands, timesteps=(0, 999))
    assert len(rows) == 2 and all(r.error >= 0 and r.noise_response >= 0 for r in rows)
    with pytest.raises(ValueError, match="timesteps must lie"):
        denoiser_error_by_timestep(model, points, hands, timesteps=(1000,))
    with pytest.raises(ValueError, match="hands"):
        denoiser_error_by_timestep(model, points, hands[:, :60])
    with pytest.raises(ValueError, match="not a diffusion model"):
        denoiser_error_by_timestep(object(), points, hands)
