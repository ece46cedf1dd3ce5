"""Paired differences of two methods on the same scenes: percentile-bootstrap intervals of the
mean difference, resampling scenes and resampling whole objects (the scenes of one object, its
views or cameras, are not independent draws, so the object interval is the one to read when
objects repeat). Used by ``scripts/compare_methods.py`` and ``scripts/compare_scores.py``."""

from __future__ import annotations

import numpy as np

__all__ = ["paired_intervals"]


def paired_intervals(
    diff: np.ndarray,
    groups: np.ndarray,
    *,
    samples: int,
    rng: np.random.Generator,
    num_groups: int | None = None,
) -> tuple[tuple[float, float], tuple[float, float]]:
    """95 % intervals of mean(diff): ((lo, hi) over scenes, (lo, hi) over objects).

    diff: (n,) float paired differences A − B, one per scene.
    groups: (n,) int object index of each scene, in 0..num_groups − 1 (default: max + 1); an
        object with no scene counts as an empty draw, as when a metric is missing for it.
    The scene draws come first, then the object draws, from ``rng``.
    """
    diff = np.asarray(diff, dtype=np.float64)
    groups = np.asarray(groups, dtype=np.int64)
    if diff.ndim != 1 or groups.shape != diff.shape or len(diff) == 0:
        raise ValueError(
            f"diff and groups must be (n,) with n > 0, got {diff.shape}, {groups.shape}"
        )
    k = int(groups.max()) + 1 if num_groups is None else int(num_groups)
    n = len(diff)
    scene_means = diff[rng.integers(0, n, (samples, n))].mean(axis=1)
    sums = np.bincount(groups, weights=diff, minlength=k)
    counts = np.bincount(groups, minlength=k).astype(float)
    pick = rng.integers(0, k, (samples, k))
    object_means = sums[pick].sum(axis=1) / np.maximum(counts[pick].sum(axis=1), 1.0)
    lo_s, hi_s = np.percentile(scene_means, [2.5, 97.5])
    lo_o, hi_o = np.percentile(object_means, [2.5, 97.5])
    return (float(lo_s), float(hi_s)), (float(lo_o), float(hi_o))
