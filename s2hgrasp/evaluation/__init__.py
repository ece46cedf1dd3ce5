"""Evaluation: score generated grasps against the full object meshes (the metric protocol of
docs/design.md, the paper's Tables 1–4) and write the reports.

- ``scenes``: test scenes (a built dataset's test split, or a folder of unseen meshes);
- ``records``: one record per scored grasp, the per-grasp CSV, shard files and their merge;
- ``run``: sampling and scoring of every method, the whole run behind ``scripts/eval.py``;
- ``report``: summaries, the Table-1 Markdown, per-category tables, target checks, renders;
- ``benchmark``: the small CPU benchmark behind ``scripts/run_benchmark.py``;
- ``denoiser``: a diffusion model's Ĥ_0 error per timestep (does it read its noisy input?);
- ``holding``: contact geometry of scored grasps against the true object (why they hold or
  not; ``scripts/diagnose_holding.py``).

The modules are imported by name (``from s2hgrasp.evaluation.run import run_evaluation``);
they import each other in that order only: scenes and records depend on no other evaluation
module, report on records, run on all three.
"""
