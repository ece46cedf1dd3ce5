"""Synthetic MANO-format hand models for the hand tests (no licensed or shipped asset needed).

The synthetic hand is a flat "paddle" tube (open at the wrist, capped at the finger end) laid
out in the open hand's rest frame: wrist at the origin, fingers along +x, palm normal -y,
thumb on the -z side. Its 16 joints follow MANO's tree and order; weights, regressor and
bases are random but plausible (smooth weights around bone segments, a local regressor).
"""

from __future__ import annotations

import contextlib
import pickle
import sys
import types
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import scipy.sparse
import torch
import trimesh
from scipy.spatial.transform import Rotation

from s2hgrasp.hand import HandLayer
from s2hgrasp.hand.limits import palm_normal
from s2hgrasp.hand.params import JOINT_NAMES, TIP_NAMES
from s2hgrasp.hand.zones import ZONE_NAMES, vertex_normals

PARENTS = np.array([-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14])
# Rest joint targets (metres): wrist; index, middle, pinky, ring, thumb (3 joints each).
_FINGERS = {  # finger -> (x of joints 1..3 and tip, z)
    "index": ((0.095, 0.128, 0.152, 0.176), -0.024),
    "middle": ((0.100, 0.135, 0.160, 0.186), -0.006),
    "pinky": ((0.086, 0.110, 0.128, 0.146), 0.032),
    "ring": ((0.095, 0.127, 0.151, 0.173), 0.014),
    "thumb": ((0.022, 0.048, 0.068, 0.088), -0.036),
}
_MANO_FINGER_ORDER = ("index", "middle", "pinky", "ring", "thumb")
TIP_ORDER = ("thumb", "index", "middle", "ring", "pinky")


def _joint_targets() -> tuple[np.ndarray, np.ndarray]:
    joints = [np.zeros(3)]
    for finger in _MANO_FINGER_ORDER:
        xs, z = _FINGERS[finger]
        joints += [np.array([x, 0.0, z]) for x in xs[:3]]
    tips = np.array([[_FINGERS[f][0][3], 0.0, _FINGERS[f][1]] for f in TIP_ORDER])
    return np.array(joints), tips


def paddle_tube(
    *, n_rings: int = 22, n_around: int = 20, length: float = 0.19
) -> tuple[np.ndarray, np.ndarray]:
    """An elliptic tube along +x, open at x = 0, capped at x = length; outward faces."""
    xs = np.linspace(0.0, length, n_rings)
    phi = np.linspace(0.0, 2 * np.pi, n_around, endpoint=False)
    ring = np.stack([0.012 * np.cos(phi), 0.047 * np.sin(phi)], axis=1)  # (y, z)
    verts = [np.array([x, y, z]) for x in xs for y, z in ring]
    verts.append(np.array([length + 0.006, 0.0, 0.0]))  # tip cap centre
    verts.append(np.array([-0.006, 0.0, 0.0]))  # wrist cap centre (removed below)
    verts = np.array(verts)
    tip_c, wrist_c = len(verts) - 2, len(verts) - 1
    faces = []
    for k in range(n_rings - 1):
        for i in range(n_around):
            a, b = k * n_around + i, k * n_around + (i + 1) % n_around
            c, d = a + n_around, b + n_around
            faces += [(a, b, d), (a, d, c)]
    last = (n_rings - 1) * n_around
    for i in range(n_around):
        faces.append((tip_c, last + i, last + (i + 1) % n_around))
        faces.append((wrist_c, (i + 1) % n_around, i))
    faces = np.array(faces)
    closed = trimesh.Trimesh(verts, faces, process=False)
    if closed.volume < 0:
        faces = faces[:, ::-1]
        closed = trimesh.Trimesh(verts, faces, process=False)
    assert closed.is_watertight and closed.is_winding_consistent and closed.volume > 0
    keep = ~np.any(faces == wrist_c, axis=1)
    return verts[:wrist_c], faces[keep]


