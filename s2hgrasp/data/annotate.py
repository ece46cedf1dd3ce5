"""Choosing each scene's grasp annotation (S2HGD, paper §4, "Data Processing").

The paper tests all grasps of an object in each resting pose, discards any that contact the
table, removes scenes left without a grasp, and of the remaining grasps keeps "the one closest
to the object". Our definitions:

- A grasp is moved from the object frame into the scene by the resting pose (a rigid motion
  of the hand, so the hand's object-frame vertices move rigidly with it).
- It *touches the table* when any hand vertex lies less than ``table_clearance`` above the
  table plane z = 0 (or below it). The default 5 mm equals the metric protocol's contact
  distance (docs/design.md, contact ratio), so "touching" means the same thing everywhere.
- *Closeness* is the mean unsigned distance from the hand's contact vertices (the palmar sides
  of the phalanges and the palm, ``hand.contact_vertex_ids``) to the object surface. Gaps and
  penetrations both count as distance, so the grasp whose gripping surface hugs the object best
  wins. Closeness does not depend on the pose (object and hand move together); only the table
  test does. Ties go to the lower grasp index.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from s2hgrasp.geometry import MeshQuery

__all__ = ["GraspChoice", "choose_grasp", "grasp_closeness", "hand_vertices"]


@dataclasses.dataclass(frozen=True)
class GraspChoice:
    """The annotation chosen in one resting pose.

    index: index of the chosen grasp in the object's grasp file, or -1 when none is valid.
    table_gap: (K,) float64, lowest hand vertex height above the table, metres.
    touches_table: (K,) bool, table_gap < table_clearance.
    closeness: (K,) float64, mean contact-vertex distance to the object surface, metres.
    """

    index: int
    table_gap: np.ndarray
    touches_table: np.ndarray
    closeness: np.ndarray

    @property
    def valid(self) -> bool:
        return self.index >= 0


def hand_vertices(*, hand: torch.nn.Module, params: np.ndarray, batch: int = 256) -> np.ndarray:
    """Vertices of hands given by parameter vectors.

    params: (K, 61) float, [β | θ | R | T] in one frame. Returns (K, V, 3) float64 in that frame.
    """
    params = np.array(params, dtype=np.float32).reshape(-1, 61)  # a writable copy for torch
    out = []
    with torch.no_grad():
        for start in range(0, len(params), batch):
            chunk = torch.from_numpy(params[start : start + batch])
            out.append(hand.forward_vector(chunk).vertices.double().numpy())
    if not out:
        return np.zeros((0, 0, 3))
    return np.concatenate(out)


def grasp_closeness(
    *, vertices: np.ndarray, contact_ids: np.ndarray, query: MeshQuery
) -> np.ndarray:
    """Mean unsigned distance of each hand's contact vertices to the object surface.

    vertices: (K, V, 3) float, hand vertices in the object's frame (the query's frame).
    contact_ids: (k,) int, the vertex ids that make the gripping surface.
    Returns (K,) float64 metres.
    """
    contact_ids = np.asarray(contact_ids, dtype=np.int64)
    if len(vertices) == 0:
        return np.zeros(0)
    if contact_ids.size == 0:
        raise ValueError("grasp_closeness needs at least one contact vertex id")
    pts = np.asarray(vertices, dtype=np.float64)[:, contact_ids]  # (K, k, 3)
    dist = query.distance(pts.reshape(-1, 3)).reshape(pts.shape[:2])
    return dist.mean(axis=1)


def choose_grasp(
    *,
    vertices: np.ndarray,
    closeness: np.ndarray,
    rotation: np.ndarray,
    translation: np.ndarray,
    table_clearance: float,
) -> GraspChoice:
    """Discard grasps that touch the table in this pose; keep the closest of the rest.

    vertices: (K, V, 3) float, hand vertices in the object frame.
    closeness: (K,) float, from ``grasp_closeness`` (smaller is closer).
    rotation: (3, 3), translation: (3,): the resting pose, object → world (table top z = 0).
    """
    vertices = np.asarray(vertices, dtype=np.float64)
    closeness = np.asarray(closeness, dtype=np.float64)
    if len(vertices) != len(closeness):
        raise ValueError(f"{len(vertices)} hands but {len(closeness)} closeness values")
    if len(vertices) == 0:
        empty = np.zeros(0)
        return GraspChoice(
            index=-1, table_gap=empty, touches_table=empty.astype(bool), closeness=empty
        )
    # Height of every vertex in the world: the z row of the pose applied to object-frame points.
    z = vertices @ np.asarray(rotation, dtype=np.float64)[2] + float(translation[2])  # (K, V)
    gap = z.min(axis=1)
    touches = gap < table_clearance
    candidates = np.flatnonzero(~touches)
    index = int(candidates[np.argmin(closeness[candidates])]) if len(candidates) else -1
    return GraspChoice(index=index, table_gap=gap, touches_table=touches, closeness=closeness)
