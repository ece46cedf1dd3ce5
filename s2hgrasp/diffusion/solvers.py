"""Samplers for x0-predicting denoisers: DDIM and DPM-Solver++, backed by diffusers' schedulers.

``make_sampler(kind, schedule)`` returns a weight-free object (not an ``nn.Module``) with
``set_timesteps(n)``, ``.timesteps`` and ``step(model_output, t, sample, eta) -> StepOutput``;
the loop that calls the denoiser lives outside it. ``model_output`` is always the denoiser's
x0 prediction Ĥ_0 (the S2HGrasp paper's parameterization); a caller may modify it before the
step (guidance), both solvers accept any x0.

- "ddim" (Song et al. 2021; the paper, sec. 3.3): diffusers' ``DDIMScheduler``,
  ``H_{t'} = sqrt(ᾱ_{t'}) Ĥ_0 + sqrt(1 − ᾱ_{t'} − σ_t²) ε̂ + σ_t z`` with
  ``ε̂ = (H_t − sqrt(ᾱ_t) Ĥ_0) / sqrt(1 − ᾱ_t)`` and
  ``σ_t = η sqrt((1 − ᾱ_{t'})/(1 − ᾱ_t)) sqrt(1 − ᾱ_t/ᾱ_{t'})``, t' the next timestep of the
  inference schedule (ᾱ = 1 after the last), so the final sample is Ĥ_0 itself.
- "dpmsolver++" (Lu et al. 2022, multistep, 2nd order, data prediction): diffusers'
  ``DPMSolverMultistepScheduler(algorithm_type="dpmsolver++", solver_order=2,
  lower_order_final=True, final_sigmas_type="zero")``: the last step is first order to σ = 0,
  so the final sample is again the last Ĥ_0. Deterministic (η must be 0). It keeps a history of
  the previous Ĥ_0: one sampler (or one ``set_timesteps`` call) per sampling run, steps in order.

Both use ``prediction_type="sample"`` and "trailing" spacing (timesteps T−1, T−1−T/n, …): the
first step is at ᾱ ≈ 0, where the pure-noise start matches training (diffusers' default
"leading" spacing starts at T − T/n). The schedule is the model's own ᾱ: ``trained_betas``
derived from ``schedule.alphas_cumprod`` configure the scheduler, then its ᾱ tables are
replaced by the float64 ones of the schedule (diffusers rebuilds ᾱ as a float32 cumulative
product, which drifts by ~1e-6 relative from the ᾱ the model was trained with).

What diffusers cannot express, done here instead:
- DDIM's previous timestep: ``DDIMScheduler.step`` uses ``t − T // n``, which is not the next
  trailing timestep when n does not divide T (n = 7: the last step lands on t = 0, not ᾱ = 1).
  The DDIM scheduler is therefore built over the n-step sub-schedule ᾱ[timesteps] (n training
  steps, n inference steps, previous of index i is i − 1, then ᾱ = 1): the same DDIM update,
  exact for every n.
- A static clamp of Ĥ_0 (``clip_sample``): DPM-Solver++ offers only dynamic thresholding
  (which rescales), so Ĥ_0 is clamped before the step, for both kinds. For DDIM this equals
  diffusers' ``clip_sample=True, use_clipped_model_output=True`` (ε̂ re-derived from the clamped
  Ĥ_0).
"""

from __future__ import annotations

import dataclasses
import warnings
from typing import Literal

import torch
from diffusers import DDIMScheduler, DPMSolverMultistepScheduler

from s2hgrasp.diffusion.schedule import NoiseSchedule

__all__ = ["Sampler", "SamplerKind", "StepOutput", "make_sampler", "trailing_timesteps"]

SamplerKind = Literal["ddim", "dpmsolver++"]
SAMPLER_KINDS: tuple[str, ...] = ("ddim", "dpmsolver++")


