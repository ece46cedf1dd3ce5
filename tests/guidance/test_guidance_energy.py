"""Tests of the test-time grasp energy on analytic shapes and the shipped open hand."""

from __future__ import annotations

import dataclasses
import math

import pytest
import torch

from s2hgrasp.guidance import (
    EnergyWeights,
    ObjectSurface,
    estimate_normals,
    grasp_energy,
    guidance_vertex_ids,
    joint_limit_energy,
    object_surface,
    penetration_energy,
    pull_vertex_ids,
    self_penetration_energy,
    sheet_offsets,
    signed_distance,
    surface_pull_energy,
    table_energy,
)
from s2hgrasp.hand import load_hand

torch.manual_seed(0)


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


def fibonacci_sphere(n: int, radius: float, centre=(0.0, 0.0, 0.0)) -> torch.Tensor:
    """(n, 3) nearly uniform points on a sphere."""
    i = torch.arange(n, dtype=torch.float64) + 0.5
    phi = torch.acos(1 - 2 * i / n)
    theta = math.pi * (1 + 5**0.5) * i
    d = torch.stack(
        [torch.cos(theta) * torch.sin(phi), torch.sin(theta) * torch.sin(phi), torch.cos(phi)], -1
    )
    return (radius * d + torch.tensor(centre, dtype=torch.float64)).float()


def box_surface(half: tuple[float, float, float], spacing: float, centre) -> torch.Tensor:
    """(N, 3) grid points on the surface of an axis-aligned box."""
    h = torch.tensor(half)
    axes = [torch.linspace(-h[i], h[i], max(2, int(2 * h[i] / spacing) + 1)) for i in range(3)]
    g = torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    on_face = ((g.abs() - h).abs() < 1e-7).any(-1)
    return g[on_face] + torch.tensor(centre)


SPHERE_R = 0.05
SPHERE_N = 2000
SPACING = SPHERE_R * math.sqrt(4 * math.pi / SPHERE_N)  # ~4 mm between samples


@pytest.fixture(scope="module")
def sphere() -> ObjectSurface:
    pts = fibonacci_sphere(SPHERE_N, SPHERE_R, centre=(0.01, -0.02, 0.3))[None]
    return object_surface(pts, max_points=None)


def test_sphere_normals_match_analytic(sphere):
    radial = torch.nn.functional.normalize(
        sphere.points - sphere.points.mean(1, keepdim=True), dim=-1
    )
    cos = (sphere.normals * radial).sum(-1)
    assert cos.min() > 0.99
    assert torch.allclose(sphere.normals.norm(dim=-1), torch.ones(1), atol=1e-5)


def test_plane_normals_consistent_and_analytic():
    # A plane patch: the centroid is on the plane, so the centroid rule is ambiguous
    # everywhere; propagation must still give one consistent side.
    g = torch.stack(
        torch.meshgrid(torch.linspace(0, 0.1, 30), torch.linspace(0, 0.08, 25), indexing="ij"), -1
    )
    pts = torch.cat([g.reshape(-1, 2), torch.zeros(750, 1)], -1)
    tilt = torch.tensor([[1.0, 0, 0], [0, 0.8, -0.6], [0, 0.6, 0.8]])  # plane normal (0, -0.6, 0.8)
    normals = estimate_normals((pts @ tilt.T)[None], k=12)[0]
    cos = normals @ torch.tensor([0.0, -0.6, 0.8])
    assert cos.abs().min() > 0.999
    assert (cos > 0).all() or (cos < 0).all()


def test_thin_plate_normals_point_out():
    # 20 x 20 x 2 cm plate: on most of the big faces the centroid direction is nearly tangent.
    pts = box_surface((0.1, 0.1, 0.01), 0.004, (0.0, 0.0, 0.4))[None]
    normals = estimate_normals(pts, k=16)[0]
    p = pts[0] - torch.tensor([0.0, 0.0, 0.4])
    top = p[:, 2] > 0.0099
    bottom = p[:, 2] < -0.0099
    inner = (p[:, :2].abs() < 0.09).all(-1)  # away from the rims, where PCA mixes faces
    assert (normals[top & inner, 2] > 0.95).all()
    assert (normals[bottom & inner, 2] < -0.95).all()


