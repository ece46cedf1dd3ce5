"""The diagnosis scripts' correlation: Pearson's r against exact cases, NaN where undefined."""

from __future__ import annotations

import math

import numpy as np
import pytest

from s2hgrasp.evaluation.report import correlation


def test_correlation_of_exact_lines_and_of_a_hand_computed_case():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    assert correlation(x, 2.0 * x + 1.0) == pytest.approx(1.0)
    assert correlation(x, -0.5 * x) == pytest.approx(-1.0)
    # x = (0, 1, 2), y = (0, 2, 1): centred (-1, 0, 1), (-1, 1, 0); r = 1 / (√2 √2) = 0.5.
    assert correlation(np.array([0.0, 1.0, 2.0]), np.array([0.0, 2.0, 1.0])) == pytest.approx(0.5)


def test_correlation_is_nan_when_undefined_and_rejects_mismatched_shapes():
    assert math.isnan(correlation(np.array([1.0, 1.0, 1.0]), np.array([0.0, 1.0, 2.0])))
    assert math.isnan(correlation(np.array([1.0]), np.array([2.0])))
    with pytest.raises(ValueError, match="one length"):
        correlation(np.zeros(3), np.zeros(4))
