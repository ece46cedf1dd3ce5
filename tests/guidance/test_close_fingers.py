"""Finger closing after refinement: each digit curls until it presses a given depth into the
energy's object, checked against a flat object face whose depth is known in closed form."""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.guidance import EnergyWeights, ObjectSurface
from s2hgrasp.guidance.guided import GuidanceProblem, _digit_of_vertex, close_fingers
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.limits import palm_normal
from s2hgrasp.hand.params import HAND_DIM, HAND_POSE


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


def _rest(hand):
    out = hand.forward_vector(torch.zeros(1, HAND_DIM))
    return out.vertices[0], out.joints[0]


def _face_problem(
    hand, *, offset: float, active=(True,), sunk: bool = False
) -> tuple[GuidanceProblem, torch.Tensor]:
    """An object whose face is the plane n·x = c, ``offset`` metres beyond the farthest rest
    vertex along the palm normal n (the object on the palm side, outward normal −n); with
    ``sunk``, ``offset`` metres before the nearest one (every vertex inside)."""
    verts, joints = _rest(hand)
    n = torch.as_tensor(palm_normal(joints[:16].numpy()), dtype=torch.float32)
    heights = verts @ n
    c = float(heights.min()) - offset if sunk else float(heights.max()) + offset
    # A dense patch of the plane around the hand (2 mm spacing, 24 cm square).
    u = torch.nn.functional.normalize(torch.linalg.cross(n, torch.tensor([0.0, 0.0, 1.0])), dim=0)
    w = torch.linalg.cross(n, u)
    g = torch.arange(-0.12, 0.12, 0.002)
    a, b = torch.meshgrid(g, g, indexing="ij")
    centre = verts.mean(0)
    centre = centre + (c - centre @ n) * n
    pts = centre + a.reshape(-1, 1) * u + b.reshape(-1, 1) * w
    B = len(active)
    surface = ObjectSurface(
        points=pts[None].repeat(B, 1, 1), normals=(-n).expand(B, pts.shape[0], 3).clone()
    )
    problem = GuidanceProblem(
        surface=surface,
        plane=torch.tensor([[0.0, 0.0, 1.0, 1.0]]).repeat(B, 1),  # a table far below
        active=torch.tensor(active),
        hand=hand,
        weights=EnergyWeights(max_depth=0.05),
        vertex_ids=None,
    )
    return problem, torch.cat([n, torch.tensor([-c])])


def _digit_depths(hand, H, face):
    """(B, K, 5) deepest depth beyond the face of each digit's vertices (closed form)."""
    B, K, _ = H.shape
    v = hand.forward_vector(H.reshape(B * K, HAND_DIM)).vertices.view(B, K, -1, 3)
    depth = torch.relu(v @ face[:3] + face[3])  # beyond the plane n·x = c
    digit = _digit_of_vertex(hand)
    return torch.stack([depth[..., digit == d].amax(-1) for d in range(5)], dim=-1)


def test_fingers_close_until_they_press_the_requested_depth(hand):
    problem, face = _face_problem(hand, offset=0.01)
    H = torch.zeros(1, 1, HAND_DIM)
    press = 0.003
    out = close_fingers(H, problem=problem, press=press, max_bend=1.2, steps=48)
    depths = _digit_depths(hand, out, face)[0, 0]
    fingers = depths[:4]  # index, middle, pinky, ring curl toward the palm side
    assert torch.all(fingers > 0), depths
    assert torch.allclose(fingers, torch.full_like(fingers, press), atol=7e-4), depths
    assert torch.equal(out[..., : HAND_POSE.start], H[..., : HAND_POSE.start])  # β kept
    assert torch.equal(out[..., HAND_POSE.stop :], H[..., HAND_POSE.stop :])  # wrist kept
    assert bool(hand.joint_limits.contains(out[0, :, HAND_POSE]).all())


def test_fingers_that_reach_nothing_or_are_deep_enough_keep_their_pose(hand):
    far, _ = _face_problem(hand, offset=0.2)  # out of reach of any curl
    H = torch.zeros(1, 2, HAND_DIM)
    assert torch.equal(close_fingers(H, problem=far, press=0.002, max_bend=1.0), H)
    sunk, _ = _face_problem(hand, offset=0.005, sunk=True)  # every vertex 5 mm past the face
    assert torch.equal(close_fingers(H, problem=sunk, press=0.002, max_bend=1.0), H)


def test_inactive_scenes_are_untouched(hand):
    problem, face = _face_problem(hand, offset=0.01, active=(False, True))
    H = torch.zeros(2, 1, HAND_DIM)
    out = close_fingers(H, problem=problem, press=0.002, max_bend=1.2)
    assert torch.equal(out[0], H[0])
    assert not torch.equal(out[1], H[1])


def test_close_fingers_rejects_bad_settings(hand):
    problem, _ = _face_problem(hand, offset=0.01)
    H = torch.zeros(1, 1, HAND_DIM)
    with pytest.raises(ValueError, match="close_fingers"):
        close_fingers(H, problem=problem, press=-0.001, max_bend=1.0)
    with pytest.raises(ValueError, match="close_fingers"):
        close_fingers(H, problem=problem, press=0.001, max_bend=0.0)


@pytest.mark.parametrize(
    "changes", [{"close_press": -0.001}, {"close_press": 0.02}, {"close_max_bend": 0.0}]
)
def test_the_config_rejects_closing_settings_out_of_range(changes):
    from s2hgrasp.guidance.config import GuidanceConfig

    with pytest.raises(ValueError, match="close_"):
        GuidanceConfig(**changes).validate()
    GuidanceConfig(close_press=None).validate()  # off is fine
