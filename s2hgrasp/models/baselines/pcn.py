"""PCN (Yuan et al., 3DV 2018): a standalone point completion network, stage 1 of the two-stage
baselines of the S2HGrasp paper (sec. 5, Table 3: "PCN + GC", "PCN + DG").

Encoder: PCN's two-stage PointNet (shared MLP 128-256, max-pool, the pooled feature
concatenated to every point, shared MLP 512-1024, max-pool) -> a 1024-d global feature.
Decoder: the coarse MLP + folding decoder of S2HGrasp's GSP head
(``s2hgrasp.models.global_perception.ShapeCompletionHead``, which itself follows PCN), reused
rather than rewritten. Loss: CD(coarse) + CD(fine), squared Chamfer distance to the complete
object surface points ``object_points_full`` (PCN's CD-L2 sum of both stages, weight 1 each).

Input (``PCNConfig.input``): "scene" (default) encodes the whole single-view cloud, object and
table, as the paper trains PCN on its single-view scene clouds; "object" pools over the object
points only (``point_labels == 1``), the classic PCN setting, and then needs the labels at test
time. Either way the network re-centres on the centroid of the points it encodes and returns
the completion in the caller's camera frame, metres.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, Literal

import torch
from torch import nn

from s2hgrasp.geometry.knn import chamfer_distance
from s2hgrasp.models.baselines.graspcvae import batch_field
from s2hgrasp.models.baselines.pointnet import PointNetEncoder
from s2hgrasp.models.global_perception import CompletionOutput, ShapeCompletionHead

__all__ = ["PCN", "PCNConfig", "PCNLosses"]


@dataclasses.dataclass
class PCNConfig:
    """PCN sizes (stored in every checkpoint); lengths in metres.

    first / second: widths of the two PointNet stages (PCN: 128-256 and 512-1024).
    num_coarse, grid_size, grid_scale: the decoder's coarse points and folding grid
    (fine points = num_coarse · grid_size²).
    """

    input: Literal["scene", "object"] = "scene"
    first: tuple[int, ...] = (128, 256)
    second: tuple[int, ...] = (512, 1024)
    num_coarse: int = 256
    grid_size: int = 2
    grid_scale: float = 0.01


@dataclasses.dataclass
class PCNLosses:
    """total = coarse + fine; each a squared Chamfer distance (m²), batch mean."""

    total: torch.Tensor
    coarse: torch.Tensor
    fine: torch.Tensor


class PCN(nn.Module):
    """points (B, N, 3) camera frame [+ point_labels] -> completed object (B, Nf, 3).
    Not a grasp generator (``s2hgrasp.sampling.is_grasp_generator`` is False)."""

    def __init__(self, cfg: PCNConfig) -> None:
        super().__init__()
        if cfg.input not in ("scene", "object"):
            raise ValueError(f"PCN input must be 'scene' or 'object', got {cfg.input!r}")
        self.cfg = cfg
        self.encoder = PointNetEncoder(first=cfg.first, second=cfg.second)
        self.decoder = ShapeCompletionHead(
            in_dim=self.encoder.out_dim,
            num_coarse=cfg.num_coarse,
            grid_size=cfg.grid_size,
            grid_scale=cfg.grid_scale,
        )

    @property
    def num_fine(self) -> int:
        return self.cfg.num_coarse * self.cfg.grid_size**2

    def _mask(self, points: torch.Tensor, point_labels: torch.Tensor | None) -> torch.Tensor | None:
        if self.cfg.input == "scene":
            return None
        if point_labels is None:
            raise ValueError("PCN with input 'object' needs point_labels (1 object / 0 table)")
        if point_labels.shape != points.shape[:2]:
            raise ValueError(
                f"point_labels must be {tuple(points.shape[:2])}, got {tuple(point_labels.shape)}"
            )
        return point_labels == 1

    def complete(
        self, points: torch.Tensor, *, point_labels: torch.Tensor | None = None
    ) -> CompletionOutput:
        """points: (B, N, 3) float camera-frame metres; point_labels: (B, N) (input "object").

        Returns coarse (B, Nc, 3) and fine (B, Nc·g², 3) points in the camera frame.
        """
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        points = points.float()
        mask = self._mask(points, point_labels)
        if mask is None:
            c = points.mean(dim=1)
        else:
            m = mask.to(points.dtype).unsqueeze(-1)
            c = (points * m).sum(1) / m.sum(1).clamp_min(1.0)  # (B, 3) object centroid
        out = self.decoder(self.encoder(points - c[:, None], mask))
        return CompletionOutput(coarse=out.coarse + c[:, None], fine=out.fine + c[:, None])

    def forward(self, batch: Mapping[str, torch.Tensor] | Any) -> PCNLosses:
        """Training losses; batch fields points (B, N, 3), point_labels (B, N),
        object_points_full (B, M, 3), camera frame."""
        points = batch_field(batch, "points")
        labels = batch_field(batch, "point_labels") if self.cfg.input == "object" else None
        target = batch_field(batch, "object_points_full").float()
        out = self.complete(points, point_labels=labels)
        coarse = chamfer_distance(out.coarse, target).distance.mean()
        fine = chamfer_distance(out.fine, target).distance.mean()
        return PCNLosses(total=coarse + fine, coarse=coarse, fine=fine)
