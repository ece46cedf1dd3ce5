"""Shared fixture: an isolated on-disk cache for the metric tests."""

from __future__ import annotations

import os

import pytest


@pytest.fixture(scope="session", autouse=True)
def isolated_cache(tmp_path_factory):
    """V-HACD results go to a temporary cache, not the user's ~/.cache."""
    saved = os.environ.get("S2HGRASP_CACHE")
    root = tmp_path_factory.mktemp("s2hgrasp_cache")
    os.environ["S2HGRASP_CACHE"] = str(root)
    yield root
    if saved is None:
        os.environ.pop("S2HGRASP_CACHE", None)
    else:
        os.environ["S2HGRASP_CACHE"] = saved
