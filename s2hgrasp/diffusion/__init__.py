"""Diffusion over the 61 hand parameters: normalization, noise schedules, DDIM sampling."""

from s2hgrasp.diffusion.ddim import DDIMSampler, DDIMStepOutput
from s2hgrasp.diffusion.normalization import HandNormalizer, default_bounds
from s2hgrasp.diffusion.schedule import NoiseSchedule, make_schedule

__all__ = [
    "DDIMSampler",
    "DDIMStepOutput",
    "HandNormalizer",
    "NoiseSchedule",
    "default_bounds",
    "make_schedule",
]
