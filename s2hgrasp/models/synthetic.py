"""Synthetic batches in the dataset's sample format, for tests and the model benchmark.

Each scene is an ellipsoid object (semi-axes 3–8 cm) resting on the table plane z = 0 of a
world frame, seen by a camera 0.5–0.7 m away at 30–70° elevation (OpenCV camera frame: x right,
y down, z forward). The object points are the camera-facing half of its surface, the table
points a camera-facing disk of radius 0.2 m around it outside the object's footprint; half the
cloud each, as in S2HGD. The hand is a random grasp-like vector placed 6–10 cm from the object
centre. Given a hand layer, the hand is instead laid palm-down over the object instead: its
lowest vertex ``clearance`` above the object's top, its contact vertices centred over the object
(so it touches without penetrating; this uses the open hand's rest frame convention: palm normal
−y, fingers +x). Geometry is plausible, not physical: enough for shapes, speed and overfitting.
"""

from __future__ import annotations

import math

import torch

from s2hgrasp.hand.lbs import axis_angle_to_matrix, matrix_to_axis_angle
from s2hgrasp.models.diffugrasp import DiffuGraspConfig
from s2hgrasp.models.s2hgrasp_net import GlobalPerceptionConfig, S2HGraspConfig
from s2hgrasp.models.scene_encoder import SceneEncoderConfig

__all__ = ["make_synthetic_batch", "tiny_model_config"]


