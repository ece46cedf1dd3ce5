"""Reference DDIM sampler (Song et al. 2021) for x0-predicting denoisers, written out by hand.

The slow, obviously-correct reference that the library's sampler
(``s2hgrasp.diffusion.solvers.make_sampler("ddim", ...)``, backed by diffusers) is tested
against, step for step.

The S2HGrasp sampling step (paper, sec. 3.3):
``H_{t−1} = sqrt(ᾱ_prev) Ĥ_0 + sqrt(1 − ᾱ_prev − σ_t²) ε̂ + σ_t z``, with
``ε̂ = (H_t − sqrt(ᾱ_t) Ĥ_0) / sqrt(1 − ᾱ_t)`` (the noise implied by the x0 prediction) and
``σ_t = η sqrt((1 − ᾱ_prev)/(1 − ᾱ_t)) sqrt(1 − ᾱ_t/ᾱ_prev)``; η = 0 is deterministic DDIM,
η = 1 the DDPM posterior. "prev" is the next timestep of the inference schedule; after the last
one ᾱ_prev = 1, so the final sample is Ĥ_0 itself.

Modelled on diffusers' ``DDIMScheduler`` (``prediction_type="sample"``,
``timestep_spacing="trailing"``, ``set_alpha_to_one=True``); a test checks step-for-step
agreement. "trailing" spacing starts at t = T−1, where ᾱ ≈ 0, so the pure-noise start matches
the training distribution (diffusers' default "leading" spacing starts at T − T/n).
"""

from __future__ import annotations

import dataclasses

import torch

from s2hgrasp.diffusion.schedule import NoiseSchedule

__all__ = ["DDIMSampler", "DDIMStepOutput"]


@dataclasses.dataclass
class DDIMStepOutput:
    """prev_sample: (B, D) H_{t_prev}; pred_original_sample: (B, D) the (clipped) Ĥ_0."""

    prev_sample: torch.Tensor
    pred_original_sample: torch.Tensor


class DDIMSampler:
    """DDIM steps over a ``NoiseSchedule``.

    clip_sample: if set, Ĥ_0 is clamped to ±clip_sample before the step, and ε̂ is re-derived
    from the clamped Ĥ_0 (diffusers' ``use_clipped_model_output=True``).
    """

    def __init__(self, schedule: NoiseSchedule, clip_sample: float | None = None) -> None:
        self.schedule = schedule
        self.clip_sample = clip_sample
        self.timesteps = torch.empty(0, dtype=torch.long)

    @property
    def num_train_timesteps(self) -> int:
        return self.schedule.num_train_timesteps

    def set_timesteps(self, num_inference_steps: int) -> torch.Tensor:
        """Pick ``num_inference_steps`` timesteps, descending, "trailing" spacing.

        Returns (and stores in ``self.timesteps``) (n,) long, first T−1, e.g. T=1000, n=10:
        999, 899, …, 99.
        """
        T = self.num_train_timesteps
        n = num_inference_steps
        if not 1 <= n <= T:
            raise ValueError(f"num_inference_steps must be in [1, {T}], got {n}")
        ts = torch.round(torch.arange(T, 0, -T / n, dtype=torch.float64)).long() - 1
        self.timesteps = ts
        return ts

    def previous_timestep(self, timestep: int) -> int:
        """The timestep after ``timestep`` in the inference schedule; −1 after the last one."""
        hits = (self.timesteps == timestep).nonzero()
        if hits.numel() == 0:
            raise ValueError(
                f"timestep {timestep} is not in the inference schedule; call set_timesteps"
            )
        i = int(hits[0, 0])
        return int(self.timesteps[i + 1]) if i + 1 < len(self.timesteps) else -1

    def _alpha_bar(self, t: int) -> float:
        return 1.0 if t < 0 else float(self.schedule.alphas_cumprod[t])

    def step(
        self,
        model_output: torch.Tensor,
        timestep: int,
        sample: torch.Tensor,
        eta: float = 0.0,
        generator: torch.Generator | None = None,
        variance_noise: torch.Tensor | None = None,
    ) -> DDIMStepOutput:
        """One DDIM update from ``timestep`` to the next timestep of the schedule.

        model_output: (B, D) Ĥ_0, the denoiser's x0 prediction at ``timestep``.
        timestep: int in ``self.timesteps``.
        sample: (B, D) H_t.
        eta: η ≥ 0, the stochasticity (0: deterministic).
        generator: for the noise z when η > 0; variance_noise: (B, D) z given explicitly
        (at most one of the two).
        """
        if model_output.shape != sample.shape:
            raise ValueError(
                f"model_output {tuple(model_output.shape)} != sample {tuple(sample.shape)}"
            )
        if eta < 0:
            raise ValueError(f"eta must be >= 0, got {eta}")
        if generator is not None and variance_noise is not None:
            raise ValueError("pass generator or variance_noise, not both")
        t = int(timestep)
        t_prev = self.previous_timestep(t)
        a_t = self._alpha_bar(t)
        a_prev = self._alpha_bar(t_prev)
        x0 = model_output
        if self.clip_sample is not None:
            x0 = x0.clamp(-self.clip_sample, self.clip_sample)
        eps = (sample - a_t**0.5 * x0) / (1 - a_t) ** 0.5
        variance = (1 - a_prev) / (1 - a_t) * (1 - a_t / a_prev)
        sigma = eta * max(variance, 0.0) ** 0.5
        prev = a_prev**0.5 * x0 + max(1 - a_prev - sigma**2, 0.0) ** 0.5 * eps
        if eta > 0:
            if variance_noise is None:
                device = generator.device if generator is not None else sample.device
                variance_noise = torch.randn(
                    sample.shape, generator=generator, device=device, dtype=sample.dtype
                ).to(sample.device)
            prev = prev + sigma * variance_noise
        return DDIMStepOutput(prev_sample=prev, pred_original_sample=x0)

    def add_noise(
        self, x0: torch.Tensor, noise: torch.Tensor, timesteps: torch.Tensor
    ) -> torch.Tensor:
        """The forward process, ``H_t = sqrt(ᾱ_t) x0 + sqrt(1 − ᾱ_t) ε`` (see schedule.py)."""
        return self.schedule.add_noise(x0, noise, timesteps)
