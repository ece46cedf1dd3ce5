"""The quick metric subset run during training validation (docs/design.md, metrics 1, 4, 6).

For a fixed, evenly spaced subset of validation scenes, sample one grasp per scene with DDIM
and score it against the full object mesh placed in the scene: contact (a hand vertex inside
or within 5 mm of the object), penetration depth and table penetration. The expensive metrics
(penetration volume, simulation displacement, diversity) are left to the full evaluation.
Scenes are sharded over the ranks and the sums reduced, so every rank returns the same numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from torch import nn

from s2hgrasp.engine.distributed import DistEnv, all_reduce_sums
from s2hgrasp.evaluation.scenes import object_meshes
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.metrics import score_grasp
from s2hgrasp.sampling import SamplingConfig, sample_grasps


class QuickGraspMetrics:
    """Validator: ``(model, env) -> {"contact_pct", "penetration_depth_cm", ...}``.

    dataset: the validation ``S2HGDataset``; num_scenes: how many scenes (evenly spaced over
    the set); steps: solver steps of :func:`s2hgrasp.sampling.sample_grasps` (the one sampling
    path, no guidance); seed: the sampling generator's seed (the same grasps for the same
    weights, so curves compare across epochs).
    """

    def __init__(self, dataset: Any, *, num_scenes: int, steps: int, seed: int = 0) -> None:
        n = len(dataset)
        count = min(num_scenes, n)
        self.dataset = dataset
        self.indices = np.unique(np.linspace(0, n - 1, count).round().astype(int)).tolist()
        self.steps = steps
        self.seed = seed
        self._meshes: dict[str, Any] | None = None

    def __call__(self, model: nn.Module, env: DistEnv) -> dict[str, float]:
        mine = self.indices[env.rank :: env.world_size]
        samples = [self.dataset[i] for i in mine]
        if self._meshes is None:
            self._meshes = object_meshes(self.dataset.store, {s.object_id for s in samples})
        sums = {"contact": 0.0, "penetration_depth_cm": 0.0, "table_penetration_cm": 0.0}
        if samples:
            points = torch.stack([s.points for s in samples]).to(env.device)
            gen = torch.Generator(device=env.device).manual_seed(self.seed + env.rank)
            config = SamplingConfig(steps=self.steps, guidance=GuidanceConfig(mode="none"))
            out = sample_grasps(model, points, num_grasps=1, config=config, generator=gen)
            hand = out.hand[:, 0]
            vertices = model.hand.forward_vector(hand.to(model.hand_dtype)).vertices
            faces = model.hand.faces.cpu().numpy()
            for s, v in zip(samples, vertices.double().cpu().numpy(), strict=True):
                m = score_grasp(
                    hand_vertices=v,
                    hand_faces=faces,
                    obj=self._meshes[s.object_id],
                    plane=s.table_plane.numpy(),
                    object_pose=s.object_pose.numpy().astype(np.float64),
                    metrics=("contact", "penetration_depth", "table_penetration"),
                )
                sums["contact"] += float(bool(m.contact))
                sums["penetration_depth_cm"] += float(m.penetration_depth_cm or 0.0)
                sums["table_penetration_cm"] += float(m.table_penetration_cm or 0.0)
        sums["_n"] = float(len(samples))
        sums = all_reduce_sums(sums, env)
        n = max(sums.pop("_n"), 1.0)
        return {
            "contact_pct": 100.0 * sums["contact"] / n,
            "penetration_depth_cm": sums["penetration_depth_cm"] / n,
            "table_penetration_cm": sums["table_penetration_cm"] / n,
        }
