"""Shared geometry: mesh queries (signed distance, inside tests), nearest neighbours."""

from s2hgrasp.geometry.mesh_query import MeshQuery

__all__ = ["MeshQuery"]
