"""The mirrored back of a seen object (``s2hgrasp.guidance.symmetry``): analytic cylinders,
reflection invariants, bad input, and what guidance sees with it."""

from __future__ import annotations

import math

import pytest
import torch

from s2hgrasp.guidance import guided
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.guidance.symmetry import mirror_direction, mirror_points, view_centre
from s2hgrasp.hand import load_hand
from s2hgrasp.models.synthetic import make_synthetic_batch

# Camera frame: the camera at the origin looking along +z, "up" is −y; the table is y = 0.10.
PLANE = torch.tensor([0.0, -1.0, 0.0, 0.10], dtype=torch.float64)
AXIS = torch.tensor([0.05, 0.0, 0.50], dtype=torch.float64)  # a point of the cylinder's axis
R = 0.04


def _cylinder(n: int, *, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """(points, visible) of a vertical cylinder's side, uniform in angle and height."""
    gen = torch.Generator().manual_seed(seed)
    phi = 2 * math.pi * torch.rand(n, generator=gen, dtype=torch.float64)
    y = -0.05 + 0.15 * torch.rand(n, generator=gen, dtype=torch.float64)
    radial = torch.stack([torch.cos(phi), torch.zeros(n, dtype=torch.float64), torch.sin(phi)], 1)
    pts = AXIS + R * radial
    pts[:, 1] = y
    visible = ((-pts) * radial).sum(1) > 0  # the outward normal faces the camera
    return pts, visible


def _radius(points: torch.Tensor) -> torch.Tensor:
    d = points - AXIS
    return torch.sqrt(d[:, 0] ** 2 + d[:, 2] ** 2)


def test_the_mirrored_front_of_a_cylinder_is_its_back():
    pts, visible = _cylinder(4000, seed=0)
    front = pts[visible]
    back = mirror_points(front, plane=PLANE, centre=AXIS)
    assert torch.allclose(_radius(back), torch.full((len(back),), R, dtype=torch.float64))
    assert torch.equal(back[:, 1], front[:, 1])  # heights above the table kept
    # Every mirrored point faces away from the camera, and together they cover the hidden
    # side: each 10° sector of the back has points.
    radial = back - AXIS
    radial[:, 1] = 0
    assert bool(((-back) * radial).sum(1).lt(1e-9).all())
    hidden_angles = torch.atan2(radial[:, 2], radial[:, 0])
    hidden = pts[~visible] - AXIS
    want = torch.atan2(hidden[:, 2], hidden[:, 0])
    bins = torch.linspace(float(want.min()), float(want.max()), 19, dtype=torch.float64)
    counts = torch.histc(hidden_angles, bins=18, min=float(bins[0]), max=float(bins[-1]))
    assert bool((counts > 0).all())


def test_the_view_centre_of_a_cylinder_is_near_its_axis():
    # A depth camera's pixels spread evenly across the view: the visible points are uniform in
    # the lateral coordinate (x here, the camera looks along +z at the axis' side).
    gen = torch.Generator().manual_seed(1)
    n = 3000
    u = mirror_direction(AXIS, PLANE)
    across = torch.linalg.cross(PLANE[:3] / PLANE[:3].norm(), u)
    s = R * (2 * torch.rand(n, generator=gen, dtype=torch.float64) - 1)
    depth = torch.sqrt(R**2 - s**2)
    y = -0.05 + 0.15 * torch.rand(n, generator=gen, dtype=torch.float64)
    axis_floor = AXIS.clone()
    pts = axis_floor + s[:, None] * across - depth[:, None] * u
    pts[:, 1] = y
    c = view_centre(pts, PLANE)
    err = c - AXIS
    err[1] = 0.0  # only the horizontal position is an estimate
    assert float(err.norm()) < 0.05 * R
    # The mirror about it puts the back within a few millimetres of the true back.
    back = mirror_points(pts, plane=PLANE)
    assert float((_radius(back) - R).abs().max()) < 0.15 * R


def test_reflection_invariants():
    gen = torch.Generator().manual_seed(2)
    pts = AXIS + 0.05 * torch.randn(200, 3, generator=gen, dtype=torch.float64)
    centre = AXIS + torch.tensor([0.01, -0.02, 0.03], dtype=torch.float64)
    once = mirror_points(pts, plane=PLANE, centre=centre)
    twice = mirror_points(once, plane=PLANE, centre=centre)
    assert torch.allclose(twice, pts, atol=1e-12)
    n = PLANE[:3] / PLANE[:3].norm()
    assert torch.allclose(once @ n, pts @ n, atol=1e-12)  # heights
    u = mirror_direction(centre, PLANE)
    across = torch.linalg.cross(n, u)
    assert torch.allclose(once @ across, pts @ across, atol=1e-12)
    assert torch.allclose((once - centre) @ u, -((pts - centre) @ u), atol=1e-12)
    # The plane normal's scale does not matter; points on the mirror plane stay put.
    scaled = mirror_points(pts, plane=3.0 * PLANE, centre=centre)
    assert torch.allclose(scaled, once, atol=1e-12)
    on_plane = centre + 0.02 * torch.stack([n, across, n + across])
    assert torch.allclose(mirror_points(on_plane, plane=PLANE, centre=centre), on_plane)


def test_bad_input_raises_clear_errors():
    pts, _ = _cylinder(50, seed=3)
    with pytest.raises(ValueError, match="empty"):
        mirror_points(pts[:0], plane=PLANE)
    bad = pts.clone()
    bad[3, 0] = float("nan")
    with pytest.raises(ValueError, match="finite"):
        mirror_points(bad, plane=PLANE)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        mirror_points(pts[:, :2], plane=PLANE)
    with pytest.raises(ValueError, match="plane normal"):
        mirror_points(pts, plane=torch.zeros(4, dtype=torch.float64))
    # The camera straight above the centre: every vertical plane through it faces the camera.
    above = torch.tensor([0.0, 0.30, 0.0], dtype=torch.float64)
    with pytest.raises(ValueError, match="straight down"):
        mirror_points(pts, plane=PLANE, centre=above)
    with pytest.raises(ValueError, match="object_estimate"):
        GuidanceConfig(object_estimate="hull").validate()


def _synthetic_scene():
    """(hand, batch, seen object points, table plane, mirror direction u) of one synthetic scene."""
    hand = load_hand("open")
    batch = make_synthetic_batch(
        batch_size=1, num_points=400, hand=hand, generator=torch.Generator().manual_seed(4)
    )
    seen = batch["points"][0][batch["point_labels"][0] == 1].double()
    plane = batch["table_plane"][0].double()
    return hand, batch, seen, plane, mirror_direction(seen.mean(0), plane)


def _surface_depths(hand, batch, u, config: GuidanceConfig, completion=None) -> torch.Tensor:
    """Depths along u of the points guidance's energy sees for the scene under ``config``."""
    problem = guided.guidance_problem(
        points=batch["points"],
        point_labels=batch["point_labels"],
        completion=completion,
        table_plane=batch["table_plane"],
        model_plane=None,
        hand=hand,
        config=config,
        generator=torch.Generator().manual_seed(0),
    )
    return problem.surface.points[0].double() @ u


def test_guidance_sees_the_mirrored_back():
    hand, batch, seen, plane, u = _synthetic_scene()

    def surface_depths(estimate: str, completion=None, centre="completion") -> torch.Tensor:
        config = GuidanceConfig(object_estimate=estimate, surface_points=2048, mirror_centre=centre)
        return _surface_depths(hand, batch, u, config, completion)

    far = float((seen @ u).max())
    only_seen = surface_depths("completion")  # no completion given: the observed points only
    assert float(only_seen.max()) <= far + 1e-6
    mirrored = surface_depths("mirror")
    assert float(mirrored.max()) > far + 0.005  # a back behind everything the camera saw
    # With a completion, its centroid is the mirror's centre: the back follows it.
    centre = seen.mean(0) + 0.03 * u
    completion = (centre + 0.001 * torch.randn(64, 3, dtype=torch.float64)).float()[None]
    with_completion = surface_depths("mirror", completion)
    want = 2 * float(centre @ u) - float((seen @ u).min())
    assert float(with_completion.max()) == pytest.approx(want, abs=2e-3)
    # mirror_centre "view" ignores the completion: the same back as without one.
    view = surface_depths("mirror", completion, centre="view")
    assert float(view.max()) == pytest.approx(float(mirrored.max()), abs=1e-6)
    # "both": the mirrored back and the completion points.
    both = surface_depths("both", completion)
    assert float(both.max()) == pytest.approx(want, abs=2e-3)
    assert int(((both - float(centre @ u)).abs() < 0.005).sum()) > 32
    with pytest.raises(ValueError, match="mirror_centre"):
        GuidanceConfig(mirror_centre="mean").validate()


def test_by_default_a_completion_in_front_of_the_object_does_not_move_the_mirror():
    # A completion network far from its training views can put its shape in front of the
    # object; mirrored about its centroid, the front would land in the space before itself.
    # The default mirror plane passes through view_centre, so it does not move; asked for
    # explicitly, the completion's centroid still decides.
    hand, batch, seen, plane, u = _synthetic_scene()
    gen = torch.Generator().manual_seed(1)
    in_front = seen.mean(0) - 0.08 * u
    completion = in_front + 0.01 * torch.randn(64, 3, generator=gen, dtype=torch.float64)
    completion = completion.float()[None]

    def back(config: GuidanceConfig, completion) -> torch.Tensor:
        return _surface_depths(hand, batch, u, config, completion)

    assert GuidanceConfig().mirror_centre == "view"
    default = back(GuidanceConfig(surface_points=2048), completion)
    without = back(GuidanceConfig(surface_points=2048), None)
    assert torch.allclose(default, without)
    want = 2 * float(view_centre(seen, plane) @ u) - float((seen @ u).min())
    assert float(default.max()) == pytest.approx(want, abs=2e-3)
    asked = back(GuidanceConfig(surface_points=2048, mirror_centre="completion"), completion)
    assert float(asked.min()) < float((seen @ u).min()) - 0.05  # in front of the seen front


def _raycast(eye: torch.Tensor, shape: str, *, size: float, pixels: int = 160) -> torch.Tensor:
    """The points a pinhole camera at ``eye`` (world frame, z up, table z = 0) sees of a shape
    centred on the z axis: a cylinder (radius ``size``, height 3·size, side and top) or a
    sphere (radius ``size`` resting on the table). Exact ray intersections, a square pixel grid
    over the shape's view cone."""
    target = torch.tensor([0.0, 0.0, 1.5 * size if shape == "cylinder" else size], dtype=eye.dtype)
    fwd = torch.nn.functional.normalize(target - eye, dim=0)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=eye.dtype)
    right = torch.nn.functional.normalize(torch.linalg.cross(fwd, up), dim=0)
    down = torch.linalg.cross(fwd, right)
    half = 2.5 * size / float((target - eye).norm())
    g = torch.linspace(-half, half, pixels, dtype=eye.dtype)
    a, b = torch.meshgrid(g, g, indexing="ij")
    d = torch.nn.functional.normalize(
        fwd + a.reshape(-1, 1) * right + b.reshape(-1, 1) * down, dim=1
    )
    inf = torch.full((len(d),), math.inf, dtype=eye.dtype)
    if shape == "sphere":
        oc = eye - target
        bq = d @ oc
        disc = bq**2 - (oc @ oc - size**2)
        t = torch.where(disc > 0, -bq - torch.sqrt(disc.clamp_min(0)), inf)
    else:
        h = 3 * size
        ox, oy, oz = eye
        A = d[:, 0] ** 2 + d[:, 1] ** 2
        B = 2 * (ox * d[:, 0] + oy * d[:, 1])
        disc = B**2 - 4 * A * (ox**2 + oy**2 - size**2)
        t_side = (-B - torch.sqrt(disc.clamp_min(0))) / (2 * A)
        z_side = oz + t_side * d[:, 2]
        t_side = torch.where((disc > 0) & (z_side >= 0) & (z_side <= h), t_side, inf)
        t_top = (h - oz) / d[:, 2]
        p_top = eye + t_top[:, None] * d
        on_top = (p_top[:, 0] ** 2 + p_top[:, 1] ** 2 <= size**2) & (t_top > 0)
        t = torch.minimum(t_side, torch.where(on_top, t_top, inf))
    hit = torch.isfinite(t)
    return eye + t[hit, None] * d[hit]


