"""Scene encoder of S2HGrasp: PointNet++ SSG stack + point-transformer block (paper, sec. 3.2).

Input: the single-view scene cloud (object and table points together), already re-centred on
its centroid by the caller (``S2HGraspNet``), in metres. Output: M scene tokens with their xyz
(the cross-attention memory of DiffuGrasp) and one global feature F_s (input of GSP, GCP and the
table-plane head).

Default radii suit a tabletop scene: 2000 points over an object of 5–25 cm on a table patch of
about 40 cm, i.e. roughly 1–1.5 cm point spacing. Level 1 groups 32 points within 4 cm around 512
centres, level 2 groups 32 centres within 8 cm around 128 centres.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

from s2hgrasp.models.pointnet2 import PointTransformerBlock, SetAbstraction

__all__ = ["SceneEncoderConfig", "SceneEncoding", "SceneEncoder"]


@dataclasses.dataclass
class SceneEncoderConfig:
    """Widths, sample counts and radii (metres) of the scene encoder."""

    sa1_samples: int = 512
    sa1_radius: float = 0.04
    sa1_neighbors: int = 32
    sa1_mlp: tuple[int, ...] = (64, 64, 128)
    sa2_samples: int = 128
    sa2_radius: float = 0.08
    sa2_neighbors: int = 32
    sa2_mlp: tuple[int, ...] = (128, 128, 256)
    token_dim: int = 256
    transformer_blocks: int = 1
    transformer_neighbors: int = 16
    global_dim: int = 512


@dataclasses.dataclass
class SceneEncoding:
    """tokens: (B, M, C) scene tokens; xyz: (B, M, 3) their positions (re-centred frame, m);
    global_feature: (B, G) F_s."""

    tokens: torch.Tensor
    xyz: torch.Tensor
    global_feature: torch.Tensor

    def repeat_interleave(self, repeats: int) -> SceneEncoding:
        """Each scene ``repeats`` times in a row (K grasps per scene share one encoding)."""
        return SceneEncoding(
            tokens=self.tokens.repeat_interleave(repeats, dim=0),
            xyz=self.xyz.repeat_interleave(repeats, dim=0),
            global_feature=self.global_feature.repeat_interleave(repeats, dim=0),
        )


class SceneEncoder(nn.Module):
    """points (B, N, 3) re-centred metres -> ``SceneEncoding``."""

    def __init__(self, cfg: SceneEncoderConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.sa1 = SetAbstraction(
            num_samples=cfg.sa1_samples,
            radius=cfg.sa1_radius,
            num_neighbors=cfg.sa1_neighbors,
            in_channels=0,
            mlp=cfg.sa1_mlp,
        )
        self.sa2 = SetAbstraction(
            num_samples=cfg.sa2_samples,
            radius=cfg.sa2_radius,
            num_neighbors=cfg.sa2_neighbors,
            in_channels=self.sa1.out_channels,
            mlp=cfg.sa2_mlp,
        )
        self.to_tokens = nn.Linear(self.sa2.out_channels, cfg.token_dim)
        self.blocks = nn.ModuleList(
            PointTransformerBlock(
                channels=cfg.token_dim,
                num_neighbors=cfg.transformer_neighbors,
                pos_scale=cfg.sa2_radius,
            )
            for _ in range(cfg.transformer_blocks)
        )
        self.norm = nn.LayerNorm(cfg.token_dim)
        self.to_global = nn.Sequential(
            nn.Linear(cfg.token_dim, cfg.global_dim),
            nn.ReLU(inplace=True),
            nn.Linear(cfg.global_dim, cfg.global_dim),
        )

    def forward(self, points: torch.Tensor) -> SceneEncoding:
        """points: (B, N, 3) float, scene cloud re-centred on its centroid, metres."""
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        if points.shape[1] < self.cfg.sa1_samples:
            raise ValueError(
                f"scene encoder needs at least {self.cfg.sa1_samples} points, got {points.shape[1]}"
            )
        l1 = self.sa1(points, None)
        l2 = self.sa2(l1.xyz, l1.features)
        tokens = self.to_tokens(l2.features)  # (B, M, C)
        for block in self.blocks:
            tokens = block(l2.xyz, tokens)
        tokens = self.norm(tokens)
        global_feature = self.to_global(tokens).amax(dim=1)  # (B, G)
        return SceneEncoding(tokens=tokens, xyz=l2.xyz, global_feature=global_feature)
