"""Initial hand placements for grasp synthesis: approach directions, palm toward the surface.

In the spirit of DexGraspNet's initialization (hands placed on an inflated convex hull, palm
facing inward, jittered): each candidate draws an approach direction d on the unit sphere
(above the table when one is given), finds the object's support point p* = argmax_p p·d on
its surface sample, and puts the palm centre at p* + gap·d with the palm normal along −d and
a random roll about d. Each candidate is either a *power* start (all fingers curled, palm and
all phalanges asked to touch) or a *precision* start (thumb, index and middle tips opposed),
so the synthesized grasps differ in kind, not only in placement.

Prior poses are written as (twist, spread, bend) per joint in the anatomical frames of
``s2hgrasp.hand.limits``, which come from the hand's own rest joints, so the same code serves
the open hand and MANO.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from s2hgrasp.hand.limits import JointLimits

# MANO joint order: 0 wrist, index 1-3, middle 4-6, pinky 7-9, ring 10-12, thumb 13-15;
# tips (joints 16-20): thumb, index, middle, ring, pinky.
FINGER_CHAINS = {
    "index": (1, 2, 3, 17),
    "middle": (4, 5, 6, 18),
    "pinky": (7, 8, 9, 20),
    "ring": (10, 11, 12, 19),
    "thumb": (13, 14, 15, 16),
}


# Prior poses as (twist, spread, bend) per joint in the joint-limit frames of
# ``s2hgrasp.hand.limits`` (radians; positive bend curls toward the palm). Order of the
# 15 joints: index 1-3, middle 1-3, pinky 1-3, ring 1-3, thumb 1-3 (CMC, MCP, IP).
def _components(table: dict[str, tuple[tuple[float, float, float], ...]]) -> torch.Tensor:
    order = ("index", "middle", "pinky", "ring", "thumb")
    return torch.tensor([list(c) for f in order for c in table[f]], dtype=torch.float32)


POWER_COMPONENTS = _components(
    {
        "index": ((0.0, 0.05, 0.8), (0.0, 0.0, 0.9), (0.0, 0.0, 0.5)),
        "middle": ((0.0, 0.0, 0.85), (0.0, 0.0, 0.9), (0.0, 0.0, 0.5)),
        "ring": ((0.0, -0.05, 0.9), (0.0, 0.0, 0.9), (0.0, 0.0, 0.5)),
        "pinky": ((0.0, -0.1, 0.95), (0.0, 0.0, 0.9), (0.0, 0.0, 0.5)),
        "thumb": ((0.3, 0.2, 0.5), (0.0, 0.0, 0.3), (0.0, 0.0, 0.4)),
    }
)
PRECISION_COMPONENTS = _components(
    {
        "index": ((0.0, 0.0, 0.6), (0.0, 0.0, 0.6), (0.0, 0.0, 0.3)),
        "middle": ((0.0, 0.0, 0.6), (0.0, 0.0, 0.6), (0.0, 0.0, 0.3)),
        "ring": ((0.0, 0.0, 0.4), (0.0, 0.0, 0.5), (0.0, 0.0, 0.3)),
        "pinky": ((0.0, 0.0, 0.4), (0.0, 0.0, 0.5), (0.0, 0.0, 0.3)),
        "thumb": ((0.5, 0.3, 0.7), (0.0, 0.0, 0.3), (0.0, 0.0, 0.3)),
    }
)
# Standard deviation of the start noise per component (twist, spread, bend).
NOISE_SCALE = torch.tensor([0.2, 0.4, 1.0])

# Wanted contact zones (weights) per grasp type.
_POWER_ZONES = {
    "palm": 1.0,
    "thumb_3": 2.0,
    "thumb_2": 0.5,
    **{
        f"{f}_{i}": w for f in ("index", "middle", "ring", "pinky") for i, w in ((2, 0.5), (3, 1.0))
    },
}
_PRECISION_ZONES = {"thumb_3": 2.0, "index_3": 1.0, "middle_3": 1.0}


@dataclass
class HandFrame:
    """Palm frame of a hand at rest with identity global orientation (hand frame, metres).

    palm_normal: (3,) unit, out of the palm; finger_dir: (3,) unit, wrist → middle knuckle
    (made perpendicular to the normal); palm_centre: (3,) mean of the palm contact zone
    """

    palm_normal: torch.Tensor
    finger_dir: torch.Tensor
    palm_centre: torch.Tensor


def hand_frame(*, joints: torch.Tensor, palm_centre: torch.Tensor) -> HandFrame:
    """The palm frame from rest joints (21, 3) and a point (3,) on the palm."""
    wrist = joints[0]
    normal = torch.nn.functional.normalize(
        torch.linalg.cross(joints[1] - wrist, joints[7] - wrist), dim=0
    )
    finger = joints[4] - wrist
    finger = torch.nn.functional.normalize(finger - (finger @ normal) * normal, dim=0)
    return HandFrame(palm_normal=normal, finger_dir=finger, palm_centre=palm_centre)


def zone_weights(*, precision: bool, zone_names: tuple[str, ...]) -> torch.Tensor:
    """(Z,) contact weight of each zone in ``zone_names`` for the grasp type."""
    table = _PRECISION_ZONES if precision else _POWER_ZONES
    return torch.tensor([table.get(name, 0.0) for name in zone_names])


@dataclass
class InitialGrasps:
    """Starting values of one batch of B candidates (object frame).

    betas: (B, 10); hand_pose: (B, 45); rotation: (B, 3, 3) global rotation about the wrist;
    transl: (B, 3) smplx translation; prior_pose: (B, 45); precision: (B,) bool;
    zone_weight: (B, Z); approach: (B, 3) unit approach direction (object → hand)
    """

    betas: torch.Tensor
    hand_pose: torch.Tensor
    rotation: torch.Tensor
    transl: torch.Tensor
    prior_pose: torch.Tensor
    precision: torch.Tensor
    zone_weight: torch.Tensor
    approach: torch.Tensor


def sample_directions(
    *, n: int, generator: torch.Generator, min_up: float | None = None
) -> torch.Tensor:
    """(n, 3) unit vectors, uniform on the sphere, or on the cap z ≥ min_up when given."""
    u = torch.rand(n, generator=generator, dtype=torch.float64)
    phi = torch.rand(n, generator=generator, dtype=torch.float64) * 2 * torch.pi
    lo = -1.0 if min_up is None else float(min_up)
    z = lo + (1.0 - lo) * u
    r = (1 - z * z).clamp(min=0).sqrt()
    return torch.stack([r * phi.cos(), r * phi.sin(), z], dim=-1).float()


def _basis(d: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Two unit vectors orthogonal to each row of d (B, 3)."""
    ref = torch.where(
        (d[:, 2:3].abs() < 0.9), torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([[1.0, 0.0, 0.0]])
    )
    e1 = torch.nn.functional.normalize(torch.linalg.cross(d, ref), dim=-1)
    e2 = torch.linalg.cross(d, e1)
    return e1, e2


