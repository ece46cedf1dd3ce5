"""Small analytic shapes for the metric tests (metres)."""

from __future__ import annotations

import numpy as np
import trimesh


def box(extents, centre=(0.0, 0.0, 0.0)) -> trimesh.Trimesh:
    mesh = trimesh.creation.box(extents=extents)
    mesh.apply_translation(np.asarray(centre, dtype=float))
    return mesh


def sphere(radius, centre=(0.0, 0.0, 0.0), subdivisions=4) -> trimesh.Trimesh:
    mesh = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    mesh.apply_translation(np.asarray(centre, dtype=float))
    return mesh
