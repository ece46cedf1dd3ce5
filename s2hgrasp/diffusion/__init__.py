"""Diffusion over the 61 hand parameters: normalization, noise schedules, DDIM sampling."""
