"""Shared geometry: mesh queries (signed distance, inside tests), nearest neighbours."""
