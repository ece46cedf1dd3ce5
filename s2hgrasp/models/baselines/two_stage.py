"""Two-stage baselines of the S2HGrasp paper (sec. 5, Table 3): PCN + GC and PCN + DG.

Stage 1, a separately trained PCN (``s2hgrasp.models.baselines.pcn``), completes the
single-view cloud; stage 2, a grasp generator (GraspCVAE, or DiffuGrasp = ``S2HGraspNet`` with
``use_global_perception=False``), is trained and sampled on the completed cloud.

The completed cloud (documented choice): the input scene cloud (object and table points, with
their labels) ∪ the PCN fine points, labelled object. Nothing is filtered, so every cloud of a
batch keeps the same size N + Nf; the generator's hand losses (cmap, penetration) then see the
completion as object points, as S2HGrasp's P^C does. The paper's words, "complete the input
single-view point clouds into full objects with tabletop points", are this union.

The PCN is frozen: its weights come from a PCN checkpoint (``init_from``, names prefixed
``pcn.``: :func:`two_stage_init_weights`), it is kept in eval mode whatever ``train()`` says and
runs without gradients, so only the generator learns. Both stages are saved in the checkpoint.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import torch
from torch import nn

from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.models.baselines.graspcvae import batch_field
from s2hgrasp.models.baselines.pcn import PCN
from s2hgrasp.sampling import GraspSamples, InputContract, SamplingConfig, sample_grasps

__all__ = ["TwoStageNet", "two_stage_init_weights"]

PCN_PREFIX = "pcn."


def two_stage_init_weights(pcn_weights: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """A PCN checkpoint's state dict renamed for a :class:`TwoStageNet` (``pcn.`` prefix)."""
    return {PCN_PREFIX + k: v for k, v in pcn_weights.items()}


class TwoStageNet(nn.Module):
    """Frozen PCN in front of a grasp generator with the common calling convention
    (``generator(batch) -> losses``, ``generator.sample(points, num_grasps=K, ...)``).
    Implements ``s2hgrasp.sampling.GraspGenerator``; ``sample_grasps`` completes the cloud with
    the PCN and samples the second stage on it (guidance sees the PCN completion as object)."""

    def __init__(self, *, pcn: PCN, generator: nn.Module) -> None:
        super().__init__()
        self.pcn = pcn
        self.generator = generator
        for p in self.pcn.parameters():
            p.requires_grad_(False)
        self.pcn.eval()

    @property
    def hand(self) -> nn.Module:
        return self.generator.hand

    @property
    def hand_dtype(self) -> torch.dtype:
        return self.generator.hand_dtype

    @property
    def input_contract(self) -> InputContract:
        """Scene clouds; (B, N) point labels are needed when the PCN encodes the object only."""
        return InputContract(
            num_points=None, needs_point_labels=getattr(self.pcn.cfg, "input", "scene") == "object"
        )

    def train(self, mode: bool = True) -> TwoStageNet:
        super().train(mode)
        self.pcn.eval()  # frozen stage 1
        return self

    @torch.no_grad()
    def completed_cloud(
        self, points: torch.Tensor, point_labels: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """points: (B, N, 3) camera frame; point_labels: (B, N) or None (then the output labels
        mark only the completion as object). Returns (cloud (B, N + Nf, 3), labels (B, N + Nf)
        uint8, completion (B, Nf, 3))."""
        points = points.float()
        completion = self.pcn.complete(points, point_labels=point_labels).fine
        B, N, _ = points.shape
        if point_labels is None:
            point_labels = torch.zeros(B, N, dtype=torch.uint8, device=points.device)
        comp_labels = torch.ones(
            B, completion.shape[1], dtype=point_labels.dtype, device=points.device
        )
        return (
            torch.cat([points, completion], dim=1),
            torch.cat([point_labels, comp_labels], dim=1),
            completion,
        )

    def forward(self, batch: Mapping[str, torch.Tensor] | Any) -> Any:
        """The generator's training losses on the completed clouds (same batch fields as the
        generator needs; points and point_labels are replaced)."""
        points = batch_field(batch, "points")
        labels = batch_field(batch, "point_labels")
        cloud, cloud_labels, _ = self.completed_cloud(points, labels)
        fields = (
            dict(batch)
            if isinstance(batch, Mapping)
            else {f.name: getattr(batch, f.name) for f in dataclasses.fields(batch)}
        )
        fields["points"] = cloud
        fields["point_labels"] = cloud_labels
        return self.generator(fields)

    @torch.no_grad()
    def sample(
        self,
        points: torch.Tensor,
        *,
        num_grasps: int = 1,
        generator: torch.Generator | None = None,
        point_labels: torch.Tensor | None = None,
        steps: int | None = None,
        eta: float | None = None,
    ) -> GraspSamples:
        """points: (B, N, 3) camera frame; point_labels: (B, N), needed when the PCN's input is
        "object". steps / eta: the second stage's diffusion settings (None: its defaults).
        ``sample_grasps`` without guidance. Returns (B, K, 61) grasps and the PCN completion
        (B, Nf, 3)."""
        config = SamplingConfig(steps=steps, eta=eta, guidance=GuidanceConfig(mode="none"))
        return sample_grasps(
            self,
            points,
            num_grasps=num_grasps,
            config=config,
            generator=generator,
            point_labels=point_labels,
        )