def _segment_distance_xz(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    p, a, b = points[:, [0, 2]], a[[0, 2]], b[[0, 2]]
    ab = b - a
    t = np.clip((p - a) @ ab / max(ab @ ab, 1e-12), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def make_synthetic_mano(
    *, seed: int = 0, zero_posedirs: bool = False, pad_to: int | None = None
) -> dict[str, np.ndarray]:
    """MANO-layout dict of plain numpy arrays (the keys and dtypes of MANO_RIGHT.pkl).

    pad_to: append unreferenced vertices (weights on the wrist) up to this many, e.g. 778
    to look like MANO's vertex count.
    """
    rng = np.random.default_rng(seed)
    verts, faces = paddle_tube()
    targets, tips = _joint_targets()
    V = len(verts)
    # Skinning weights: Gaussian falloff around each joint's bone segment (in the x-z plane).
    ends = np.zeros((16, 3))
    ends[0] = targets[4]  # wrist bone toward the middle MCP
    for j in range(1, 16):
        children = np.flatnonzero(PARENTS == j)
        if len(children):
            ends[j] = targets[children[0]]
        else:
            finger = _MANO_FINGER_ORDER[(j - 1) // 3]
            ends[j] = tips[TIP_ORDER.index(finger)]
    dist = np.stack([_segment_distance_xz(verts, targets[j], ends[j]) for j in range(16)], axis=1)
    weights = np.exp(-((dist / 0.009) ** 2)) + 1e-4 * rng.random((V, 16))
    weights /= weights.sum(axis=1, keepdims=True)
    # Regressor: random convex weights over the 6 vertices nearest each joint target (x-z).
    J_regressor = np.zeros((16, V))
    for j in range(16):
        d = np.linalg.norm(verts[:, [0, 2]] - targets[j, [0, 2]], axis=1)
        near = np.argsort(d)[:6]
        w = 0.5 + rng.random(6)
        J_regressor[j, near] = w / w.sum()
    tip_ids = np.array([np.argmin(np.linalg.norm(verts - t, axis=1)) for t in tips])
    # A fingertip vertex moves with its distal phalanx only.
    for finger, vid in zip(TIP_ORDER, tip_ids, strict=True):
        weights[vid] = 0.0
        weights[vid, 3 * _MANO_FINGER_ORDER.index(finger) + 3] = 1.0
    shapedirs = 0.003 * rng.standard_normal((V, 3, 10))
    posedirs = np.zeros((V, 3, 135)) if zero_posedirs else 0.002 * rng.standard_normal((V, 3, 135))
    if pad_to is not None:
        extra = pad_to - V
        verts = np.concatenate([verts, 0.01 * rng.standard_normal((extra, 3))])
        pad_w = np.zeros((extra, 16))
        pad_w[:, 0] = 1.0
        weights = np.concatenate([weights, pad_w])
        J_regressor = np.concatenate([J_regressor, np.zeros((16, extra))], axis=1)
        shapedirs = np.concatenate([shapedirs, np.zeros((extra, 3, 10))])
        posedirs = np.concatenate([posedirs, np.zeros((extra, 3, 135))])
    kintree = np.stack([PARENTS, np.arange(16)]).astype(np.int64)
    kintree[0, 0] = 4294967295
    return {
        "v_template": verts,
        "shapedirs": shapedirs,
        "posedirs": posedirs,
        "J_regressor": J_regressor,
        "weights": weights,
        "kintree_table": kintree.astype(np.uint32),
        "f": faces.astype(np.uint32),
        "tip_vertex_ids": tip_ids.astype(np.int64),
        "hands_mean": 0.1 * rng.standard_normal(45),
        "hands_components": rng.standard_normal((45, 45)),
    }


class _FakeCh:
    """Mimics chumpy.ch.Ch: a plain object that pickles its __dict__, the array in "x"."""

    def __init__(self, x: np.ndarray) -> None:
        self.x = np.asarray(x, dtype=np.float64)
        self._dirty_vars = set()
        self._itr = None
        self._depends_on_deps = {}


class _FakeAdd:
    """Mimics a chumpy expression (chumpy.ch_ops.add): its state has operands, no "x"."""

    def __init__(self, a: _FakeCh, b: _FakeCh) -> None:
        self.a, self.b = a, b
        self._dirty_vars = set()


@contextlib.contextmanager
def fake_chumpy() -> Iterator[tuple[type, type]]:
    """Put fake chumpy modules in sys.modules while pickling; remove them afterwards.

    Yields (Ch, add) classes whose pickles reference chumpy.ch.Ch and chumpy.ch_ops.add.
    """
    _FakeCh.__module__, _FakeCh.__qualname__ = "chumpy.ch", "Ch"
    _FakeAdd.__module__, _FakeAdd.__qualname__ = "chumpy.ch_ops", "add"
    names = ("chumpy", "chumpy.ch", "chumpy.ch_ops")
    saved = {k: sys.modules.get(k) for k in names}
    modules = {k: types.ModuleType(k) for k in names}
    modules["chumpy.ch"].Ch = _FakeCh
    modules["chumpy.ch_ops"].add = _FakeAdd
    sys.modules.update(modules)
    try:
        yield _FakeCh, _FakeAdd
    finally:
        for k, v in saved.items():
            if v is None:
                sys.modules.pop(k, None)
            else:
                sys.modules[k] = v


def write_chumpy_pickle(
    path: Path, data: dict[str, np.ndarray], *, chumpy_keys: tuple[str, ...]
) -> None:
    """Pickle like the MANO release: chumpy Ch objects (of a fake chumpy), sparse J_regressor.

    The fake chumpy modules exist only while pickling, so the file references
    ``chumpy.ch.Ch`` but loading it must work without chumpy.
    """
    with fake_chumpy() as (Ch, _):
        obj = {}
        for key, value in data.items():
            if key == "J_regressor":
                obj[key] = scipy.sparse.csc_matrix(value)
            elif key in chumpy_keys:
                obj[key] = Ch(value)
            else:
                obj[key] = value
        obj["bs_style"] = "lbs"
        obj["bs_type"] = "lrotmin"
        with path.open("wb") as fh:
            pickle.dump(obj, fh, protocol=2)


def reference_lbs(
    data: dict[str, np.ndarray],
    *,
    betas: np.ndarray,
    hand_pose: np.ndarray,
    global_orient: np.ndarray,
    transl: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Slow, obvious MANO skinning for ONE hand: 4x4 chains and a per-vertex loop over joints."""
    parents = data["kintree_table"][0].astype(np.int64)
    v_shaped = data["v_template"] + data["shapedirs"][:, :, :10] @ betas  # (V, 3)
    J = data["J_regressor"] @ v_shaped  # (16, 3)
    pose = np.concatenate([global_orient, hand_pose]).reshape(16, 3)
    R = [Rotation.from_rotvec(pose[j]).as_matrix() for j in range(16)]
    pose_feature = np.concatenate([(R[j] - np.eye(3)).ravel() for j in range(1, 16)])
    v_posed = v_shaped + data["posedirs"] @ pose_feature
    G = [None] * 16
    for j in range(16):
        local = np.eye(4)
        local[:3, :3] = R[j]
        local[:3, 3] = J[j] if j == 0 else J[j] - J[parents[j]]
        G[j] = local if j == 0 else G[parents[j]] @ local
    verts = np.zeros_like(v_posed)
    for v in range(len(v_posed)):
        for j in range(16):
            w = data["weights"][v, j]
            verts[v] += w * (G[j][:3, :3] @ (v_posed[v] - J[j]) + G[j][:3, 3])
    joints = np.array([G[j][:3, 3] for j in range(16)])
    return verts + transl, joints + transl


def _zero_inputs(hand: HandLayer, B: int) -> dict[str, torch.Tensor]:
    z = dict(dtype=hand.dtype)
    return {
        "betas": torch.zeros(B, 10, **z),
        "global_orient": torch.zeros(B, 3, **z),
        "transl": torch.zeros(B, 3, **z),
    }


def _child_point(out, j: int, parents: list[int]) -> torch.Tensor:
    """(B, 3) posed child of joint j: its child joint, else its finger's tip keypoint."""
    children = [c for c, p in enumerate(parents) if p == j]
    if children:
        return out.joints[:, children[0]]
    return out.joints[:, 16 + TIP_NAMES.index(JOINT_NAMES[j].split("_")[0])]


def check_bend_geometry(hand: HandLayer) -> None:
    """+bend curls toward the palm, -bend away, twist keeps the child fixed (for every joint)."""
    limits = hand.joint_limits
    frames = limits.frames
    parents = hand.parents.tolist()
    n = torch.as_tensor(palm_normal(hand.joint_template.double().numpy()), dtype=hand.dtype)
    angle = 0.4
    rest = hand(hand_pose=torch.zeros(1, 45, dtype=hand.dtype), **_zero_inputs(hand, 1))
    for j in range(1, 16):
        poses = torch.zeros(3, 45, dtype=hand.dtype)
        poses[0, 3 * (j - 1) : 3 * j] = angle * frames[j - 1][:, 2]  # +bend
        poses[1, 3 * (j - 1) : 3 * j] = -angle * frames[j - 1][:, 2]  # -bend
        poses[2, 3 * (j - 1) : 3 * j] = angle * frames[j - 1][:, 0]  # twist
        out = hand(hand_pose=poses, **_zero_inputs(hand, 3))
        move = _child_point(out, j, parents) - _child_point(rest, j, parents)
        bone = (_child_point(rest, j, parents) - rest.joints[:, j]).norm()
        name = JOINT_NAMES[j]
        assert move[0] @ n > 0.2 * bone, f"{name}: +bend does not move toward the palm"
        assert move[1] @ n < -0.2 * bone, f"{name}: -bend does not move away from the palm"
        if j + 1 < 16 and parents[j + 1] == j:  # twist about the bone keeps the child joint
            assert move[2].norm() < 1e-6 * max(1.0, float(bone)), f"{name}: twist moves child"


def check_zones(hand: HandLayer) -> None:
    """Every zone: dominated by its bone, facing the palm side; union = contact_vertex_ids."""
    zones = hand.contact_zones
    assert tuple(zones) == ZONE_NAMES
    verts = hand.v_template.double().numpy()
    normals = vertex_normals(vertices=verts, faces=hand.faces.numpy())
    n = palm_normal(hand.joint_template.double().numpy())
    dominant = hand.weights.argmax(dim=1).numpy()
    for name, ids in zones.items():
        ids = ids.numpy()
        assert len(ids) > 0, f"zone {name} is empty"
        assert np.all(np.diff(ids) > 0)
        bone = 0 if name == "palm" else JOINT_NAMES.index(name)
        assert np.all(dominant[ids] == bone), name
        assert np.all(normals[ids] @ n > 0.3), name
    union = torch.unique(torch.cat(list(zones.values())))
    assert torch.equal(hand.contact_vertex_ids, union)
    # The back of the hand is never a contact zone.
    back = normals @ n < -0.3
    assert not np.any(back[hand.contact_vertex_ids.numpy()])
