"""Test-time guidance: a differentiable grasp energy on the observed object points."""

from s2hgrasp.guidance.energy import (
    EnergyTerms,
    EnergyWeights,
    ObjectSurface,
    estimate_normals,
    grasp_energy,
    guidance_vertex_ids,
    joint_limit_energy,
    object_surface,
    penetration_energy,
    pull_vertex_ids,
    repulsion_energy,
    self_penetration_energy,
    sheet_offsets,
    signed_distance,
    surface_pull_energy,
    table_energy,
)

__all__ = [
    "EnergyTerms",
    "EnergyWeights",
    "ObjectSurface",
    "estimate_normals",
    "grasp_energy",
    "guidance_vertex_ids",
    "joint_limit_energy",
    "object_surface",
    "penetration_energy",
    "pull_vertex_ids",
    "repulsion_energy",
    "self_penetration_energy",
    "sheet_offsets",
    "signed_distance",
    "surface_pull_energy",
    "table_energy",
]
