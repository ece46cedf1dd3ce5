"""Grasp-quality metrics: penetration, simulation displacement, contact, diversity.

The protocol is DESIGN.md "Metrics" (the paper's GraspTTA-style evaluation plus exact
variants). ``score_grasp`` / ``score_grasps`` run it; ``summarize`` makes table numbers.
"""

from s2hgrasp.metrics.diversity import Diversity, diversity
from s2hgrasp.metrics.scorer import (
    METRIC_NAMES,
    GraspMetrics,
    Scorer,
    load_watertight_mesh,
    score_grasp,
    score_grasps,
    summarize,
)

__all__ = [
    "METRIC_NAMES",
    "Diversity",
    "GraspMetrics",
    "Scorer",
    "diversity",
    "load_watertight_mesh",
    "score_grasp",
    "score_grasps",
    "summarize",
]
