"""Grasps for one scene cloud: the sampling call behind ``scripts/sample.py``.

``generate_grasps(cloud, model, num=K, steps=, eta=, seed=)`` runs the network's DDIM sampler
(``S2HGraspNet.sample``, paper sec. 3.3) on one camera-frame cloud and poses the hand layer the
model was built with, so the meshes are those of the hand the model predicts parameters for.
A fixed ``seed`` gives the same grasps for the same cloud (the start noise and any η > 0 noise
come from one seeded ``torch.Generator``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from torch import nn

from s2hgrasp.hand.params import HAND_DIM

__all__ = ["GraspResult", "generate_grasps"]


@dataclasses.dataclass(frozen=True)
class GraspResult:
    """K sampled grasps of one scene, camera frame, metres.

    hand: (K, 61) float32 ``[betas | hand_pose | global_orient | transl]``.
    vertices: (K, V, 3) float32 posed hand meshes; faces: (F, 3) int64, closed.
    joints: (K, 21, 3) float32 (16 MANO joints, then 5 fingertips).
    table_plane: (4,) float32, the plane the network regressed (n·x + d = 0).
    """

    hand: np.ndarray
    vertices: np.ndarray
    faces: np.ndarray
    joints: np.ndarray
    table_plane: np.ndarray
    seed: int
    steps: int
    eta: float


def generate_grasps(
    cloud: np.ndarray | torch.Tensor,
    model: nn.Module,
    *,
    num: int = 8,
    steps: int | None = None,
    eta: float | None = None,
    seed: int = 0,
) -> GraspResult:
    """Sample ``num`` grasps for one scene.

    cloud: (N, 3) float camera-frame metres, the model's input cloud (object + table points).
    model: an ``S2HGraspNet`` (``s2hgrasp.engine.checkpoint.load_checkpoint(...).model``).
    steps / eta: DDIM steps and η; None takes the model config's defaults.
    """
    points = torch.as_tensor(np.asarray(cloud), dtype=torch.float32)
    if points.ndim != 2 or points.shape[1] != 3 or len(points) == 0:
        raise ValueError(f"cloud must be a non-empty (N, 3) array, got {tuple(points.shape)}")
    if num < 1:
        raise ValueError(f"num must be >= 1, got {num}")
    device = next(model.parameters()).device
    diffusion = model.cfg.diffusion
    steps = diffusion.sample_steps if steps is None else int(steps)
    eta = diffusion.eta if eta is None else float(eta)
    generator = torch.Generator(device=device).manual_seed(int(seed))
    out = model.sample(
        points[None].to(device), num_grasps=num, steps=steps, eta=eta, generator=generator
    )
    H = out.hand[0]  # (K, 61)
    if H.shape != (num, HAND_DIM):
        raise RuntimeError(f"the model returned hands of shape {tuple(H.shape)}")
    with torch.no_grad():
        posed = model.hand.forward_vector(H.to(model.hand_dtype))
    return GraspResult(
        hand=H.float().cpu().numpy(),
        vertices=posed.vertices.float().cpu().numpy(),
        faces=model.hand.faces.cpu().numpy().astype(np.int64),
        joints=posed.joints.float().cpu().numpy(),
        table_plane=out.table_plane[0].float().cpu().numpy(),
        seed=int(seed),
        steps=steps,
        eta=eta,
    )
