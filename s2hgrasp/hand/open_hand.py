"""The open, license-free procedural right hand: its design, asset file and demo poses.

The asset ``s2hgrasp/hand/assets/open_hand_right.npz`` is stored in the MANO file layout, so
that one loader and one skinning path serve both the official MANO model and this hand
(``s2hgrasp.hand.load_hand("open")``; docs/design.md, "The 61-vector of a grasp"). It is built
offline, deterministically, by ``tools/build_open_hand.py`` (signed distance field, marching
cubes, skinning weights, shape basis, joint regressor, build checks; described there). This
module holds what the package itself uses: the asset type (:class:`OpenHandAsset`), the
designed skeleton (:func:`default_digits`, :func:`flexion_axes`), a reference skinning with
``smplx.lbs`` (:func:`skin`) and the demo poses of the renders (:func:`demo_pose`).

Rest frame (β = 0, θ = 0): metres; the wrist joint J0 at the origin; fingers along +x; the
palm normal (out of the palm) is −y; the thumb lies on the −z side (a right hand). θ = 0 is the
flat hand, fingers straight and slightly spread. Rest joint rotations are identity, so the
axis-angle of every joint acts in world-aligned axes, exactly as in MANO.

Joints, in MANO order: 0 wrist, 1–3 index (MCP, PIP, DIP), 4–6 middle, 7–9 pinky, 10–12 ring,
13–15 thumb (CMC, MCP, IP); ``kintree_table`` stores MANO's parents (the root as 4294967295).
The 21 keypoints are these 16 joints followed by the tip vertices ``tip_vertex_ids`` in the
order thumb, index, middle, ring, pinky (one vertex at the far end of each digit).

Sign of a bend: a digit curls toward the palm for a POSITIVE angle about the axis
``u × n`` (u: the bone's rest direction, n = −y the palm normal). For the four fingers, whose
bones point along ≈ +x, that axis is ≈ −z, i.e. a NEGATIVE z component of the axis-angle
curls a finger (θ_z < 0 flexes, θ_z > 0 hyper-extends); spreading (ab/adduction) is about ±y.
For the thumb, ``flexion_axes()`` gives the same u × n construction per thumb bone.

Skinning (``weights``, (V, 16)): every vertex is weighted on one digit chain and the palm only,
so bending one digit moves no vertex of another. Shape (``shapedirs``, (V, 3, 10)): every
component is a linear displacement field, v(β) = v_template + shapedirs · β, and
``J_regressor`` (non-negative ring weights per joint, rows summing to 1) follows it. Components,
per unit of β (so β ∈ [−3, 3] spans a plausible adult range):

 0 ``scale``            uniform scale about the wrist, +5 % per unit
 1 ``palm_width``       lateral (z) stretch of the palm, +4 %; fingers move apart, not thicker
 2 ``palm_length``      stretch of the palm along x, +4.5 %; digits ride on it
 3 ``finger_length``    index…pinky phalanges longer, +5 % (thumb unchanged)
 4 ``finger_thickness`` radial scale of all digits' phalanges about their axes, +4 %
 5 ``thumb_length``     thumb phalanges +5 %, thumb metacarpal +2.5 %
 6 ``thumb_spread``     thumb rotated about the palm normal at its CMC, away from the index
                        (abduction), +0.045 rad (linearised, so ±3 stays near-rigid)
 7 ``index_ring_ratio`` index longer (+3 %) and ring shorter (−3 %): the 2D:4D ratio
 8 ``pinky_length``     pinky phalanges +5 %
 9 ``palm_thickness``   palm stretched along the palm normal (y), +6 %

``posedirs`` is all zeros: this hand has no pose-corrective blend shapes (plain LBS).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from s2hgrasp.io import atomic_path

ASSET_PATH = Path(__file__).resolve().parent / "assets" / "open_hand_right.npz"

NUM_JOINTS = 16
NUM_BETAS = 10
NUM_POSE_BASIS = 135  # 15 joints x 9 rotation-matrix entries, MANO's posedirs width
MANO_ROOT_PARENT = 4294967295  # how MANO's pickle stores the root's parent (-1 as uint32)
PARENTS = (-1, 0, 1, 2, 0, 4, 5, 0, 7, 8, 0, 10, 11, 0, 13, 14)
JOINT_NAMES = (
    "wrist",
    "index_mcp",
    "index_pip",
    "index_dip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "pinky_mcp",
    "pinky_pip",
    "pinky_dip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
)
TIP_ORDER = ("thumb", "index", "middle", "ring", "pinky")
PALM_NORMAL = np.array([0.0, -1.0, 0.0])

SHAPE_COMPONENTS = (
    ("scale", "uniform scale about the wrist, +5% per unit"),
    ("palm_width", "lateral stretch of the palm, +4% per unit; fingers move apart"),
    ("palm_length", "palm stretch along the fingers' direction, +4.5% per unit"),
    ("finger_length", "index to pinky phalanges longer, +5% per unit (thumb unchanged)"),
    ("finger_thickness", "radial scale of all digits about their bone axes, +4% per unit"),
    ("thumb_length", "thumb phalanges +5% and thumb metacarpal +2.5% per unit"),
    ("thumb_spread", "thumb abducted about the palm normal at its CMC, +0.045 rad per unit"),
    ("index_ring_ratio", "index longer (+3%) and ring shorter (-3%) per unit"),
    ("pinky_length", "pinky phalanges +5% per unit"),
    ("palm_thickness", "palm stretched along the palm normal, +6% per unit"),
)


# ----------------------------------------------------------------------------- design


@dataclass(frozen=True)
class Digit:
    """One digit's designed skeleton at β = 0.

    points: (5, 3) metres — chain base in the palm, then the three joints, then the tip end.
    radii: (4,) metres — round-cone radii at the three joints and at the tip.
    joint_ids: the three MANO joint indices of this digit, proximal first.
    blend: (3,) metres — half-width of the weight ramp across each joint.
    flatten: dorsal-palmar radius / lateral radius of the phalanx cross-section.
    """

    name: str
    points: np.ndarray
    radii: np.ndarray
    joint_ids: tuple[int, int, int]
    blend: np.ndarray
    flatten: float


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


def _finger(
    *,
    name: str,
    mcp: tuple[float, float, float],
    angle_deg: float,
    lengths: tuple[float, float, float],
    radii: tuple[float, float, float, float],
    joint_ids: tuple[int, int, int],
) -> Digit:
    a = np.deg2rad(angle_deg)
    u = np.array([np.cos(a), 0.0, np.sin(a)])
    mcp_arr = np.array(mcp)
    pip = mcp_arr + lengths[0] * u
    dip = pip + lengths[1] * u
    tip = dip + lengths[2] * u
    base = np.array([0.004, 0.0, 0.55 * mcp[2]])
    return Digit(
        name=name,
        points=np.stack([base, mcp_arr, pip, dip, tip]),
        radii=np.array(radii),
        joint_ids=joint_ids,
        blend=np.array([0.009, 0.0055, 0.0045]),
        flatten=0.88,
    )


def _thumb() -> Digit:
    cmc = np.array([0.020, -0.006, -0.022])
    mcp = cmc + 0.046 * _unit(np.array([0.72, -0.22, -0.66]))
    ip = mcp + 0.032 * _unit(np.array([0.86, -0.12, -0.50]))
    tip = ip + 0.027 * _unit(np.array([0.92, -0.06, -0.39]))
    base = np.array([0.002, -0.002, -0.010])
    return Digit(
        name="thumb",
        points=np.stack([base, cmc, mcp, ip, tip]),
        radii=np.array([0.0125, 0.0108, 0.0097, 0.0087]),
        joint_ids=(13, 14, 15),
        blend=np.array([0.012, 0.007, 0.005]),
        flatten=1.0,
    )


def default_digits() -> tuple[Digit, ...]:
    """The five digits in tip order: thumb, index, middle, ring, pinky."""
    y = 0.002  # finger axes run slightly dorsal of the palm's mid-plane (knuckles)
    return (
        _thumb(),
        _finger(
            name="index",
            mcp=(0.087, y, -0.0300),
            angle_deg=-9.0,
            lengths=(0.040, 0.024, 0.021),
            radii=(0.0099, 0.0089, 0.0080, 0.0072),
            joint_ids=(1, 2, 3),
        ),
        _finger(
            name="middle",
            mcp=(0.090, y, -0.0100),
            angle_deg=-2.0,
            lengths=(0.045, 0.028, 0.022),
            radii=(0.0101, 0.0091, 0.0082, 0.0074),
            joint_ids=(4, 5, 6),
        ),
        _finger(
            name="ring",
            mcp=(0.086, y, 0.0100),
            angle_deg=5.0,
            lengths=(0.041, 0.026, 0.021),
            radii=(0.0096, 0.0087, 0.0078, 0.0070),
            joint_ids=(10, 11, 12),
        ),
        _finger(
            name="pinky",
            mcp=(0.079, y, 0.0290),
            angle_deg=13.0,
            lengths=(0.032, 0.019, 0.019),
            radii=(0.0087, 0.0078, 0.0070, 0.0064),
            joint_ids=(7, 8, 9),
        ),
    )


def designed_joints(digits: tuple[Digit, ...] | None = None) -> np.ndarray:
    """Designed rest joint centres J (16, 3), metres, MANO order; J0 is the origin."""
    digits = default_digits() if digits is None else digits
    joints = np.zeros((NUM_JOINTS, 3))
    for d in digits:
        for k, j in enumerate(d.joint_ids):
            joints[j] = d.points[1 + k]
    return joints


def digit_of_joint() -> np.ndarray:
    """(16,) int: which digit (tip order index) each joint moves; -1 for the wrist."""
    out = np.full(NUM_JOINTS, -1)
    for c, d in enumerate(default_digits()):
        out[list(d.joint_ids)] = c
    return out


def flexion_axes(digits: tuple[Digit, ...] | None = None) -> np.ndarray:
    """(16, 3) unit axes u × n (n = palm normal): a positive angle about one curls the bone."""
    digits = default_digits() if digits is None else digits
    axes = np.zeros((NUM_JOINTS, 3))
    for d in digits:
        for k, j in enumerate(d.joint_ids):
            axes[j] = _unit(np.cross(_unit(d.points[2 + k] - d.points[1 + k]), PALM_NORMAL))
    return axes


# ----------------------------------------------------------------------------- asset


@dataclass(frozen=True)
class OpenHandAsset:
    """The open hand in MANO's file layout (shapes as in ``MANO_RIGHT.pkl``), plus extras.

    v_template (V, 3) float64 metres; shapedirs (V, 3, 10); posedirs (V, 3, 135), all zero;
    J_regressor (16, V) dense, rows sum to 1; weights (V, 16), rows sum to 1; kintree_table
    (2, 16) int64 (row 0 parents, root stored as 4294967295; row 1 joint ids); f (F, 3) int64,
    closed and outward-oriented; tip_vertex_ids (5,) int64 (thumb, index, middle, ring,
    pinky); shape_component_names / shape_component_descriptions (10,) str; hand_name "open".
    """

    v_template: np.ndarray
    shapedirs: np.ndarray
    posedirs: np.ndarray
    J_regressor: np.ndarray
    weights: np.ndarray
    kintree_table: np.ndarray
    f: np.ndarray
    tip_vertex_ids: np.ndarray
    shape_component_names: np.ndarray
    shape_component_descriptions: np.ndarray
    hand_name: np.ndarray

    def arrays(self) -> dict[str, np.ndarray]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def load(cls, path: str | Path = ASSET_PATH) -> OpenHandAsset:
        with np.load(path, allow_pickle=False) as data:
            missing = {f.name for f in dataclasses.fields(cls)} - set(data.files)
            if missing:
                raise ValueError(f"{path}: not an open-hand asset, missing {sorted(missing)}")
            return cls(**{f.name: data[f.name] for f in dataclasses.fields(cls)})

    def save(self, path: str | Path) -> Path:
        """Write the arrays as a compressed .npz, atomically (deterministic bytes)."""
        path = Path(path)
        with atomic_path(path) as tmp:
            np.savez_compressed(tmp, **self.arrays())
        return path


# ----------------------------------------------------------------- reference skinning, demo poses


@dataclass(frozen=True)
class SkinnedHand:
    """vertices (B, V, 3), keypoints (B, 21, 3): 16 joints then 5 tips, metres; and the
    blended LBS rotation (B, V, 3, 3) that each vertex's neighbourhood underwent."""

    vertices: np.ndarray
    keypoints: np.ndarray
    vertex_rotations: np.ndarray


