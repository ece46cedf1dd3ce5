"""Contact zones of a hand model: palmar vertices of each phalanx and of the palm.

Computed from the model itself (so it serves MANO and the open hand alike), in the rest pose
at β = 0. The zones play the role of the hand-contact prior used by grasp synthesis and
contact metrics (GraspTTA / ContactDB-style palmar contact regions):

- ``<finger>_<k>`` (thumb_1 … pinky_3): vertices whose dominant skinning weight is the bone
  driven by that joint and whose outward rest normal faces the palm side,
  dot(normal, palm normal) > ``palmar_threshold``;
- ``palm``: vertices dominated by the wrist bone, facing the palm side, whose projection on
  the palm plane lies inside the convex hull of the wrist, the four finger MCPs and the
  thumb CMC.

Palm normal of a right hand: normalize(cross(index_mcp - wrist, pinky_mcp - wrist)).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import Delaunay

from s2hgrasp.hand.limits import palm_normal
from s2hgrasp.hand.params import INDEX_MCP, JOINT_NAMES, MIDDLE_MCP, PINKY_MCP, RING_MCP, THUMB_CMC

ZONE_NAMES: tuple[str, ...] = ("palm",) + JOINT_NAMES[1:]
_PALM_HULL_JOINTS = (0, INDEX_MCP, MIDDLE_MCP, RING_MCP, PINKY_MCP, THUMB_CMC)


def vertex_normals(*, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Area-weighted outward unit vertex normals.

    vertices: (V, 3); faces: (F, 3) consistently oriented, closed. If the mesh encloses a
    negative signed volume (inward-facing faces), the normals are flipped to point outward.
    Returns (V, 3); vertices in no face get a zero normal.
    """
    tri = vertices[faces]  # (F, 3, 3)
    face_n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])  # (F, 3), |n| = 2 area
    signed_volume = np.einsum("fi,fi->", tri[:, 0], face_n) / 6.0
    normals = np.zeros_like(vertices)
    for k in range(3):
        np.add.at(normals, faces[:, k], face_n)
    norm = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, norm, out=np.zeros_like(normals), where=norm > 0)
    return -normals if signed_volume < 0 else normals


def contact_zones(
    *,
    vertices: np.ndarray,
    faces: np.ndarray,
    weights: np.ndarray,
    rest_joints: np.ndarray,
    palmar_threshold: float = 0.3,
) -> dict[str, np.ndarray]:
    """Palmar contact zones of a hand in its rest pose.

    vertices: (V, 3) rest vertices (β = 0, θ = 0); faces: (F, 3) closed faces;
    weights: (V, 16) skinning weights; rest_joints: (16, 3) MANO order.
    Returns name -> sorted (k,) int64 vertex ids for "palm" and "thumb_1" … "pinky_3"
    (ordered as ZONE_NAMES); a zone may be empty for a coarse model.
    """
    n = palm_normal(rest_joints)
    normals = vertex_normals(vertices=vertices, faces=faces)
    palmar = normals @ n > palmar_threshold
    dominant = np.argmax(weights, axis=1)
    zones: dict[str, np.ndarray] = {}

    # Palm plane coordinates: two axes orthogonal to n.
    u = rest_joints[MIDDLE_MCP] - rest_joints[0]
    u = u - np.dot(u, n) * n
    u /= np.linalg.norm(u)
    w = np.cross(n, u)
    plane = np.stack([u, w], axis=1)  # (3, 2)
    hull_pts = (rest_joints[list(_PALM_HULL_JOINTS)] - rest_joints[0]) @ plane
    inside = Delaunay(hull_pts).find_simplex((vertices - rest_joints[0]) @ plane) >= 0
    zones["palm"] = np.flatnonzero((dominant == 0) & palmar & inside).astype(np.int64)
    for j, name in enumerate(JOINT_NAMES[1:], start=1):
        zones[name] = np.flatnonzero((dominant == j) & palmar).astype(np.int64)
    return {name: zones[name] for name in ZONE_NAMES}


FINGERTIP_ZONES: tuple[str, ...] = ("thumb_3", "index_3", "middle_3", "ring_3", "pinky_3")
"""The distal-phalanx zones, in the order of the five fingertip keypoints."""


def zone_labels(
    *, zones: dict[str, np.ndarray], num_vertices: int, label_of_zone: dict[str, int]
) -> np.ndarray:
    """(V,) int64: ``label_of_zone[name]`` for the vertices of each named contact zone, −1 for
    the vertices of no named zone. zones: name -> (k,) vertex ids (``HandLayer.contact_zones``;
    tensors or arrays); a later zone's label wins where zones share vertices."""
    labels = np.full(int(num_vertices), -1, dtype=np.int64)
    for name, label in label_of_zone.items():
        ids = zones[name]
        labels[np.asarray(ids.cpu() if hasattr(ids, "cpu") else ids)] = label
    return labels


def fingertip_labels(*, zones: dict[str, np.ndarray], num_vertices: int) -> np.ndarray:
    """(V,) int64: finger 0..4 (thumb, index, middle, ring, pinky) for the vertices of each
    distal-phalanx contact zone, −1 elsewhere — the ``vertex_finger`` labels that make
    ``s2hgrasp.metrics`` count fingertips in contact.

    zones: name -> (k,) vertex ids (``HandLayer.contact_zones``; tensors or arrays).
    """
    return zone_labels(
        zones=zones,
        num_vertices=num_vertices,
        label_of_zone={name: i for i, name in enumerate(FINGERTIP_ZONES)},
    )