def initial_grasps(
    *,
    batch_size: int,
    frame: HandFrame,
    limits: JointLimits,
    wrist: torch.Tensor,
    surface_points: torch.Tensor,
    generator: torch.Generator,
    zone_names: tuple[str, ...],
    precision_fraction: float = 0.4,
    gap_range: tuple[float, float] = (0.01, 0.03),
    beta_range: float = 1.0,
    pose_noise: float = 0.15,
    table_min_up: float | None = None,
) -> InitialGrasps:
    """Place ``batch_size`` hands around an object (object frame).

    frame: the hand's rest geometry (:func:`hand_frame`); wrist: (3,) rest wrist joint J0
    surface_points: (P, 3) object surface sample
    table_min_up: with a table, the smallest z of an approach direction (0 = from the side)
    """
    B = batch_size
    g = generator
    d = sample_directions(n=B, generator=g, min_up=table_min_up)  # (B, 3)
    support = surface_points[(d @ surface_points.T).argmax(dim=1)]  # (B, 3)
    gap = gap_range[0] + (gap_range[1] - gap_range[0]) * torch.rand(B, 1, generator=g)
    target = support + gap * d

    # Rotation: hand palm normal -> -d, finger direction -> a random roll u ⟂ d.
    roll = torch.rand(B, 1, generator=g) * 2 * torch.pi
    e1, e2 = _basis(d)
    u = roll.cos() * e1 + roll.sin() * e2
    world = torch.stack([-d, u, torch.linalg.cross(-d, u)], dim=-1)  # (B, 3, 3) columns
    n, f = frame.palm_normal, frame.finger_dir
    local = torch.stack([n, f, torch.linalg.cross(n, f)], dim=-1)  # (3, 3) columns
    rotation = world @ local.T

    precision = torch.rand(B, generator=g) < precision_fraction
    prior_c = torch.stack([POWER_COMPONENTS, PRECISION_COMPONENTS])[precision.long()]  # (B, 15, 3)
    noise = pose_noise * NOISE_SCALE * torch.randn(B, 15, 3, generator=g)
    with torch.no_grad():
        prior = limits.from_components(prior_c.to(limits.frames)).cpu()
        hand_pose = limits.clamp(limits.from_components((prior_c + noise).to(limits.frames))).cpu()
    betas = (torch.rand(B, 10, generator=g) * 2 - 1) * beta_range

    # smplx: x_world = R (x_hand − J0) + J0 + T; put the palm centre on the target.
    transl = target - wrist - (rotation @ (frame.palm_centre - wrist)[:, None])[..., 0]
    weights = torch.stack(
        [
            zone_weights(precision=False, zone_names=zone_names),
            zone_weights(precision=True, zone_names=zone_names),
        ]
    )[precision.long()]
    return InitialGrasps(
        betas=betas,
        hand_pose=hand_pose,
        rotation=rotation,
        transl=transl,
        prior_pose=prior,
        precision=precision,
        zone_weight=weights,
        approach=d,
    )
