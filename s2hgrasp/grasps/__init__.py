"""Ground-truth grasp synthesis by optimization, filtering and annotation import.

``GraspSynthesizer`` optimizes batches of hands on an object (``synthesize.py``, energy terms
in ``energy.py``, starts in ``init.py``); every candidate is scored with ``s2hgrasp.metrics``
and kept only if it passes ``FilterConfig`` (``filter.py``). ``run_synthesis`` /
``run_import`` (``pipeline.py``) write one grasp file per object (``io.py``), resumably and
by shards; ``importer.py`` reads OakInk-style MANO annotations; ``report.py`` prints the target
table and ``sheet.py`` draws a contact sheet.
"""

from s2hgrasp.grasps.filter import FilterConfig, passes_filter, rejection_reason
from s2hgrasp.grasps.io import GraspSet, grasp_path, iter_grasp_files, load_grasps, save_grasps
from s2hgrasp.grasps.pipeline import RunSummary, parse_shard, run_import, run_synthesis
from s2hgrasp.grasps.synthesize import (
    EnergyWeights,
    GraspScorer,
    GraspSynthesizer,
    ObjectResult,
    OptimResult,
    SynthConfig,
)

__all__ = [
    "EnergyWeights",
    "FilterConfig",
    "GraspScorer",
    "GraspSet",
    "GraspSynthesizer",
    "ObjectResult",
    "OptimResult",
    "RunSummary",
    "SynthConfig",
    "grasp_path",
    "iter_grasp_files",
    "load_grasps",
    "parse_shard",
    "passes_filter",
    "rejection_reason",
    "run_import",
    "run_synthesis",
    "save_grasps",
]
