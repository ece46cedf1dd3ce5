"""Energy terms of grasp synthesis against analytic shapes (sphere, box) and known contact sets."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh

from s2hgrasp.grasps.energy import (
    box_sdf,
    build_object_field,
    contact_energy,
    force_closure_energy,
    hand_penetration_energy,
    object_in_hand_energy,
    self_penetration_energy,
    sphere_sdf,
    table_energy,
    vertex_normals,
    zone_contacts,
)

RADIUS = 0.05


def _sphere_field(resolution: int = 48):
    rng = np.random.default_rng(0)
    n = rng.normal(size=(512, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return build_object_field(
        sdf_fn=sphere_sdf(centre=np.zeros(3), radius=RADIUS),
        lo=np.full(3, -RADIUS),
        hi=np.full(3, RADIUS),
        surface_points=n * RADIUS,
        surface_normals=n,
        resolution=resolution,
        padding=0.03,
    )


def test_sphere_field_matches_analytic_sdf_and_normals():
    field = _sphere_field()
    g = torch.Generator().manual_seed(1)
    pts = (torch.rand(1, 2000, 3, generator=g) - 0.5) * 0.14  # inside the padded box
    r = pts.norm(dim=-1)
    keep = r > 0.01  # the normal is undefined at the centre
    sdf = field.sdf(pts)
    assert torch.allclose(sdf, r - RADIUS, atol=1.5e-3)
    normals = field.normals(pts)
    cos = (normals * pts / r[..., None]).sum(-1)
    assert cos[keep].min() > 0.97


def test_sdf_gradient_and_far_points():
    field = _sphere_field()
    pts = torch.tensor(
        [[[0.04, 0.0, 0.0], [0.0, 0.0, -0.2], [0.03, 0.03, 0.0]]], requires_grad=True
    )
    sdf = field.sdf(pts)
    # Beyond the grid (0.2 m away) the extension is exact along a radius.
    assert sdf[0, 1].item() == pytest.approx(0.2 - RADIUS, abs=2e-3)
    sdf.sum().backward()
    grad = pts.grad[0]
    expected = pts.detach()[0] / pts.detach()[0].norm(dim=-1, keepdim=True)
    assert torch.allclose(grad, expected, atol=0.08)


def test_box_field_inside_values():
    h = np.array([0.04, 0.02, 0.06])
    fn = box_sdf(half_extents=h)
    field = build_object_field(
        sdf_fn=fn,
        lo=-h,
        hi=h,
        surface_points=np.zeros((1, 3)),
        surface_normals=np.array([[0.0, 0.0, 1.0]]),
        resolution=64,
    )
    pts = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.0, 0.03, 0.0], [0.05, 0.03, 0.07]])
    got = field.sdf(torch.as_tensor(pts, dtype=torch.float32)[None])[0].numpy()
    np.testing.assert_allclose(got, fn(pts), atol=1.5e-3)
    assert got[0] == pytest.approx(-0.02, abs=1e-3)


def test_contact_energy_is_the_zone_min_distance():
    # Two zones of 3 vertices; zone 1 has one padded (masked) entry that must be ignored.
    zone_sdf = torch.tensor([[[0.01, -0.004, 0.02], [0.03, 0.002, -0.0]]])
    mask = torch.tensor([[True, True, True], [True, True, False]])
    w = torch.tensor([[1.0, 2.0]])
    e = contact_energy(zone_sdf=zone_sdf, zone_mask=mask, zone_weight=w)
    assert e.item() == pytest.approx(0.004 + 2 * 0.002)
    points = torch.arange(18, dtype=torch.float32).reshape(1, 2, 3, 3)
    c = zone_contacts(zone_points=points, zone_sdf=zone_sdf, zone_mask=mask)
    assert torch.equal(c[0, 0], points[0, 0, 1]) and torch.equal(c[0, 1], points[0, 1, 1])


def test_force_closure_balanced_vs_one_sided():
    x = torch.tensor([1.0, 0.0, 0.0])
    centre = torch.zeros(3)
    # Antipodal pair on a sphere: zero net force and torque.
    pts = torch.stack([x, -x])[None] * RADIUS
    normals = torch.stack([x, -x])[None]
    w = torch.ones(1, 2)
    balanced = force_closure_energy(
        contact_points=pts, contact_normals=normals, weights=w, centre=centre
    )
    assert balanced.item() == pytest.approx(0.0, abs=1e-10)
    # Thumb opposing three fingers spread on the other side: still balanced in force, small.
    dirs = torch.tensor([[-1.0, 0, 0], [0.8, 0.6, 0], [1.0, 0, 0], [0.8, -0.6, 0]])
    weights = torch.tensor([[3.0, 1.0, 1.0, 1.0]])
    tripod = force_closure_energy(
        contact_points=dirs[None] * RADIUS,
        contact_normals=dirs[None],
        weights=weights,
        centre=centre,
    )
    # Four fingers all on one side: net force ~ 4, energy ~ 16 / 4.
    same = torch.tensor([[1.0, 0, 0], [0.9, 0.1, 0], [0.9, -0.1, 0], [0.95, 0, 0.1]])
    same = same / same.norm(dim=-1, keepdim=True)
    one_sided = force_closure_energy(
        contact_points=same[None] * RADIUS,
        contact_normals=same[None],
        weights=torch.ones(1, 4),
        centre=centre,
    )
    assert tripod.item() < 0.05 < 3.0 < one_sided.item()
    # Off-centre parallel pushes give a torque the force term does not see.
    y = torch.tensor([0.0, 1.0, 0.0])
    couple = force_closure_energy(
        contact_points=torch.stack([x * RADIUS + y * 0.02, -x * RADIUS - y * 0.02])[None],
        contact_normals=torch.stack([x, -x])[None],
        weights=w,
        centre=centre,
    )
    assert couple.item() > 0.1


def _icosphere(radius: float):
    mesh = trimesh.creation.icosphere(subdivisions=3, radius=radius)
    v = torch.as_tensor(mesh.vertices, dtype=torch.float32)[None]
    f = torch.as_tensor(mesh.faces, dtype=torch.long)
    return v, f


def test_vertex_normals_point_outward_on_a_sphere():
    v, f = _icosphere(0.02)
    n = vertex_normals(vertices=v, faces=f)
    cos = (n * v / v.norm(dim=-1, keepdim=True)).sum(-1)
    assert cos.min() > 0.99


def test_object_in_hand_depth_against_analytic_ball():
    # A "hand" that is a ball of radius 2 cm; object points at known radii.
    v, f = _icosphere(0.02)
    n = vertex_normals(vertices=v, faces=f)
    g = torch.Generator().manual_seed(3)
    d = torch.randn(200, 3, generator=g)
    d = d / d.norm(dim=-1, keepdim=True)
    r = torch.rand(200, 1, generator=g) * 0.035
    pts = d * r
    e = object_in_hand_energy(object_points=pts, hand_points=v, hand_normals=n)
    expected = torch.relu(0.02 - r).sum()
    assert e.item() == pytest.approx(expected.item(), rel=0.05)
    outside = object_in_hand_energy(object_points=d * 0.03, hand_points=v, hand_normals=n)
    assert outside.item() == pytest.approx(0.0, abs=1e-6)


def test_hand_penetration_self_penetration_and_table():
    sdf = torch.tensor([[0.01, -0.002, -0.003], [0.0, 0.1, 0.2]])
    assert torch.allclose(hand_penetration_energy(vertex_sdf=sdf), torch.tensor([0.005, 0.0]))
    centres = torch.tensor([[[0.0, 0, 0], [0.015, 0, 0], [0.0, 0.05, 0]]])
    radii = torch.tensor([0.01, 0.01, 0.01])
    e = self_penetration_energy(
        centres=centres, radii=radii, pair_i=torch.tensor([0, 0]), pair_j=torch.tensor([1, 2])
    )
    assert e.item() == pytest.approx(0.005**2)
    plane = torch.tensor([0.0, 0.0, 1.0, 0.01])  # z = -0.01
    verts = torch.tensor([[[0.0, 0, 0.0], [0, 0, -0.03], [0, 0, -0.011]]])
    assert table_energy(vertices=verts, plane=plane).item() == pytest.approx(0.021)


def test_energy_terms_descend_by_gradient():
    """A point cloud pulled onto a sphere by the contact term and pushed out by penetration."""
    field = _sphere_field()
    pts = torch.tensor([[[0.09, 0.0, 0.0], [0.0, 0.0, 0.01]]], requires_grad=True)
    opt = torch.optim.Adam([pts], lr=2e-3)
    mask = torch.ones(2, 1, dtype=torch.bool)
    first = None
    for _ in range(200):
        opt.zero_grad()
        sdf = field.sdf(pts)
        e = contact_energy(
            zone_sdf=sdf[:, :, None], zone_mask=mask, zone_weight=torch.ones(1, 2)
        ) + hand_penetration_energy(vertex_sdf=sdf)
        first = e.item() if first is None else first
        e.sum().backward()
        opt.step()
    final = field.sdf(pts).abs().max().item()
    assert final < 3e-3 < first
