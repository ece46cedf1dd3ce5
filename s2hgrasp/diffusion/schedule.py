"""Noise schedules of the forward diffusion over hand parameters (DDPM, Ho et al. 2020).

``ᾱ_t = Π_{i≤t} α_i`` with ``α_t = 1 − β_t``. Two schedules:
- "cosine" (Nichol & Dhariwal 2021): ``ᾱ(t) = f(t)/f(0)``, ``f(t) = cos²(((t/T) + s)/(1 + s)·π/2)``,
  s = 0.008, β clipped at 0.999;
- "linear" (Ho et al. 2020): β from 1e-4 to 0.02 over T steps.
Both reach noise at the last step (ᾱ_{T−1} < 1e-2 for T = 1000), so sampling may start from
N(0, I): a schedule whose last ᾱ is far from 0 while sampling starts from pure noise is a known
bug (docs/design.md, "Diffusion"). Timesteps are 0-based: t ∈ {0, …, T−1}, as in diffusers.

The forward process (``NoiseSchedule.add_noise``) is the standard
``H_t = sqrt(ᾱ_t) H_0 + sqrt(1 − ᾱ_t) ε``. The S2HGrasp paper's equation for H_t swaps ᾱ_t and
1 − ᾱ_t (a typo: with it, t = 0 would be pure noise); this module uses the standard form.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal

import torch

__all__ = ["NoiseSchedule", "make_schedule"]

ScheduleKind = Literal["cosine", "linear"]


@dataclasses.dataclass
class NoiseSchedule:
    """betas, alphas_cumprod: (T,) float64; ``alphas_cumprod[t] = ᾱ_t``."""

    betas: torch.Tensor
    alphas_cumprod: torch.Tensor

    @property
    def num_train_timesteps(self) -> int:
        return int(self.betas.shape[0])

    def add_noise(
        self, x0: torch.Tensor, noise: torch.Tensor, timesteps: torch.Tensor
    ) -> torch.Tensor:
        """H_t = sqrt(ᾱ_t) x0 + sqrt(1 − ᾱ_t) ε.

        x0, noise: (B, D) float; timesteps: (B,) long in [0, T).
        """
        if x0.shape != noise.shape:
            raise ValueError(f"x0 {tuple(x0.shape)} and noise {tuple(noise.shape)} differ")
        if timesteps.shape != x0.shape[:1]:
            raise ValueError(f"timesteps must be ({x0.shape[0]},), got {tuple(timesteps.shape)}")
        if timesteps.numel() and (
            int(timesteps.min()) < 0 or int(timesteps.max()) >= len(self.betas)
        ):
            raise ValueError(f"timesteps must lie in [0, {len(self.betas)})")
        a = self.alphas_cumprod.to(device=x0.device)[timesteps.to(x0.device)].to(x0.dtype)
        a = a.view(-1, *([1] * (x0.dim() - 1)))
        return a.sqrt() * x0 + (1 - a).sqrt() * noise


def make_schedule(kind: ScheduleKind = "cosine", num_train_timesteps: int = 1000) -> NoiseSchedule:
    """Build a schedule of ``num_train_timesteps`` steps (see the module docstring)."""
    T = num_train_timesteps
    if T < 2:
        raise ValueError(f"num_train_timesteps must be >= 2, got {T}")
    if kind == "cosine":
        s = 0.008
        steps = torch.arange(T + 1, dtype=torch.float64) / T
        f = torch.cos((steps + s) / (1 + s) * math.pi / 2) ** 2
        betas = (1 - f[1:] / f[:-1]).clamp(max=0.999)
    elif kind == "linear":
        betas = torch.linspace(1e-4, 0.02, T, dtype=torch.float64)
    else:
        raise ValueError(f"unknown schedule kind {kind!r} (use 'cosine' or 'linear')")
    alphas_cumprod = torch.cumprod(1 - betas, dim=0)
    return NoiseSchedule(betas=betas, alphas_cumprod=alphas_cumprod)
