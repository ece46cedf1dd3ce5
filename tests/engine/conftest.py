"""Fixtures for the engine tests: the tiny task (see tiny_task.py) and a scratch run folder."""

import pytest
from tiny_task import TinyDataset


@pytest.fixture(scope="session")
def tiny_train_set() -> TinyDataset:
    return TinyDataset(40, seed=0)


@pytest.fixture(scope="session")
def tiny_val_set() -> TinyDataset:
    return TinyDataset(12, seed=1)
