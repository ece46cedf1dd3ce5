"""Does a trained denoiser use its noisy input? Its Ĥ_0 error at each timestep.

A diffusion model draws different grasps for one cloud only if its prediction Ĥ_0(H_t, t)
depends on H_t. At low noise H_t / sqrt(ᾱ_t) is already close to H_0, so a denoiser that reads
its input predicts H_0 at least that well; one that has learnt only the conditional mean
E[H_0 | cloud] makes the same error at every t, and every sample of a cloud is that one mean
grasp (inside the object when the scene's grasps come from several sides).

For each timestep t the report gives, over the given scenes and their annotated grasps (in the
model's normalized 61-vector space, mean over scenes and coordinates):

- ``error``: E ‖Ĥ_0(H_t, t) − H_0‖², H_t = sqrt(ᾱ_t) H_0 + sqrt(1 − ᾱ_t) ε;
- ``copy_error``: the same for the input read as the answer, H_t / sqrt(ᾱ_t) (a denoiser that
  ignores H_t does worse than this at low t);
- ``noise_response``: E ‖Ĥ_0(H_t) − Ĥ_0(H_t')‖² for two noise draws ε, ε' (0: the prediction
  does not depend on the noise at that t).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import torch

from s2hgrasp.hand.params import HAND_DIM, TRANSL

__all__ = ["TimestepError", "denoiser_error_by_timestep", "format_timestep_errors"]

DEFAULT_TIMESTEPS = (0, 20, 50, 100, 200, 400, 600, 800, 999)


@dataclasses.dataclass(frozen=True)
class TimestepError:
    """One row of :func:`denoiser_error_by_timestep` (normalized units)."""

    t: int
    error: float
    copy_error: float
    noise_response: float


@torch.no_grad()
def denoiser_error_by_timestep(
    model,
    points: torch.Tensor,
    hands: torch.Tensor,
    *,
    timesteps: Sequence[int] = DEFAULT_TIMESTEPS,
    seed: int = 0,
) -> list[TimestepError]:
    """Ĥ_0 error per timestep of a diffusion grasp model (module docstring).

    model: a diffusion model of ``s2hgrasp.models`` (``sampling_context``, ``denoise``,
    ``normalizer``, ``schedule``); points: (B, N, 3) camera-frame clouds; hands: (B, 61) their
    annotated camera-frame grasps; timesteps: in [0, T); seed: the two noise draws.
    """
    for name in ("sampling_context", "denoise", "normalizer", "schedule"):
        if not hasattr(model, name):
            raise ValueError(f"{type(model).__name__} is not a diffusion model (no {name})")
    if points.ndim != 3 or hands.shape != (points.shape[0], HAND_DIM):
        raise ValueError(
            f"points must be (B, N, 3) and hands (B, {HAND_DIM}), got {tuple(points.shape)} "
            f"and {tuple(hands.shape)}"
        )
    T = model.schedule.num_train_timesteps
    if any(not 0 <= int(t) < T for t in timesteps):
        raise ValueError(f"timesteps must lie in [0, {T})")
    context = model.sampling_context(points.float(), num_grasps=1)
    H0 = hands.float().clone()
    H0[:, TRANSL] = H0[:, TRANSL] - context.centroid
    x0 = model.normalizer.normalize(H0)
    g = torch.Generator(device="cpu").manual_seed(seed)
    eps = torch.randn(x0.shape, generator=g).to(x0.device)
    eps2 = torch.randn(x0.shape, generator=g).to(x0.device)
    rows = []
    for t in timesteps:
        tt = torch.full((x0.shape[0],), int(t), dtype=torch.long, device=x0.device)
        a = model.schedule.alphas_cumprod[int(t)].to(x0.dtype)
        x_t = model.schedule.add_noise(x0, eps, tt)
        pred = model.denoise(x_t, int(t), context)
        pred2 = model.denoise(model.schedule.add_noise(x0, eps2, tt), int(t), context)
        rows.append(
            TimestepError(
                t=int(t),
                error=float((pred - x0).square().mean()),
                copy_error=float((x_t / a.sqrt() - x0).square().mean()),
                noise_response=float((pred - pred2).square().mean()),
            )
        )
    return rows


def format_timestep_errors(rows: Sequence[TimestepError]) -> str:
    """A Markdown table of :func:`denoiser_error_by_timestep`'s rows."""
    lines = [
        "| t | error ‖Ĥ_0 − H_0‖² | input as answer ‖H_t/√ᾱ − H_0‖² | noise response |",
        "|---|---|---|---|",
    ]
    lines += [
        f"| {r.t} | {r.error:.4f} | {r.copy_error:.4g} | {r.noise_response:.4f} |" for r in rows
    ]
    return "\n".join(lines)
