"""Grasp-quality metrics: penetration, simulation displacement, contact, diversity.

The protocol (docs/interfaces.md; the paper's GraspTTA-style evaluation plus exact
variants). ``score_grasp`` / ``score_grasps`` run it; ``summarize`` makes table numbers.
``s2hgrasp.metrics.perception`` (imported on its own, it needs torch) scores Global Perception:
GSP completion (Chamfer distance, F-score) and GCP classification (accuracy, macro-F1).
"""

from s2hgrasp.metrics.diversity import CloudDiversity, Diversity, cloud_diversity, diversity
from s2hgrasp.metrics.scorer import (
    METRIC_NAMES,
    GraspMetrics,
    Scorer,
    check_metres,
    load_watertight_mesh,
    score_grasp,
    score_grasps,
    summarize,
)

__all__ = [
    "METRIC_NAMES",
    "CloudDiversity",
    "Diversity",
    "GraspMetrics",
    "Scorer",
    "check_metres",
    "cloud_diversity",
    "diversity",
    "load_watertight_mesh",
    "score_grasp",
    "score_grasps",
    "summarize",
]