@pytest.mark.parametrize("shape", ["cylinder", "sphere"])
@pytest.mark.parametrize(("distance", "elevation_deg"), [(0.5, 20.0), (0.5, 50.0), (0.3, 65.0)])
def test_the_silhouette_centre_of_a_round_object_is_near_its_axis(shape, distance, elevation_deg):
    from s2hgrasp.guidance.symmetry import silhouette_centre

    size = 0.04
    el = math.radians(elevation_deg)
    eye = torch.tensor(
        [distance * math.cos(el), 0.3 * distance * math.cos(el), distance * math.sin(el)],
        dtype=torch.float64,
    )
    pts = _raycast(eye, shape, size=size)
    plane = torch.tensor([0.0, 0.0, 1.0, 0.0], dtype=torch.float64)
    c = silhouette_centre(pts, plane, viewpoint=eye)
    u = mirror_direction(c, plane, viewpoint=eye)
    # Along the mirror direction (the only coordinate the mirror uses), within 0.3 R of the
    # axis: the band's points of a cylinder's side seen level lie 0.29 R in front of its
    # silhouette on average (the mean of √(1 − s²) over s ∈ [0.9, 1]); a top in view adds
    # points behind that pull it back toward the axis.
    err = float(c[:2] @ u[:2])
    assert abs(err) < 0.3 * size
    # The mirror about it reaches behind the axis by the radius plus twice that error.
    back = mirror_points(pts, plane=plane, centre=c, viewpoint=eye)
    assert abs(float((back[:, :2] @ u[:2]).max()) - (size + 2 * err)) < 0.003
