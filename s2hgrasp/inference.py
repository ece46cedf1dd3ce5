"""Grasps for one scene cloud: the sampling call behind ``scripts/sample.py``.

``generate_grasps(cloud, model, num=K, config=SamplingConfig(...), seed=)`` runs the one
sampling path (``s2hgrasp.sampling.sample_grasps``: the network's sampler, then the physics
guidance and refinement of ``config.guidance``) on one camera-frame cloud and poses the hand
layer the model was built with, so the meshes are those of the hand the model predicts
parameters for. A fixed ``seed`` gives the same grasps for the same cloud (the start noise, any
η > 0 noise and the energy's point subset come from one seeded ``torch.Generator``).
``view_rotation=R`` samples in the frame ``R @ x`` of a levelled camera at the same place
(``s2hgrasp.capture.preprocess.PreparedScene.view_rotation``) and turns the grasps back, so the
result is always in the frame of the cloud given.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from s2hgrasp.hand.params import HAND_DIM, transform_hand_params
from s2hgrasp.sampling import DiffusionGraspModel, SamplingConfig, sample_grasps

__all__ = ["GraspResult", "generate_grasps"]


@dataclasses.dataclass(frozen=True)
class GraspResult:
    """K sampled grasps of one scene, camera frame, metres.

    hand: (K, 61) float32 ``[betas | hand_pose | global_orient | transl]``.
    vertices: (K, V, 3) float32 posed hand meshes; faces: (F, 3) int64, closed.
    joints: (K, 21, 3) float32 (16 MANO joints, then 5 fingertips).
    table_plane: (4,) float32, the plane the network regressed (n·x + d = 0), or None (a
    network without a plane head). steps / eta: the solver settings used (None for a one-pass
    generator). sampling: the resolved settings. guidance_mode: the guidance applied ("none"
    when off, or when the scene had too few object points); refine_steps: refinement steps run;
    nonfinite: (K,) bool, grasps whose refinement met a non-finite energy (the last finite
    sample was kept); energy_before / energy_after: (K,) float energy before and after
    refinement (NaN without guidance); holding: (K,) the holding critic's probability that the
    grasp holds (``guidance.select == "critic"``), or None.
    """

    hand: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    table_plane: np.ndarray | None
    seed: int
    steps: int | None
    eta: float | None
    sampling: SamplingConfig
    guidance_mode: str = "none"
    refine_steps: int = 0
    nonfinite: np.ndarray | None = None
    energy_before: np.ndarray | None = None
    energy_after: np.ndarray | None = None
    holding: np.ndarray | None = None


def _turned(points: torch.Tensor, rot: np.ndarray) -> torch.Tensor:
    """(N, 3) points -> R x, float32. Elementwise, not a BLAS product: the same cloud must give
    the same bits every run."""
    flat = points.double().cpu().numpy()
    return torch.as_tensor((flat[:, None, :] * rot[None]).sum(axis=2), dtype=torch.float32)


def generate_grasps(
    cloud: np.ndarray | torch.Tensor,
    model: nn.Module,
    *,
    num: int = 8,
    config: SamplingConfig | None = None,
    seed: int = 0,
    point_labels: np.ndarray | None = None,
    table_plane: np.ndarray | None = None,
    view_rotation: np.ndarray | None = None,
    obstacle_points: np.ndarray | None = None,
) -> GraspResult:
    """Sample ``num`` grasps for one scene.

    cloud: (N, 3) float camera-frame metres, the model's input cloud (object + table points).
    model: any grasp generator (``s2hgrasp.engine.checkpoint.load_checkpoint(...).model``).
    config: solver, steps, η and guidance (None: ``SamplingConfig()``, guidance on).
    point_labels: (N,) 1 object / 0 table (e.g. from the capture's table segmentation), or None.
    table_plane: (4,) n·x + d = 0, n up (e.g. the capture's RANSAC plane), or None.
    view_rotation: (3, 3) rotation R: sample in the frame ``R @ x`` (the cloud, its table plane)
    and return the grasps (hands, meshes, regressed plane) in the cloud's frame; None: as given.
    obstacle_points: (P, 3) points of the other things on the table near the object (e.g. the
    capture's ``obstacle_cloud``), or None: guidance keeps the hands out of them.
    """
    config = SamplingConfig() if config is None else config
    points = torch.as_tensor(np.asarray(cloud), dtype=torch.float32)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"cloud must be a non-empty (N, 3) array, got {tuple(points.shape)}")
    if num < 1:
        raise ValueError(f"num must be >= 1, got {num}")
    rot = None
    if view_rotation is not None:
        rot = np.asarray(view_rotation, dtype=np.float64)
        if (
            rot.shape != (3, 3)
            or not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6)
            or np.linalg.det(rot) < 0
        ):
            raise ValueError("view_rotation must be a (3, 3) rotation matrix")
        if np.array_equal(rot, np.eye(3)):
            rot = None  # exactly as given: no round trip through the rotation's arithmetic
    obstacles = None
    if obstacle_points is not None:
        obstacles = torch.as_tensor(np.asarray(obstacle_points), dtype=torch.float32)
        if obstacles.ndim != 2 or obstacles.shape[1] != 3:
            raise ValueError(f"obstacle_points must be (P, 3), got {tuple(obstacles.shape)}")
        if len(obstacles) == 0:
            obstacles = None
    if rot is not None:
        points = _turned(points, rot)
        if obstacles is not None:
            obstacles = _turned(obstacles, rot)
        if table_plane is not None:
            tp = np.asarray(table_plane, dtype=np.float64)
            table_plane = np.concatenate([rot @ tp[:3], tp[3:]])
    device = next(model.parameters()).device
    labels = plane = None
    if point_labels is not None:
        labels = torch.as_tensor(np.asarray(point_labels), device=device)[None]
    if table_plane is not None:
        plane = torch.as_tensor(np.asarray(table_plane), dtype=torch.float32, device=device)[None]
    generator = torch.Generator(device=device).manual_seed(int(seed))
    out = sample_grasps(
        model,
        points[None].to(device),
        num_grasps=num,
        config=config,
        generator=generator,
        point_labels=labels,
        table_plane=plane,
        obstacle_points=None if obstacles is None else obstacles[None].to(device),
    )
    H = out.hand[0]  # (K, 61)
    if H.shape != (num, HAND_DIM):
        raise RuntimeError(f"the model returned hands of shape {tuple(H.shape)}")
    stage = getattr(model, "generator", model)  # a two-stage pipeline's second stage
    steps = eta = None
    if isinstance(stage, DiffusionGraspModel):
        d = stage.diffusion_sampling
        steps = d.steps if config.steps is None else int(config.steps)
        eta = d.eta if config.eta is None else float(config.eta)
    hand = model.hand
    dtype = next((t.dtype for t in hand.buffers() if t.is_floating_point()), torch.float32)
    regressed = out.table_plane
    if rot is not None:  # back to the cloud's frame: x = Rᵀ x_level
        back = torch.as_tensor(rot.T, dtype=H.dtype, device=H.device)
        with torch.no_grad():
            H = transform_hand_params(
                H, rotation=back[None], translation=torch.zeros_like(H[:1, :3]), hand=hand
            )
        if regressed is not None:
            n = regressed[..., :3] @ back.to(regressed.dtype).T
            regressed = torch.cat([n, regressed[..., 3:]], dim=-1)
    with torch.no_grad():
        posed = hand.forward_vector(H.to(dtype))
    g = out.guidance

    def np1(x: torch.Tensor | None) -> np.ndarray | None:
        return None if x is None else x[0].detach().float().cpu().numpy()

    return GraspResult(
        hand=H.float().cpu().numpy(),
        vertices=posed.vertices.float().cpu().numpy(),
        faces=hand.faces.cpu().numpy().astype(np.int64),
        joints=posed.joints.float().cpu().numpy(),
        table_plane=np1(regressed),
        seed=int(seed),
        steps=steps,
        eta=eta,
        sampling=config,
        guidance_mode="none" if g is None else (g.mode if bool(g.guided[0]) else "none"),
        refine_steps=0 if g is None else g.refine_steps,
        nonfinite=None if g is None else g.nonfinite[0].cpu().numpy(),
        energy_before=None if g is None else np1(g.energy_before),
        energy_after=None if g is None else np1(g.energy_after),
        holding=None if g is None else np1(g.holding),
    )
