"""Ground-truth grasp synthesis by optimization, filtering and annotation import.

``GraspSynthesizer`` optimizes batches of hands on an object (``synthesize.py``, energy terms
in ``energy.py``, starts in ``init.py``); every candidate is scored with ``s2hgrasp.metrics``
and kept only if it passes ``FilterConfig`` (``filter.py``). ``run_synthesis`` /
``run_import`` (``pipeline.py``) write one grasp file per object (``io.py``), resumably and
by shards; ``importer.py`` reads OakInk-style MANO annotations; ``report.py`` prints the target
table and ``sheet.py`` draws a contact sheet.

The names below are loaded on first use: importing one submodule (say ``energy``, which the
sampler's guidance uses) does not pull in the synthesizer, pybullet or open3d.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

_HOME = {
    "FilterConfig": "filter",
    "passes_filter": "filter",
    "rejection_reason": "filter",
    "GraspSet": "io",
    "grasp_path": "io",
    "iter_grasp_files": "io",
    "load_grasps": "io",
    "save_grasps": "io",
    "RunSummary": "pipeline",
    "run_import": "pipeline",
    "run_synthesis": "pipeline",
    "EnergyWeights": "synthesize",
    "GraspScorer": "synthesize",
    "GraspSynthesizer": "synthesize",
    "ObjectResult": "synthesize",
    "OptimResult": "synthesize",
    "SynthConfig": "synthesize",
}

__all__ = sorted(_HOME)


def __getattr__(name: str) -> Any:
    module = _HOME.get(name)
    if module is not None:
        return getattr(importlib.import_module(f"{__name__}.{module}"), name)
    if importlib.util.find_spec(f"{__name__}.{name}") is not None:  # a submodule, as before
        return importlib.import_module(f"{__name__}.{name}")
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