def test_signed_distance_sphere_radii(sphere):
    dirs = torch.nn.functional.normalize(torch.randn(200, 3), dim=-1)
    centre = torch.tensor([0.01, -0.02, 0.3])
    for r in (0.02, 0.04, 0.048, 0.053, 0.06, 0.09):
        q = (centre + r * dirs)[None]
        sd = signed_distance(q, sphere)[0]
        assert (sd.sign() == math.copysign(1, r - SPHERE_R)).all(), r
        # Distance to the nearest sample: at least the true distance, at most one spacing more.
        assert (sd.abs() >= abs(r - SPHERE_R) - 1e-5).all()
        assert (sd.abs() <= abs(r - SPHERE_R) + SPACING).all()


def test_signed_distance_gradient_points_to_surface(sphere):
    centre = torch.tensor([0.01, -0.02, 0.3])
    q = (centre + torch.tensor([0.0, 0.0, 0.07]))[None, None].requires_grad_(True)
    signed_distance(q, sphere).sum().backward()
    # The direction to the nearest sample: radial within the sample spacing.
    assert q.grad[0, 0, 2] > 0.99


def test_object_surface_subsamples_deterministically():
    pts = fibonacci_sphere(3000, 0.05)[None].repeat(2, 1, 1)
    a = object_surface(pts, max_points=512)
    b = object_surface(pts, max_points=512)
    assert a.points.shape == (2, 512, 3) and torch.equal(a.points, b.points)
    g1 = object_surface(pts, max_points=512, generator=torch.Generator().manual_seed(3))
    g2 = object_surface(pts, max_points=512, generator=torch.Generator().manual_seed(3))
    assert torch.equal(g1.points, g2.points)
    assert object_surface(pts[:, :100], max_points=512).points.shape == (2, 100, 3)


def test_table_energy_analytic():
    plane = torch.tensor([[0.0, -1.0, 0.0, 0.2]])  # -y + 0.2 = 0: table at y = 0.2, up is -y
    v = torch.tensor([[[[0.0, 0.1, 0.0], [0.0, 0.19, 0.0], [0.0, 0.23, 0.0], [1.0, 0.25, 2.0]]]])
    assert table_energy(v[:, :, :2], plane).item() == 0.0
    assert table_energy(v, plane).item() == pytest.approx(0.03 + 0.05)
    assert table_energy(v, plane, margin=0.02).item() == pytest.approx(0.01 + 0.05 + 0.07)


def _flat_hand(hand, *, shift=(0.0, 0.0, 0.0)) -> torch.Tensor:
    H = torch.zeros(1, 1, 61)
    H[..., 58:] = torch.tensor(shift)
    return H


def _palm_box(hand) -> tuple[ObjectSurface, float]:
    """A sampled box under the palm of the flat hand (palm faces -y); returns its top y."""
    v = hand.forward_vector(torch.zeros(1, 61)).vertices[0]
    over = ((v[:, 0] - 0.07).abs() < 0.04) & (v[:, 2].abs() < 0.04)
    top = float(v[over, 1].min()) - 0.002
    pts = box_surface((0.04, 0.02, 0.04), 0.004, (0.07, top - 0.02, 0.0))
    return object_surface(pts[None], max_points=None), top


def test_penetration_zero_far_and_grows_with_depth(hand):
    box, _ = _palm_box(hand)

    def verts(dy: float) -> torch.Tensor:
        return hand.forward_vector(_flat_hand(hand, shift=(0, dy, 0))[0]).vertices[None]

    assert penetration_energy(verts(0.0), box).item() == 0.0
    assert penetration_energy(verts(0.2), box).item() == 0.0
    e = [penetration_energy(verts(-d), box).item() for d in (0.004, 0.008, 0.012, 0.016)]
    assert e[0] > 0 and all(b > a for a, b in zip(e, e[1:], strict=False))


def test_penetration_ignores_points_far_from_the_cloud():
    # A one-sided patch (the observed front of an object): a vertex 5 cm behind it is in the
    # unobserved region and is not counted, one 1 cm behind it is.
    g = torch.stack(
        torch.meshgrid(
            torch.linspace(-0.05, 0.05, 26), torch.linspace(-0.05, 0.05, 26), indexing="ij"
        ),
        -1,
    )
    pts = torch.cat([g.reshape(-1, 2), torch.zeros(676, 1)], -1)
    surf = ObjectSurface(points=pts[None], normals=torch.tensor([0.0, 0, 1]).expand(1, 676, 3))
    v = torch.tensor([[[[0.0, 0.0, -0.01]], [[0.0, 0.0, -0.05]]]])  # (1, 2, 1, 3)
    e = penetration_energy(v, surf, max_depth=0.03)[0]
    assert e[0].item() == pytest.approx(0.01, abs=1e-6) and e[1].item() == 0.0