def _look_at(eye: torch.Tensor, target: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """World -> OpenCV camera (R (3, 3), t (3,)) for a camera at ``eye`` looking at ``target``."""
    z = torch.nn.functional.normalize(target - eye, dim=0)
    up = torch.tensor([0.0, 0.0, 1.0], dtype=eye.dtype)
    x = torch.nn.functional.normalize(torch.linalg.cross(z, up), dim=0)
    y = torch.linalg.cross(z, x)  # image y points down (away from world up)
    R = torch.stack([x, y, z])  # rows: camera axes in world coordinates
    return R, -R @ eye


def _pick(n_have: int, n_want: int, generator: torch.Generator) -> torch.Tensor:
    if n_have >= n_want:
        return torch.randperm(n_have, generator=generator)[:n_want]
    return torch.randint(n_have, (n_want,), generator=generator)


def make_synthetic_batch(
    *,
    batch_size: int,
    num_points: int = 2000,
    num_full: int = 1024,
    num_categories: int = 24,
    generator: torch.Generator | None = None,
    device: str | torch.device = "cpu",
    hand: torch.nn.Module | None = None,
    clearance: float = 0.003,
) -> dict[str, torch.Tensor]:
    """A batch dict with the fields the model reads, camera frame, metres.

    hand: optional hand layer (``forward_vector``, ``contact_vertex_ids``) to lay the hand
    palm-down ``clearance`` metres above the object (module docstring).

    Returns {"points": (B, N, 3) float32, "point_labels": (B, N) uint8 (1 object),
    "object_points_full": (B, num_full, 3) float32, "category": (B,) long,
    "hand": (B, 61) float32, "table_plane": (B, 4) float32 (n·x + d = 0, n up)}.
    """
    if batch_size < 1 or num_points < 2:
        raise ValueError("batch_size must be >= 1 and num_points >= 2")
    g = generator if generator is not None else torch.Generator().manual_seed(0)
    n_obj = num_points // 2
    n_tab = num_points - n_obj
    out: dict[str, list[torch.Tensor]] = {
        k: []
        for k in ("points", "point_labels", "object_points_full", "category", "hand", "table_plane")
    }
    for _ in range(batch_size):
        axes = 0.03 + 0.05 * torch.rand(3, generator=g)
        centre = torch.tensor([0.0, 0.0, float(axes[2])])
        # Camera.
        elev = math.radians(30 + 40 * float(torch.rand(1, generator=g)))
        azim = 2 * math.pi * float(torch.rand(1, generator=g))
        dist = 0.5 + 0.2 * float(torch.rand(1, generator=g))
        eye = centre + dist * torch.tensor(
            [math.cos(elev) * math.cos(azim), math.cos(elev) * math.sin(azim), math.sin(elev)]
        )
        R, t = _look_at(eye, centre)
        # Object surface: directions on the unit sphere mapped to the ellipsoid.
        u = torch.nn.functional.normalize(
            torch.randn(8 * max(n_obj, num_full), 3, generator=g), dim=1
        )
        surf = u * axes + centre
        normal = torch.nn.functional.normalize(u / axes, dim=1)
        visible = ((eye - surf) * normal).sum(-1) > 0
        full = surf[_pick(surf.shape[0], num_full, g)]
        vis = surf[visible]
        obj = vis[_pick(vis.shape[0], n_obj, g)]
        # Table disk, outside the footprint, all facing the camera (it is above the table).
        r = 0.2 * torch.rand(8 * n_tab, generator=g).sqrt()
        phi = 2 * math.pi * torch.rand(8 * n_tab, generator=g)
        tab = torch.stack([r * phi.cos(), r * phi.sin(), torch.zeros_like(r)], dim=1)
        outside = (tab[:, 0] / axes[0]) ** 2 + (tab[:, 1] / axes[1]) ** 2 > 1
        tab = tab[outside]
        tab = tab[_pick(tab.shape[0], n_tab, g)]
        pts_w = torch.cat([obj, tab])
        labels = torch.cat([torch.ones(n_obj), torch.zeros(n_tab)]).to(torch.uint8)
        perm = torch.randperm(num_points, generator=g)
        # Hand: random pose near the object, in the world frame, then into the camera frame.
        betas = 0.5 * torch.randn(10, generator=g)
        pose = 0.2 * torch.randn(45, generator=g)
        orient = torch.nn.functional.normalize(torch.randn(3, generator=g), dim=0) * (
            math.pi * float(torch.rand(1, generator=g))
        )
        offset_dir = torch.nn.functional.normalize(
            torch.randn(3, generator=g) + torch.tensor([0.0, 0.0, 1.0]), dim=0
        )
        wrist_w = centre + (0.06 + 0.04 * float(torch.rand(1, generator=g))) * offset_dir
        R_cam = R @ axis_angle_to_matrix(orient[None])[0]
        orient_cam = matrix_to_axis_angle(R_cam[None])[0]
        # Open hand: wrist joint at the origin of the rest frame, so T is the wrist position
        # (up to the β-dependent J0 shift, irrelevant for a synthetic batch).
        transl_cam = R @ wrist_w + t
        n_cam = R @ torch.tensor([0.0, 0.0, 1.0])
        if hand is not None:
            pose = 0.1 * pose
            heading = 2 * math.pi * float(torch.rand(1, generator=g))
            u_w = torch.tensor([math.cos(heading), math.sin(heading), 0.0])
            # Rest frame -> camera: fingers (+x) along a horizontal u, palm normal (−y) down.
            R_cam = R @ torch.stack(
                [
                    u_w,
                    torch.tensor([0.0, 0.0, 1.0]),
                    torch.linalg.cross(u_w, torch.tensor([0.0, 0.0, 1.0])),
                ],
                dim=1,
            )
            orient_cam = matrix_to_axis_angle(R_cam[None])[0]
            H0 = torch.cat([betas, pose, orient_cam, torch.zeros(3)]).float()[None]
            with torch.no_grad():
                v = hand.forward_vector(H0.to(_dtype_of(hand))).vertices[0].float().cpu()
            contact = v[hand.contact_vertex_ids.cpu()]
            centre_cam = R @ centre + t
            top = float(((full @ R.T + t) @ n_cam).max())
            lateral = centre_cam - contact.mean(0)
            lateral = lateral - (lateral @ n_cam) * n_cam
            lift = top + clearance - float((v @ n_cam).min())
            transl_cam = lateral + lift * n_cam
        out["points"].append((pts_w[perm] @ R.T + t).float())
        out["point_labels"].append(labels[perm])
        out["object_points_full"].append((full @ R.T + t).float())
        out["category"].append(torch.randint(num_categories, (), generator=g))
        out["hand"].append(torch.cat([betas, pose, orient_cam, transl_cam]).float())
        out["table_plane"].append(torch.cat([n_cam, (-(n_cam @ t)).reshape(1)]).float())
    return {k: torch.stack(v).to(device) for k, v in out.items()}


def _dtype_of(module: torch.nn.Module) -> torch.dtype:
    for t in module.buffers():
        if t.is_floating_point():
            return t.dtype
    return torch.float32


def tiny_model_config(
    *, denoiser_layers: int = 2, num_categories: int | None = None
) -> S2HGraspConfig:
    """A narrow S2HGrasp config with the default structure, for fast tests (seconds on a CPU).

    num_categories: GCP classes (None: the library default).
    """
    cfg = S2HGraspConfig(
        encoder=SceneEncoderConfig(
            sa1_samples=64,
            sa1_neighbors=16,
            sa1_radius=0.06,
            sa1_mlp=(32, 32, 64),
            sa2_samples=32,
            sa2_neighbors=16,
            sa2_radius=0.12,
            sa2_mlp=(64, 64),
            token_dim=64,
            transformer_neighbors=8,
            global_dim=128,
        ),
        denoiser=DiffuGraspConfig(
            dim=64, heads=4, layers=denoiser_layers, ff_dim=128, hand_vertices=32
        ),
        perception=GlobalPerceptionConfig(num_coarse=64, grid_size=2),
    )
    if num_categories is not None:
        cfg.num_categories = num_categories
    return cfg
