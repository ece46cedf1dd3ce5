"""PointNet++ set abstraction (SSG) and a point-transformer block, fast on CPU and CUDA.

Follows Qi et al. 2017 (PointNet++, single-scale grouping) and Zhao et al. 2021 (Point
Transformer: vector self-attention with a relative position encoding over kNN neighbourhoods),
as used by S2HGrasp's scene encoder (paper, sec. 3.2). Neighbour search comes from
``s2hgrasp.geometry.knn``.

Two things make the set abstraction cheaper than the common re-implementation without changing
the function it computes:
- the first layer of the shared MLP is linear in ``[f_j, (p_j − c)/r]``, so it is applied to the
  N input points once, and the centre's term subtracted after grouping
  (``W [f_j; (p_j − c)/r] = W_f f_j + W_p p_j / r − W_p c / r``) instead of on S·k grouped rows;
- every layer works channel-last on a flat (rows, C) matrix (``nn.Linear`` + ``BatchNorm1d``),
  so there are no permutes of the large grouped tensor.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from s2hgrasp.geometry.knn import ball_query, farthest_point_sample, gather_points, knn_points

__all__ = ["SetAbstraction", "SetAbstractionOutput", "PointTransformerBlock", "mlp_layers"]


def mlp_layers(
    channels: tuple[int, ...] | list[int], last_activation: bool = True
) -> nn.Sequential:
    """Linear + BatchNorm1d + ReLU layers on (rows, C) inputs: ``channels = (C_in, ..., C_out)``."""
    layers: list[nn.Module] = []
    for i in range(len(channels) - 1):
        last = i == len(channels) - 2
        layers.append(nn.Linear(channels[i], channels[i + 1], bias=last and not last_activation))
        if not last or last_activation:
            layers.append(nn.BatchNorm1d(channels[i + 1]))
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


@dataclasses.dataclass
class SetAbstractionOutput:
    """xyz: (B, S, 3) float sampled centres (same frame as the input); features: (B, S, C_out)."""

    xyz: torch.Tensor
    features: torch.Tensor


class SetAbstraction(nn.Module):
    """One SSG set-abstraction level: FPS centres, ball-query groups, shared MLP, max-pool.

    num_samples: S centres picked by farthest point sampling.
    radius: ball radius in the input's units (metres for the scene encoder).
    num_neighbors: k points per group.
    in_channels: C_in feature channels per input point (0 for xyz only).
    mlp: output widths of the shared MLP, e.g. (64, 64, 128).
    """

    def __init__(
        self,
        *,
        num_samples: int,
        radius: float,
        num_neighbors: int,
        in_channels: int,
        mlp: tuple[int, ...],
    ) -> None:
        super().__init__()
        if len(mlp) < 1:
            raise ValueError("mlp needs at least one layer width")
        self.num_samples = num_samples
        self.radius = radius
        self.num_neighbors = num_neighbors
        self.in_channels = in_channels
        c1 = mlp[0]
        self.lin_xyz = nn.Linear(3, c1, bias=False)
        self.lin_feat = nn.Linear(in_channels, c1, bias=False) if in_channels > 0 else None
        self.bn1 = nn.BatchNorm1d(c1)
        self.rest = mlp_layers((c1, *mlp[1:])) if len(mlp) > 1 else nn.Sequential()
        self.out_channels = mlp[-1]

    def forward(self, xyz: torch.Tensor, features: torch.Tensor | None) -> SetAbstractionOutput:
        """xyz: (B, N, 3) float; features: (B, N, C_in) float or None when C_in == 0."""
        B, N, _ = xyz.shape
        S, k = self.num_samples, self.num_neighbors
        if (features is None) != (self.lin_feat is None):
            raise ValueError(
                f"SetAbstraction built for {self.in_channels} feature channels got "
                f"{'none' if features is None else features.shape[-1]}"
            )
        centre_idx = farthest_point_sample(xyz, S)  # (B, S)
        centres = gather_points(xyz, centre_idx)  # (B, S, 3)
        group_idx = ball_query(centres, xyz, self.radius, k)  # (B, S, k)
        h = self.lin_xyz(xyz / self.radius)  # (B, N, C1)
        if self.lin_feat is not None:
            h = h + self.lin_feat(features)
        grouped = gather_points(h, group_idx)  # (B, S, k, C1)
        grouped = grouped - self.lin_xyz(centres / self.radius).unsqueeze(2)
        C1 = grouped.shape[-1]
        x = torch.relu(self.bn1(grouped.reshape(B * S * k, C1)))
        x = self.rest(x)  # (B*S*k, C_out)
        x = x.view(B, S, k, -1).max(dim=2).values  # (B, S, C_out); indices make backward cheap
        return SetAbstractionOutput(xyz=centres, features=x)


class PointTransformerBlock(nn.Module):
    """Point Transformer layer (Zhao et al. 2021) with a residual around it.

    For each point i and its k nearest neighbours j (in xyz), with ``h_ij = θ₁(p_i − p_j)`` the
    hidden layer of the position encoding and ``δ_ij = θ₂(h_ij)``:
    ``w_ij = softmax_j γ(φ(x_i) − ψ(x_j) + θ₃(h_ij))``, ``y_i = Σ_j w_ij ⊙ (α(x_j) + δ_ij)``;
    output ``x + Linear(y)`` (pre-LayerNorm).

    Two savings keep the vector attention of the original: the relation
    ``φ(x_i) − ψ(x_j) + θ₃(h_ij)`` is formed in C/4 channels (Zhao et al. form it in C and let
    γ's first linear layer reduce it; composing those linear maps gives this reduced form), and
    γ outputs one weight per group of C / groups channels (grouped vector attention, Wu et al.
    2022, Point Transformer V2; ``groups = channels`` is the per-channel form).

    channels: C of the input/output features; num_neighbors: k; groups: weight groups (divides
    C); pos_scale: length (in the xyz units) that relative offsets are divided by before θ₁.
    """

    def __init__(
        self, *, channels: int, num_neighbors: int, pos_scale: float, groups: int = 8
    ) -> None:
        super().__init__()
        C = channels
        if C % groups or C % 4:
            raise ValueError(f"groups ({groups}) and 4 must divide channels ({C})")
        R = C // 4
        self.num_neighbors = num_neighbors
        self.pos_scale = pos_scale
        self.groups = groups
        self.reduced = R
        self.norm = nn.LayerNorm(C)
        self.to_qkv = nn.Linear(C, 2 * R + C)  # φ, ψ (reduced) and α (full width)
        self.pos_hidden = nn.Sequential(nn.Linear(3, R), nn.ReLU(inplace=True))  # θ₁
        self.pos_value = nn.Linear(R, C)  # θ₂
        self.pos_relation = nn.Linear(R, R, bias=False)  # θ₃
        self.attn = nn.Sequential(nn.ReLU(inplace=True), nn.Linear(R, groups))  # γ
        self.lin_out = nn.Linear(C, C)

    def forward(self, xyz: torch.Tensor, features: torch.Tensor) -> torch.Tensor:
        """xyz: (B, M, 3) float; features: (B, M, C) float. Returns (B, M, C)."""
        B, M, C = features.shape
        G, R = self.groups, self.reduced
        k = min(self.num_neighbors, M)
        idx = knn_points(xyz, xyz, k).idx  # (B, M, k)
        q, key, v = self.to_qkv(self.norm(features)).split([R, R, C], dim=-1)
        rel = (xyz.unsqueeze(2) - gather_points(xyz, idx)) / self.pos_scale  # (B, M, k, 3)
        h = self.pos_hidden(rel)  # (B, M, k, R)
        relation = self.pos_relation(h) - gather_points(key.contiguous(), idx) + q.unsqueeze(2)
        w = torch.softmax(self.attn(relation), dim=2)  # (B, M, k, G)
        values = gather_points(v.contiguous(), idx) + self.pos_value(h)  # (B, M, k, C)
        y = (values.view(B, M, k, G, C // G) * w.unsqueeze(-1)).sum(dim=2)  # (B, M, G, C/G)
        return features + self.lin_out(y.reshape(B, M, C))