@dataclasses.dataclass
class StepOutput:
    """prev_sample: (B, D) H_{t'}; pred_original_sample: (B, D) the (clamped) Ĥ_0 used."""

    prev_sample: torch.Tensor
    pred_original_sample: torch.Tensor


def trailing_timesteps(num_train_timesteps: int, num_inference_steps: int) -> torch.Tensor:
    """(n,) long, descending, "trailing" spacing: round(T − i·T/n) − 1, first T − 1.

    T = 1000, n = 10: 999, 899, …, 99 (diffusers' formula for ``timestep_spacing="trailing"``).
    """
    T, n = num_train_timesteps, num_inference_steps
    if not 1 <= n <= T:
        raise ValueError(f"num_inference_steps must be in [1, {T}], got {n}")
    return torch.round(torch.arange(T, 0, -T / n, dtype=torch.float64)).long() - 1


def _betas_from_alphas_cumprod(alphas_cumprod: torch.Tensor) -> torch.Tensor:
    """β_t = 1 − ᾱ_t / ᾱ_{t−1} (ᾱ_{−1} = 1): (T,) float64."""
    prev = torch.cat([alphas_cumprod.new_ones(1), alphas_cumprod[:-1]])
    return 1 - alphas_cumprod / prev


class Sampler:
    """One sampling run's solver; build it with ``make_sampler``.

    Attributes: ``kind``; ``schedule``; ``clip_sample`` (clamp of Ĥ_0 or None);
    ``timesteps``: (n,) long, descending, set by ``set_timesteps``.
    """

    def __init__(
        self, *, kind: SamplerKind, schedule: NoiseSchedule, clip_sample: float | None
    ) -> None:
        if kind not in SAMPLER_KINDS:
            raise ValueError(f"unknown sampler kind {kind!r} (use one of {SAMPLER_KINDS})")
        if clip_sample is not None and not clip_sample > 0:
            raise ValueError(f"clip_sample must be > 0 or None, got {clip_sample}")
        self.kind = kind
        self.schedule = schedule
        self.clip_sample = clip_sample
        self.timesteps = torch.empty(0, dtype=torch.long)
        self._index: dict[int, int] = {}
        self._next = 0  # dpmsolver++: index of the step expected next
        self._scheduler: DDIMScheduler | DPMSolverMultistepScheduler | None = None

    @property
    def num_train_timesteps(self) -> int:
        return self.schedule.num_train_timesteps

    def set_timesteps(self, num_inference_steps: int) -> torch.Tensor:
        """Pick ``num_inference_steps`` timesteps ("trailing") and reset the solver's state.

        Returns (and stores in ``self.timesteps``) (n,) long, descending, first T − 1.
        """
        ts = trailing_timesteps(self.num_train_timesteps, num_inference_steps)
        ac = self.schedule.alphas_cumprod.to(torch.float64).cpu()
        if self.kind == "ddim":
            sub = ac[ts.flip(0)]  # ascending "training" index i ↔ timestep ts[n − 1 − i]
            sch = DDIMScheduler(
                num_train_timesteps=len(ts),
                trained_betas=_betas_from_alphas_cumprod(sub).numpy(),
                prediction_type="sample",
                timestep_spacing="trailing",
                set_alpha_to_one=True,
                clip_sample=False,
                thresholding=False,
                steps_offset=0,
            )
            sch.alphas_cumprod = sub
            sch.set_timesteps(len(ts))
            expected = torch.arange(len(ts) - 1, -1, -1)
        else:
            sch = DPMSolverMultistepScheduler(
                num_train_timesteps=self.num_train_timesteps,
                trained_betas=_betas_from_alphas_cumprod(ac).numpy(),
                prediction_type="sample",
                algorithm_type="dpmsolver++",
                solver_order=2,
                lower_order_final=True,
                final_sigmas_type="zero",
                thresholding=False,
                timestep_spacing="trailing",
                steps_offset=0,
            )
            sch.alphas_cumprod = ac
            sch.alpha_t = ac.sqrt()
            sch.sigma_t = (1 - ac).sqrt()
            sch.lambda_t = sch.alpha_t.log() - sch.sigma_t.log()
            sch.sigmas = ((1 - ac) / ac).sqrt()
            with warnings.catch_warnings():  # diffusers' np.array(tensor) under NumPy 2
                warnings.simplefilter("ignore", DeprecationWarning)
                sch.set_timesteps(len(ts))
            expected = ts
        if sch.timesteps.tolist() != expected.tolist():  # a diffusers change would show here
            raise RuntimeError(f"diffusers' timesteps {sch.timesteps.tolist()} != {expected}")
        self._scheduler = sch
        self.timesteps = ts
        self._index = {int(t): i for i, t in enumerate(ts.tolist())}
        self._next = 0
        return ts

    def previous_timestep(self, timestep: int) -> int:
        """The timestep after ``timestep`` in the inference schedule; −1 after the last one."""
        i = self._position(timestep)
        return int(self.timesteps[i + 1]) if i + 1 < len(self.timesteps) else -1

    def _position(self, timestep: int) -> int:
        i = self._index.get(int(timestep))
        if i is None:
            raise ValueError(
                f"timestep {int(timestep)} is not in the inference schedule; call set_timesteps"
            )
        return i

    def step(
        self,
        model_output: torch.Tensor,
        timestep: int,
        sample: torch.Tensor,
        eta: float = 0.0,
        generator: torch.Generator | None = None,
        variance_noise: torch.Tensor | None = None,
    ) -> StepOutput:
        """One update from ``timestep`` to the next timestep of the schedule.

        model_output: (B, D) Ĥ_0, the (possibly guided) x0 prediction at ``timestep``.
        timestep: int in ``self.timesteps`` (dpmsolver++: in order, each once).
        sample: (B, D) H_t.
        eta: η ≥ 0, DDIM's stochasticity (0: deterministic); dpmsolver++ needs 0.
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
        i = self._position(timestep)
        x0 = model_output
        if self.clip_sample is not None:
            x0 = x0.clamp(-self.clip_sample, self.clip_sample)
        if self.kind == "ddim":
            out = self._scheduler.step(
                x0,
                len(self.timesteps) - 1 - i,
                sample,
                eta=eta,
                generator=generator,
                variance_noise=variance_noise if eta > 0 else None,
            )
            return StepOutput(prev_sample=out.prev_sample, pred_original_sample=x0)
        if eta != 0:
            raise ValueError(f"dpmsolver++ is deterministic: eta must be 0, got {eta}")
        if i != self._next:
            raise ValueError(
                f"dpmsolver++ keeps a history: expected timestep {int(self.timesteps[self._next])}"
                f" next, got {int(timestep)} (call set_timesteps to start a new run)"
                if self._next < len(self.timesteps)
                else "dpmsolver++ run finished; call set_timesteps to start a new run"
            )
        prev = self._scheduler.step(x0, int(timestep), sample).prev_sample
        self._next += 1
        return StepOutput(prev_sample=prev, pred_original_sample=x0)

    def add_noise(
        self, x0: torch.Tensor, noise: torch.Tensor, timesteps: torch.Tensor
    ) -> torch.Tensor:
        """The forward process, ``H_t = sqrt(ᾱ_t) x0 + sqrt(1 − ᾱ_t) ε`` (see schedule.py)."""
        return self.schedule.add_noise(x0, noise, timesteps)


def make_sampler(
    kind: SamplerKind, schedule: NoiseSchedule, *, clip_sample: float | None = None
) -> Sampler:
    """A fresh sampler of ``kind`` ("ddim" or "dpmsolver++") over ``schedule``.

    clip_sample: if set, Ĥ_0 is clamped to ±clip_sample before each step (normalized units).
    Call ``set_timesteps(n)`` before stepping; a dpmsolver++ sampler serves one run at a time.
    """
    return Sampler(kind=kind, schedule=schedule, clip_sample=clip_sample)