def test_penetration_gradient_pushes_out_and_matches_finite_differences(sphere):
    centre = torch.tensor([0.01, -0.02, 0.3], dtype=torch.float64)
    direction = torch.nn.functional.normalize(
        torch.tensor([0.3, -0.2, 0.9], dtype=torch.float64), dim=0
    )
    surf = ObjectSurface(points=sphere.points.double(), normals=sphere.normals.double())
    v = (centre + 0.04 * direction).view(1, 1, 1, 3).requires_grad_(True)
    penetration_energy(v, surf).sum().backward()
    grad = v.grad.view(3)
    assert -grad @ direction > 0.95  # descent moves the vertex outward
    eps = 1e-6
    fd = torch.zeros(3, dtype=torch.float64)
    for i in range(3):
        dv = torch.zeros(1, 1, 1, 3, dtype=torch.float64)
        dv[..., i] = eps
        fd[i] = (
            penetration_energy(v.detach() + dv, surf) - penetration_energy(v.detach() - dv, surf)
        ).item() / (2 * eps)
    assert torch.allclose(fd, grad, atol=1e-6)


def test_surface_pull_mean_of_vertices_within_radius():
    pts = torch.tensor([[[0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 0.0, 0.0]]])
    surf = ObjectSurface(points=pts, normals=torch.tensor([0.0, 0, 1]).expand(1, 3, 3))
    v = torch.tensor([[[[0.0, 0.0, 0.01], [0.0, 0.0, 0.005], [0.5, 0.5, 0.5], [2.0, 0.0, 0.03]]]])
    e = surface_pull_energy(v, surf, contact_ids=torch.tensor([0, 1, 2, 3]), radius=0.02)
    assert e.item() == pytest.approx(0.0075)
    e = surface_pull_energy(v, surf, contact_ids=torch.tensor([2, 3]), radius=0.02)
    assert e.item() == 0.0


def test_joint_limit_energy_zero_inside(hand):
    pose = hand.joint_limits.clamp(0.5 * torch.randn(6, 45)).view(2, 3, 45)
    assert torch.all(joint_limit_energy(pose, hand.joint_limits) < 1e-10)
    outside = joint_limit_energy(3.0 * torch.ones(1, 1, 45), hand.joint_limits)
    assert outside.item() > 0.1


def test_self_penetration_flat_hand_zero_fingers_together_positive(hand):
    out = hand.forward_vector(torch.zeros(1, 61))
    joints = out.joints.view(1, 1, 21, 3)
    assert self_penetration_energy(joints, None, hand).item() == 0.0
    # Lay the middle finger 5 mm beside the index finger.
    together = joints.clone()
    index, middle = [1, 2, 3, 17], [4, 5, 6, 18]
    together[0, 0, middle] = joints[0, 0, index] + torch.tensor([0.0, 0.0, 0.005])
    e = self_penetration_energy(together, None, hand).item()
    # At least the 13 matched skeleton points, each 5 mm apart: 13 · (0.015 - 0.005)².
    assert e >= 13 * 0.01**2 - 1e-9


def test_self_penetration_spread_fingers_crossing(hand):
    lim = hand.joint_limits
    comp = torch.zeros(2, 15, 3)
    comp[0, 0, 1] = 0.4  # index MCP spread toward the middle finger: the fingers cross
    comp[1, 0, 1] = -0.3  # spread away from it: no finger comes close
    H = torch.zeros(2, 61)
    H[:, 10:55] = lim.from_components(comp)
    joints = hand.forward_vector(H).joints.view(2, 1, 21, 3)
    e = self_penetration_energy(joints, None, hand)[:, 0]
    assert e.max() > 1e-4 and e.min() == 0.0


@pytest.fixture(scope="module")
def scene(hand):
    box, top = _palm_box(hand)
    plane = torch.tensor([[0.0, -1.0, 0.0, top - 0.04]])  # table under the box: y = top - 0.04
    return box, plane


