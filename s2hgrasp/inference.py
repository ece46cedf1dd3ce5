"""Grasps for one scene cloud: the sampling call behind ``scripts/sample.py``.

``generate_grasps(cloud, model, num=K, config=SamplingConfig(...), seed=)`` runs the one
sampling path (``s2hgrasp.sampling.sample_grasps``: the network's sampler, then the physics
guidance and refinement of ``config.guidance``) on one camera-frame cloud and poses the hand
layer the model was built with, so the meshes are those of the hand the model predicts
parameters for. A fixed ``seed`` gives the same grasps for the same cloud (the start noise, any
η > 0 noise and the energy's point subset come from one seeded ``torch.Generator``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from s2hgrasp.hand.params import HAND_DIM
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


def generate_grasps(
    cloud: np.ndarray | torch.Tensor,
    model: nn.Module,
    *,
    num: int = 8,
    config: SamplingConfig | None = None,
    seed: int = 0,
    point_labels: np.ndarray | None = None,
    table_plane: np.ndarray | None = None,
) -> GraspResult:
    """Sample ``num`` grasps for one scene.

    cloud: (N, 3) float camera-frame metres, the model's input cloud (object + table points).
    model: any grasp generator (``s2hgrasp.engine.checkpoint.load_checkpoint(...).model``).
    config: solver, steps, η and guidance (None: ``SamplingConfig()``, guidance on).
    point_labels: (N,) 1 object / 0 table (e.g. from the capture's table segmentation), or None.
    table_plane: (4,) n·x + d = 0, n up (e.g. the capture's RANSAC plane), or None.
    """
    config = SamplingConfig() if config is None else config
    points = torch.as_tensor(np.asarray(cloud), dtype=torch.float32)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"cloud must be a non-empty (N, 3) array, got {tuple(points.shape)}")
    if num < 1:
        raise ValueError(f"num must be >= 1, got {num}")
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
        table_plane=np1(out.table_plane),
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
