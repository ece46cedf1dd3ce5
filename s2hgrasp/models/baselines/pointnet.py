"""A plain PointNet point-set encoder (Qi et al. 2017), the backbone of the baselines.

GraspTTA's GraspCVAE (Jiang et al., ICCV 2021) encodes the object cloud and the hand vertices
with PointNet; PCN (Yuan et al. 2018) uses a two-stage variant (per-point features, max-pool,
concatenate the pooled feature back to every point, a second shared MLP, max-pool again).
Both are here, with an optional validity mask so that a subset of the cloud (the object part
of a scene) can be pooled without changing tensor shapes.

Shared MLPs are ``nn.Linear`` on channel-last (B, N, C) tensors with LayerNorm (no BatchNorm:
statistics that depend on the batch would make a frozen PCN inside a two-stage pipeline change
with ``train()``, and sampling results depend on the batch composition).
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["PointNetEncoder", "masked_max", "point_mlp"]


def point_mlp(channels: tuple[int, ...], *, last_activation: bool = True) -> nn.Sequential:
    """Shared per-point MLP on (B, N, C): Linear + LayerNorm + ReLU, ``channels = (C_in, …)``."""
    layers: list[nn.Module] = []
    for i in range(len(channels) - 1):
        layers.append(nn.Linear(channels[i], channels[i + 1]))
        if i < len(channels) - 2 or last_activation:
            layers.append(nn.LayerNorm(channels[i + 1]))
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


def masked_max(features: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Max over points. features: (B, N, C); mask: (B, N) bool valid points or None.

    A cloud whose mask is all False pools to zeros (instead of −inf).
    """
    if mask is None:
        return features.amax(dim=1)
    neg = torch.finfo(features.dtype).min
    pooled = features.masked_fill(~mask.unsqueeze(-1), neg).amax(dim=1)
    return torch.where(mask.any(dim=1, keepdim=True), pooled, torch.zeros_like(pooled))


class PointNetEncoder(nn.Module):
    """points (B, N, 3) [+ mask] -> global feature (B, out_dim).

    first: widths of the first shared MLP (after the 3 input coordinates);
    second: widths of the second shared MLP (PCN style, on [per-point, pooled]); empty for
    the single-stage PointNet. length_scale: metres per input unit (a 10 cm object spans ~1).
    """

    def __init__(
        self,
        *,
        first: tuple[int, ...] = (64, 128, 256),
        second: tuple[int, ...] = (),
        length_scale: float = 0.1,
    ) -> None:
        super().__init__()
        if not first:
            raise ValueError("PointNetEncoder needs at least one layer in 'first'")
        self.length_scale = length_scale
        self.first = point_mlp((3, *first), last_activation=bool(second))
        self.second = point_mlp((2 * first[-1], *second), last_activation=False) if second else None
        self.out_dim = second[-1] if second else first[-1]

    def forward(self, points: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """points: (B, N, 3) float metres (already centred by the caller); mask: (B, N) bool."""
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        h = self.first(points / self.length_scale)  # (B, N, C1)
        g = masked_max(h, mask)  # (B, C1)
        if self.second is None:
            return g
        h = torch.cat([h, g.unsqueeze(1).expand_as(h)], dim=-1)  # (B, N, 2·C1)
        return masked_max(self.second(h), mask)
