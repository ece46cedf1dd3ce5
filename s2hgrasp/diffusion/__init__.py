"""Diffusion over the 61 hand parameters: normalization, noise schedules, DDIM / DPM-Solver++."""

from s2hgrasp.diffusion.normalization import HandNormalizer, default_bounds
from s2hgrasp.diffusion.schedule import NoiseSchedule, make_schedule
from s2hgrasp.diffusion.solvers import Sampler, StepOutput, make_sampler

__all__ = [
    "HandNormalizer",
    "NoiseSchedule",
    "Sampler",
    "StepOutput",
    "default_bounds",
    "make_sampler",
    "make_schedule",
]