def skin(
    *,
    asset: OpenHandAsset,
    betas: np.ndarray,
    hand_pose: np.ndarray,
    global_orient: np.ndarray | None = None,
    transl: np.ndarray | None = None,
) -> SkinnedHand:
    """Reference MANO-format skinning with ``smplx.lbs.lbs`` (float64).

    betas: (B, 10); hand_pose: (B, 45) axis-angle, MANO joint order; global_orient: (B, 3);
    transl: (B, 3). The package's hand layer is ``s2hgrasp.hand``; this is what the build
    checks and the demo poses use, independent of it.
    """
    import torch
    from smplx.lbs import batch_rigid_transform, batch_rodrigues, lbs

    betas = np.atleast_2d(np.asarray(betas, dtype=np.float64))
    hand_pose = np.atleast_2d(np.asarray(hand_pose, dtype=np.float64))
    bsz = len(hand_pose)
    go = np.zeros((bsz, 3)) if global_orient is None else np.atleast_2d(global_orient)
    tr = np.zeros((bsz, 3)) if transl is None else np.atleast_2d(transl)
    if betas.shape != (bsz, NUM_BETAS) or hand_pose.shape != (bsz, 45):
        raise ValueError(f"skin: betas {betas.shape} / hand_pose {hand_pose.shape} do not match")
    t = torch.as_tensor
    args = dict(
        v_template=t(asset.v_template),
        shapedirs=t(asset.shapedirs),
        posedirs=t(asset.posedirs.reshape(-1, NUM_POSE_BASIS).T.copy()),
        J_regressor=t(asset.J_regressor),
        parents=t(np.array(PARENTS)),
        lbs_weights=t(asset.weights),
    )
    full_pose = t(np.concatenate([go, hand_pose], axis=1))
    v, j = lbs(betas=t(betas), pose=full_pose, **args)
    rest_joints = torch.einsum(
        "jv,bvi->bji",
        args["J_regressor"],
        args["v_template"] + torch.einsum("vik,bk->bvi", args["shapedirs"], t(betas)),
    )
    rots = batch_rodrigues(full_pose.reshape(-1, 3)).reshape(bsz, NUM_JOINTS, 3, 3)
    _, rel = batch_rigid_transform(rots, rest_joints, args["parents"])
    vrot = torch.einsum("vj,bjik->bvik", args["lbs_weights"], rel[:, :, :3, :3])
    v = v.numpy() + tr[:, None]
    keypoints = np.concatenate([j.numpy() + tr[:, None], v[:, asset.tip_vertex_ids]], axis=1)
    return SkinnedHand(vertices=v, keypoints=keypoints, vertex_rotations=vrot.numpy())


