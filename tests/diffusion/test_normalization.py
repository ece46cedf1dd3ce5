"""Normalization of the 61-vector: exact round trip, documented bounds, ranges."""

import math

import pytest
import torch

from s2hgrasp.diffusion.normalization import HandNormalizer, default_bounds


def test_round_trip_is_exact_to_rounding():
    norm = HandNormalizer()
    g = torch.Generator().manual_seed(0)
    H = torch.randn(64, 61, generator=g, dtype=torch.float64)
    torch.testing.assert_close(norm.denormalize(norm.normalize(H)), H, rtol=0, atol=1e-14)
    Hn = torch.randn(8, 5, 61, generator=g)  # any leading shape, float32
    torch.testing.assert_close(norm.normalize(norm.denormalize(Hn)), Hn, rtol=0, atol=1e-6)


def test_documented_bounds_map_to_unit_box():
    low, high = default_bounds(transl_bound=0.25)
    norm = HandNormalizer(low, high)
    torch.testing.assert_close(norm.normalize(high[None]), torch.ones(1, 61, dtype=torch.float64))
    torch.testing.assert_close(norm.normalize(low[None]), -torch.ones(1, 61, dtype=torch.float64))
    assert high[:10].tolist() == [3.0] * 10  # beta: three prior standard deviations
    assert high[55:58].tolist() == [math.pi] * 3  # axis-angle components
    assert high[58:].tolist() == [0.25] * 3  # metres, re-centred frame
    # index MCP (joint 1): twist / spread 0.6 rad, bend 2.0 rad
    assert high[10:13].tolist() == [0.6, 0.6, 2.0]
    H0 = torch.zeros(1, 61)
    assert norm.normalize(H0).abs().max() == 0  # symmetric boxes: the flat hand at the origin is 0


def test_bad_bounds_raise():
    low, high = default_bounds()
    with pytest.raises(ValueError, match="high > low"):
        HandNormalizer(high, low)
    with pytest.raises(ValueError, match="both"):
        HandNormalizer(low, None)
    with pytest.raises(ValueError, match="61"):
        HandNormalizer().normalize(torch.zeros(2, 60))
