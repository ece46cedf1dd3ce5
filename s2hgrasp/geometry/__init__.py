"""Shared geometry: mesh queries (signed distance, inside tests), nearest neighbours.

``MeshQuery`` is loaded on first use, so that importing ``s2hgrasp.geometry.knn`` (used on every
sampling path) does not pay for open3d.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from s2hgrasp.geometry.mesh_query import MeshQuery

__all__ = ["MeshQuery"]


def __getattr__(name: str) -> Any:
    if name == "MeshQuery":
        from s2hgrasp.geometry.mesh_query import MeshQuery

        return MeshQuery
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