def _curl_pose(angles_deg: dict[int, float]) -> np.ndarray:
    """(45,) hand_pose bending the given joints (id → degrees) about their flexion axes."""
    axes = flexion_axes()
    pose = np.zeros((NUM_JOINTS, 3))
    for j, a in angles_deg.items():
        pose[j] = np.deg2rad(a) * axes[j]
    return pose[1:].reshape(-1)


def _solve_thumb(
    *, asset: OpenHandAsset, pose: np.ndarray, target: np.ndarray, steps: int = 400
) -> np.ndarray:
    """Adjust the thumb's 9 pose values so its tip reaches ``target`` (3,); returns (45,).

    Only the rest joints and the thumb-tip vertex are posed per step (forward kinematics and
    one vertex of LBS), which keeps this to a fraction of a second.
    """
    import torch
    from smplx.lbs import batch_rigid_transform, batch_rodrigues

    t = torch.as_tensor
    joints = t(asset.J_regressor @ asset.v_template)[None]  # (1, 16, 3), β = 0
    parents = t(np.array(PARENTS))
    tip_id = int(asset.tip_vertex_ids[0])
    tip_rest = t(np.append(asset.v_template[tip_id], 1.0))
    tip_w = t(asset.weights[tip_id])
    fixed = t(pose[:36].copy())
    goal = t(target)
    thumb = torch.zeros(9, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.Adam([thumb], lr=0.05)
    for _ in range(steps):
        full = torch.cat([torch.zeros(3, dtype=torch.float64), fixed, thumb]).view(-1, 3)
        rots = batch_rodrigues(full)[None]  # (1, 16, 3, 3)
        _, rel = batch_rigid_transform(rots, joints, parents)  # (1, 16, 4, 4)
        tip = torch.einsum("j,jab,b->a", tip_w, rel[0], tip_rest)[:3]
        loss = ((tip - goal) ** 2).sum() + 1e-6 * (thumb**2).sum()
        opt.zero_grad()
        loss.backward()
        opt.step()
    out = pose.copy()
    out[36:] = thumb.detach().numpy()
    return out


def demo_pose(*, asset: OpenHandAsset, name: str) -> np.ndarray:
    """A (45,) hand_pose for the open hand: "flat", "fist" or "pinch" (thumb tip on index tip)."""
    if name == "flat":
        return np.zeros(45)
    if name == "fist":
        bends = {}
        for mcp in (1, 4, 7, 10):
            bends.update({mcp: 80.0, mcp + 1: 95.0, mcp + 2: 55.0})
        pose = _curl_pose(bends)
        kp = skin(asset=asset, betas=np.zeros(NUM_BETAS), hand_pose=pose).keypoints[0]
        # the thumb lies across the middle phalanges of index and middle, on their palmar face
        target = 0.25 * (kp[2] + kp[3] + kp[5] + kp[6]) + np.array([0.0, -0.017, 0.0])
        return _solve_thumb(asset=asset, pose=pose, target=target)
    if name == "pinch":
        pose = _curl_pose({1: 50.0, 2: 50.0, 3: 25.0, 4: 20.0, 5: 25.0, 7: 12.0, 10: 15.0})
        kp = skin(asset=asset, betas=np.zeros(NUM_BETAS), hand_pose=pose).keypoints[0]
        return _solve_thumb(asset=asset, pose=pose, target=kp[17])
    raise ValueError(f"demo_pose: unknown pose {name!r}; expected flat, fist or pinch")
