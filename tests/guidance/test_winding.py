"""The winding-number inside test of the guidance energy, on analytic shapes: a sampled sphere
and box against their exact inside, robustness to wrongly oriented normals (where the nearest
point's normal fails), and the depth it gives the penetration term."""

from __future__ import annotations

import math

import pytest
import torch

from s2hgrasp.guidance import ObjectSurface, object_surface, penetration_energy, signed_distance
from s2hgrasp.guidance.energy import point_areas, winding_number

CENTRE = torch.tensor([0.01, -0.02, 0.3])
R = 0.05


def fibonacci_sphere(n: int, radius: float) -> torch.Tensor:
    i = torch.arange(n, dtype=torch.float64) + 0.5
    phi = torch.acos(1 - 2 * i / n)
    theta = math.pi * (1 + 5**0.5) * i
    d = torch.stack(
        [torch.cos(theta) * torch.sin(phi), torch.sin(theta) * torch.sin(phi), torch.cos(phi)], -1
    )
    return (radius * d).float() + CENTRE


@pytest.fixture(scope="module")
def sphere() -> ObjectSurface:
    return object_surface(fibonacci_sphere(1500, R)[None], max_points=None, inside="winding")


def test_point_areas_add_up_to_the_surface_area(sphere):
    total = float(point_areas(sphere.points).sum())
    assert total == pytest.approx(4 * math.pi * R**2, rel=0.15)


def test_sphere_winding_number_is_one_inside_zero_outside(sphere):
    dirs = torch.nn.functional.normalize(torch.randn(300, 3), dim=-1)
    for r, want in ((0.0, 1.0), (0.02, 1.0), (0.04, 1.0), (0.06, 0.0), (0.1, 0.0)):
        w = winding_number((CENTRE + r * dirs)[None], sphere)[0]
        assert (w - want).abs().max() < 0.08, (r, w.min(), w.max())


def test_box_winding_number_matches_the_box():
    half = torch.tensor([0.03, 0.02, 0.04])
    axes = [torch.linspace(-h, h, int(2 * h / 0.003) + 1) for h in half]
    g = torch.stack(torch.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    pts = g[((g.abs() - half).abs() < 1e-7).any(-1)] + CENTRE
    surface = object_surface(pts[None], max_points=None, inside="winding")
    q = (torch.rand(2000, 3) * 2 - 1) * (half + 0.02)
    margin = (q.abs() - half).max(-1).values  # < 0 inside the box, > 0 outside
    clear = margin.abs() > 0.004  # leave out queries within about a sample spacing of a face
    w = winding_number((q + CENTRE)[None], surface)[0]
    inside = w > 0.5
    assert bool((inside[clear] == (margin[clear] < 0)).all())


def test_winding_survives_flipped_normals_where_the_nearest_normal_fails():
    pts = fibonacci_sphere(1500, R)[None]
    good = object_surface(pts, max_points=None, inside="winding")
    flip = torch.zeros(1500, dtype=torch.bool)
    flip[::7] = True  # one point in seven faces into the object
    normals = torch.where(flip[None, :, None], -good.normals, good.normals)
    common = dict(points=good.points, normals=normals, grid=good.grid)
    winding = ObjectSurface(**common, areas=good.areas)
    nearest = ObjectSurface(**common)
    # Queries 1.5 cm under a flipped point: its own nearest sample.
    q = (CENTRE + (good.points[0, flip] - CENTRE) * (1 - 0.015 / R))[None]
    assert bool((signed_distance(q, winding) < 0).all())  # inside, as it is
    assert float((signed_distance(q, nearest) < 0).float().mean()) < 0.5  # mostly read outside


def test_penetration_depth_and_push_direction_deep_inside(sphere):
    # One vertex 2 cm inside: its depth is its distance to the nearest sample, and the
    # gradient of the energy moves it outward along the radius.
    direction = torch.tensor([0.6, 0.0, 0.8])
    v = (CENTRE + (R - 0.02) * direction)[None, None, None].requires_grad_(True)
    e = penetration_energy(v, sphere, max_depth=0.05)
    spacing = R * math.sqrt(4 * math.pi / 1500)
    assert 0.02 - 1e-4 <= float(e.detach()) <= 0.02 + spacing
    (g,) = torch.autograd.grad(e.sum(), v)
    assert float(torch.nn.functional.cosine_similarity(-g[0, 0, 0], direction, dim=0)) > 0.97


def test_inside_modes_and_chunks(sphere):
    pts = sphere.points
    assert object_surface(pts, max_points=None).areas is None  # "nearest", the default
    both = object_surface(pts, max_points=None, inside="both")
    assert both.areas is not None and both.inside_rule == "both"
    with pytest.raises(ValueError, match="inside must be"):
        object_surface(pts, max_points=None, inside="vote")
    q = CENTRE + torch.randn(1, 257, 3, generator=torch.Generator().manual_seed(5)) * 0.04
    q[0, :16] = pts[0, :16] + 1e-4  # next to samples, where 1/r³ is largest
    torch.testing.assert_close(winding_number(q, sphere, chunk=10), winding_number(q, sphere))
    with pytest.raises(ValueError, match="needs surface.areas"):
        winding_number(q, ObjectSurface(points=pts, normals=sphere.normals))


def test_completion_offset_moves_only_completion_points_outward():
    pts = fibonacci_sphere(800, R)[None]
    observed = torch.zeros(1, 800, dtype=torch.bool)
    observed[0, :400] = True
    plain = object_surface(pts, max_points=None, observed=observed)
    moved = object_surface(pts, max_points=None, observed=observed, completion_offset=0.004)
    radius = (moved.points[0] - CENTRE).norm(dim=-1)
    torch.testing.assert_close(moved.points[0, :400], plain.points[0, :400])
    torch.testing.assert_close(radius[400:], torch.full((400,), R + 0.004), atol=2e-4, rtol=0)
    with pytest.raises(ValueError, match="needs observed"):
        object_surface(pts, max_points=None, completion_offset=0.004)


def test_winding_number_matches_a_float64_reference_for_several_scenes():
    # Two scenes of different objects, summed point by point in float64 (the formula of the
    # docstring, written out): the batched, chunked float32 sum agrees to float32 precision.
    gen = torch.Generator().manual_seed(11)
    pts = torch.stack([fibonacci_sphere(400, R), fibonacci_sphere(400, 0.7 * R) * 1.3])
    surface = object_surface(pts + CENTRE, max_points=None, inside="winding")
    q = CENTRE + torch.randn(2, 300, 3, generator=gen) * 0.05
    got = winding_number(q, surface)
    p, n, a = (t.double() for t in (surface.points, surface.normals, surface.areas))
    want = torch.zeros(2, 300, dtype=torch.float64)
    for i in range(p.shape[1]):
        d = p[:, i : i + 1] - q.double()  # (2, 300, 3)
        r2 = d.square().sum(-1).clamp_min(float("-inf"))
        r2 = torch.maximum(r2, (a[:, i : i + 1] / math.pi).expand_as(r2))
        want += a[:, i : i + 1] * (d * n[:, i : i + 1]).sum(-1) / (4 * math.pi * r2**1.5)
    torch.testing.assert_close(got.double(), want, atol=2e-5, rtol=1e-4)
    for chunk in (1, 7, 1000):
        torch.testing.assert_close(winding_number(q, surface, chunk=chunk), got)