def _random_hands(B: int, K: int, *, shift_y: float) -> torch.Tensor:
    g = torch.Generator().manual_seed(1)
    H = torch.zeros(B, K, 61)
    H[..., 10:55] = 0.3 * torch.randn(B, K, 45, generator=g)
    H[..., 55:58] = 0.05 * torch.randn(B, K, 3, generator=g)
    H[..., 58:] = 0.01 * torch.randn(B, K, 3, generator=g) + torch.tensor([0.0, shift_y, 0.0])
    return H


def test_grasp_energy_shapes_and_weighted_total(hand, scene):
    box, plane = scene
    H = _random_hands(1, 4, shift_y=-0.01).requires_grad_(True)
    w = EnergyWeights(
        penetration=2.0, surface_pull=3.0, table=5.0, joint_limits=7.0, self_penetration=11.0
    )
    terms = grasp_energy(H, hand=hand, surface=box, plane=plane, weights=w)
    for f in dataclasses.fields(terms):
        assert getattr(terms, f.name).shape == (1, 4)
    expected = (
        2 * terms.penetration
        + 3 * terms.surface_pull
        + 5 * terms.table
        + 7 * terms.joint_limits
        + 11 * terms.self_penetration
    )
    assert torch.allclose(terms.total, expected)
    assert (terms.penetration > 0).any() and (terms.surface_pull > 0).any()
    terms.total.sum().backward()
    assert torch.isfinite(H.grad).all() and H.grad.abs().sum() > 0
    # Each term equals its stand-alone function on the posed hand.
    out = hand.forward_vector(H.detach().view(4, 61))
    v = out.vertices.view(1, 4, -1, 3)
    assert torch.allclose(terms.penetration, penetration_energy(v, box))
    assert torch.allclose(
        terms.surface_pull, surface_pull_energy(v, box, contact_ids=pull_vertex_ids(hand))
    )
    assert torch.allclose(terms.table, table_energy(v, plane))


def test_grasp_energy_vertex_subset(hand, scene):
    box, plane = scene
    H = _random_hands(1, 3, shift_y=-0.01)
    ids = guidance_vertex_ids(hand, num_samples=400)
    assert torch.isin(pull_vertex_ids(hand), ids).all()
    sub = grasp_energy(
        H, hand=hand, surface=box, plane=plane, weights=EnergyWeights(), vertex_ids=ids
    )
    full = grasp_energy(H, hand=hand, surface=box, plane=plane, weights=EnergyWeights())
    # Every pulled vertex is in the subset: the pull term is the same; penetration is a part.
    assert torch.allclose(sub.surface_pull, full.surface_pull)
    assert (sub.penetration <= full.penetration + 1e-7).all() and (sub.penetration > 0).all()


def test_grasp_energy_batched_equals_per_scene(hand, scene):
    box, plane = scene
    sph = object_surface(
        fibonacci_sphere(1000, 0.04, centre=(0.08, -0.05, 0.0))[None], max_points=None
    )
    n = min(box.points.shape[1], sph.points.shape[1])
    surfs = [ObjectSurface(points=s.points[:, :n], normals=s.normals[:, :n]) for s in (box, sph)]
    planes = [plane, torch.tensor([[0.0, -1.0, 0.0, -0.09]])]
    H = _random_hands(2, 3, shift_y=-0.01)
    both = grasp_energy(
        H,
        hand=hand,
        surface=ObjectSurface(
            points=torch.cat([s.points for s in surfs]),
            normals=torch.cat([s.normals for s in surfs]),
        ),
        plane=torch.cat(planes),
        weights=EnergyWeights(),
    )
    for b in range(2):
        alone = grasp_energy(
            H[b : b + 1], hand=hand, surface=surfs[b], plane=planes[b], weights=EnergyWeights()
        )
        for f in dataclasses.fields(alone):
            assert torch.allclose(getattr(both, f.name)[b], getattr(alone, f.name)[0], atol=1e-6), (
                f.name
            )


def test_grid_lookup_gives_the_brute_force_energy(hand, scene):
    box, plane = scene
    assert box.grid is not None
    brute = ObjectSurface(points=box.points, normals=box.normals, areas=box.areas)
    H = _random_hands(1, 4, shift_y=-0.01)
    a = grasp_energy(H, hand=hand, surface=box, plane=plane, weights=EnergyWeights())
    b = grasp_energy(H, hand=hand, surface=brute, plane=plane, weights=EnergyWeights())
    assert torch.allclose(a.total, b.total, rtol=1e-3, atol=1e-6)


