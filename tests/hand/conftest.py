"""Fixtures for the hand tests: synthetic MANO-format models (see hand_fixtures.py)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
import torch
from hand_fixtures import make_synthetic_mano, write_chumpy_pickle

from s2hgrasp.hand import HandLayer, load_hand


@pytest.fixture(scope="session")
def synthetic_mano() -> dict[str, np.ndarray]:
    return make_synthetic_mano(seed=0)


@pytest.fixture(scope="session")
def synthetic_npz(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("hand") / "synthetic_hand.npz"
    data = make_synthetic_mano(seed=0)
    data.pop("hands_components")
    np.savez(path, **data)
    return path


@pytest.fixture(scope="session")
def synthetic_hand(synthetic_npz: Path) -> HandLayer:
    """The synthetic hand in float64, for tight comparisons."""
    return load_hand(synthetic_npz, dtype=torch.float64)


@pytest.fixture
def chumpy_pickle_writer() -> Callable[..., None]:
    return write_chumpy_pickle
