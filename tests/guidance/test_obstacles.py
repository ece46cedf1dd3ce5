"""The obstacle term: the other things on the table as a second point surface the hands are
kept out of (``s2hgrasp.guidance.guided.obstacle_surface``, ``grasp_energy(obstacles=)``),
checked on an analytic sheet, through the guidance problem and refinement, and through
``generate_grasps``' frame."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from s2hgrasp.guidance import guided
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.guidance.energy import _nearest, _penetration, grasp_energy, obstacle_depths
from s2hgrasp.sampling import SamplingConfig, sample_grasps

K = 6


def sheet(centre: torch.Tensor, half: float = 0.1, spacing: float = 0.004) -> torch.Tensor:
    """(N, 3) grid points of a square sheet through ``centre`` facing the camera (the
    origin): perpendicular to the ray to ``centre``."""
    n = centre / centre.norm()
    a = torch.linalg.cross(n, torch.tensor([0.0, 1.0, 0.0]))
    a = a / a.norm()
    b = torch.linalg.cross(n, a)
    g = torch.arange(-half, half + 1e-9, spacing)
    u, v = torch.meshgrid(g, g, indexing="ij")
    return centre + u.reshape(-1, 1) * a + v.reshape(-1, 1) * b


def _plane(_centre: torch.Tensor) -> torch.Tensor:
    """A table far below everything (it plays no part here): (1, 4), y down in the camera."""
    return torch.tensor([[0.0, -1.0, 0.0, 5.0]])


def test_a_sheet_seen_by_the_camera_is_solid_behind_its_face_up_to_max_depth():
    centre = torch.tensor([0.0, 0.0, 0.5])
    surf = guided.obstacle_surface(
        sheet(centre)[None], planes=_plane(centre), config=GuidanceConfig()
    )
    # normals face the camera: -z here
    assert torch.allclose(
        surf.normals[0], torch.tensor([0.0, 0.0, -1.0]).expand_as(surf.normals[0]), atol=1e-3
    )
    q = torch.tensor(
        [[0.01, 0.02, 0.48], [0.01, 0.02, 0.497], [0.01, 0.02, 0.51], [0.0, 0.0, 0.53]]
        + [[0.0, 0.0, 0.58]]
    )
    w = GuidanceConfig().weights  # margin 5 mm, max_depth 5 cm
    depth = obstacle_depths(q[None, None], surf, weights=w)[0, 0]
    # 2 cm in front; 3 mm in front (inside the margin); 1 and 3 cm behind; past max_depth
    expected = torch.tensor([0.0, 0.002, 0.015, 0.035, 0.0])
    assert torch.allclose(depth, expected, atol=2e-4)
    no_margin = dataclasses.replace(w, obstacle_margin=0.0)
    plain = _penetration(_nearest(q[None], surf), max_depth=w.max_depth)[0]
    assert torch.allclose(obstacle_depths(q[None, None], surf, weights=no_margin)[0, 0], plain)


def test_the_obstacle_term_is_the_depth_behind_the_obstacle_and_adds_to_the_total(hand):
    gen = torch.Generator().manual_seed(3)
    H = torch.zeros(1, 4, 61)
    H[..., :10] = 0.3 * torch.randn(1, 4, 10, generator=gen)
    H[..., 10:58] = 0.2 * torch.randn(1, 4, 48, generator=gen)
    H[..., 58:] = torch.tensor([0.0, 0.0, 0.5]) + 0.02 * torch.randn(1, 4, 3, generator=gen)
    verts = hand.forward_vector(H.reshape(4, 61)).vertices.reshape(1, 4, -1, 3)
    centre = verts.reshape(-1, 3).mean(0)  # a sheet through the hands
    pts = sheet(centre, half=0.15, spacing=0.003)
    config = GuidanceConfig()
    obstacles = guided.obstacle_surface(pts[None], planes=_plane(centre), config=config)
    far = pts[None] + torch.tensor([0.0, 0.0, 3.0])  # the object: out of reach
    surface = guided.object_surface(far, max_points=None, grid_padding=None)
    w = config.weights
    plain = grasp_energy(H, hand=hand, surface=surface, plane=_plane(centre), weights=w)
    with_obs = grasp_energy(
        H, hand=hand, surface=surface, plane=_plane(centre), weights=w, obstacles=obstacles
    )
    # Independent answer: the sheet is a plane through centre with normal n toward the
    # camera; a vertex over the sheet closer than 5 cm to it lies margin − h deep behind the
    # face moved the margin toward the camera (h its height in front of the sheet).
    n = -centre / centre.norm()
    h = ((verts - centre) * n).sum(-1)  # (1, 4, V): negative behind the sheet
    expect = torch.relu(w.obstacle_margin - h) * (h.abs() < w.max_depth)
    assert float(expect.sum()) > 0.05  # the hands do straddle the sheet
    assert torch.allclose(with_obs.obstacles, expect.sum(-1), rtol=0.02, atol=1e-3)
    assert torch.equal(plain.obstacles, torch.zeros_like(plain.obstacles))
    assert torch.allclose(with_obs.total, plain.total + w.obstacles * with_obs.obstacles)
    for name in ("penetration", "surface_pull", "table", "self_penetration"):
        assert torch.equal(getattr(with_obs, name), getattr(plain, name))
    off = dataclasses.replace(w, obstacles=0.0)
    zero = grasp_energy(
        H, hand=hand, surface=surface, plane=_plane(centre), weights=off, obstacles=obstacles
    )
    alone = grasp_energy(H, hand=hand, surface=surface, plane=_plane(centre), weights=off)
    assert torch.equal(zero.total, alone.total)


def test_padding_rows_and_scenes_without_obstacles(net, batch):
    config = GuidanceConfig()
    planes = batch["table_plane"]
    pts = sheet(torch.tensor([0.0, 0.0, 0.5]))
    padded = torch.full((2, len(pts) + 10, 3), float("nan"))
    padded[0, : len(pts)] = pts
    surf = guided.obstacle_surface(padded, planes=planes, config=config)
    assert torch.isfinite(surf.points).all() and torch.isfinite(surf.normals).all()
    assert set(map(tuple, surf.points[0].tolist())) == set(map(tuple, pts.tolist()))
    # Scene 1 has none: its one stand-in point lies 10 m below its table.
    below = (surf.points[1] @ planes[1, :3] + planes[1, 3]).max()
    assert float(below) == pytest.approx(-10.0, abs=1e-4)
    assert (
        guided.obstacle_surface(torch.full((2, 5, 3), float("nan")), planes=planes, config=config)
        is None
    )
    with pytest.raises(ValueError, match="obstacle_points"):
        guided.obstacle_surface(pts[None], planes=planes, config=config)  # 1 scene, 2 planes


def _problem(net, batch, config, obstacles=None):
    return guided.guidance_problem(
        points=batch["points"][:1],
        point_labels=batch["point_labels"][:1],
        completion=None,
        table_plane=batch["table_plane"][:1],
        model_plane=None,
        hand=net.hand,
        config=config,
        generator=torch.Generator().manual_seed(0),
        obstacle_points=obstacles,
    )


def _obstacle_energy(H, problem):
    terms = grasp_energy(
        H,
        hand=problem.hand,
        surface=problem.surface,
        plane=problem.plane,
        weights=problem.weights,
        vertex_ids=problem.vertex_ids,
        obstacles=problem.obstacles,
    )
    return terms.obstacles


def test_refinement_takes_the_hands_out_of_an_obstacle(net, batch):
    config = GuidanceConfig()
    H = sample_grasps(
        net,
        batch["points"][:1],
        num_grasps=K,
        config=SamplingConfig(steps=6, guidance=GuidanceConfig(mode="none")),
        generator=torch.Generator().manual_seed(0),
    ).hand
    verts = net.hand.forward_vector(H.reshape(K, 61)).vertices
    obstacle = sheet(verts.reshape(-1, 3).mean(0), half=0.2, spacing=0.005)[None]
    with_obs = _problem(net, batch, config, obstacle)
    without = _problem(net, batch, config)
    assert with_obs.obstacles is not None and without.obstacles is None
    before = _obstacle_energy(H, with_obs)
    assert float(before.sum()) > 0.05
    kept_out = guided.refine(H, problem=with_obs, config=config, normalizer=net.normalizer).hand
    ignored = guided.refine(H, problem=without, config=config, normalizer=net.normalizer).hand
    after = _obstacle_energy(kept_out, with_obs)
    unaware = _obstacle_energy(ignored, with_obs)
    assert float(after.sum()) < 0.5 * float(before.sum())
    assert float(after.sum()) < 0.5 * float(unaware.sum())


def test_sampling_checks_the_obstacle_shape(net, batch):
    with pytest.raises(ValueError, match="obstacle_points"):
        sample_grasps(
            net,
            batch["points"][:1],
            num_grasps=2,
            config=SamplingConfig(steps=2),
            obstacle_points=torch.zeros(2, 10, 3),
        )


def test_generate_grasps_turns_the_obstacles_with_the_view(net, batch, monkeypatch):
    import s2hgrasp.inference as inference

    seen = {}
    real = inference.sample_grasps

    def spy(*args, **kwargs):
        seen["obstacles"] = kwargs["obstacle_points"]
        seen["points"] = args[1]
        return real(*args, **kwargs)

    monkeypatch.setattr(inference, "sample_grasps", spy)
    from scipy.spatial.transform import Rotation

    R = Rotation.from_euler("xyz", [10, -20, 5], degrees=True).as_matrix()
    cloud = batch["points"][0].numpy()
    obstacles = cloud[:50] + np.array([0.2, 0.0, 0.0], dtype=np.float32)
    config = SamplingConfig(steps=2, guidance=GuidanceConfig(mode="none"))
    inference.generate_grasps(
        cloud, net, num=2, config=config, view_rotation=R, obstacle_points=obstacles
    )
    got = seen["obstacles"][0].double().numpy()
    assert np.allclose(got, obstacles @ R.T, atol=1e-6)
    assert np.allclose(seen["points"][0].double().numpy(), cloud @ R.T, atol=1e-6)
    inference.generate_grasps(cloud, net, num=2, config=config, obstacle_points=np.zeros((0, 3)))
    assert seen["obstacles"] is None  # none given: none passed
    with pytest.raises(ValueError, match="obstacle_points"):
        inference.generate_grasps(
            cloud, net, num=2, config=config, obstacle_points=np.zeros((4, 2))
        )