def test_observed_points_face_the_camera_on_a_concave_bowl():
    # The inside of a hemispherical bowl, opening toward the camera at the origin: the surface
    # seen is concave, and its outward normals (out of the material, into the cavity) point
    # back toward the bowl's centre. The centroid rule gets most of them wrong.
    centre = torch.tensor([0.0, 0.0, 0.5])
    d = fibonacci_sphere(2000, 1.0)
    d = d[d[:, 2] > 0.05]  # the far half: what the camera sees of the inside
    pts = (centre + 0.06 * d)[None]
    seen = torch.ones(pts.shape[:2], dtype=torch.bool)
    with_view = (estimate_normals(pts, observed=seen)[0] * -d).sum(-1)
    assert (with_view > 0.9).float().mean() > 0.98
    centroid_only = (estimate_normals(pts)[0] * -d).sum(-1)
    assert (centroid_only < 0).float().mean() > 0.5
    surf = object_surface(pts, observed=seen, max_points=500, inside="nearest")
    assert surf.points.shape == (1, 500, 3)
    # By the nearest normal (the winding number sees an open sheet: a thin wall, outside on
    # both sides) a point in the cavity is outside the object; one behind the wall inside.
    q = torch.stack([centre + torch.tensor([0.0, 0.0, 0.03]), centre + torch.tensor([0, 0, 0.065])])
    sd = signed_distance(q[None], surf)[0]
    assert sd[0] > 0 and sd[1] < 0


def test_thin_wall_reads_inside_only_between_its_faces():
    # Two parallel sheets 4 mm apart (a wall thinner than the sampling can orient), both
    # with normal +z as a PCA that mixes the faces may give.
    g = torch.stack(
        torch.meshgrid(
            torch.linspace(-0.05, 0.05, 21), torch.linspace(-0.05, 0.05, 21), indexing="ij"
        ),
        -1,
    ).reshape(-1, 2)
    top = torch.cat([g, torch.zeros(len(g), 1)], -1)
    bottom = torch.cat([g + 0.0025, torch.full((len(g), 1), -0.004)], -1)
    pts = torch.cat([top, bottom])[None]
    normals = torch.tensor([0.0, 0.0, 1.0]).expand_as(pts)
    offsets = sheet_offsets(pts, normals, max_thickness=0.01)[0]
    assert torch.allclose(offsets[: len(g)], torch.tensor(-0.004), atol=1e-4)
    assert torch.allclose(offsets[len(g) :], torch.tensor(0.004), atol=1e-4)
    plain = ObjectSurface(points=pts, normals=normals)
    wall = ObjectSurface(points=pts, normals=normals, sheet_offset=offsets[None])
    q = torch.tensor([[[0.001, 0.0, -0.0015], [0.0015, 0.001, -0.009]]])  # in the wall; below it
    assert (signed_distance(q, wall)[0] < 0).tolist() == [True, False]
    assert (signed_distance(q, plain)[0] < 0).tolist() == [True, True]
    v = q[:, None]  # (1, 1, 2, 3)
    assert penetration_energy(v, wall).item() == pytest.approx(0.0015, abs=1e-6)


def test_self_penetration_equals_the_synthesis_sphere_term(hand):
    # The same sum written as gathered sphere pairs (grasps.energy), radius distance / 2.
    from s2hgrasp.grasps.energy import self_penetration_energy as sphere_pairs
    from s2hgrasp.guidance.energy import _skeleton, _skeleton_points

    H = torch.zeros(3, 61)
    H[:, 10:55] = 0.4 * torch.randn(3, 45, generator=torch.Generator().manual_seed(5))
    joints = hand.forward_vector(H).joints
    sk = _skeleton(hand, distance=0.02, device=joints.device, dtype=joints.dtype)
    centres = _skeleton_points(joints, sk)
    ref = sphere_pairs(
        centres=centres,
        radii=torch.full((centres.shape[1],), 0.01),
        pair_i=sk.pair_i,
        pair_j=sk.pair_j,
    )
    ours = self_penetration_energy(joints[None], None, hand, distance=0.02)[0]
    assert ref.max() > 0 and torch.allclose(ours, ref, rtol=1e-4, atol=1e-9)
