"""DiffuGrasp denoiser (S2HGrasp, sec. 3.3): predicts the clean, normalized H_0 from H_t.

Queries of a transformer decoder:
- a *parameter token*: a linear embedding of the normalized H_t, plus the timestep embedding;
- with ``use_hand_encoder`` (the paper's design), *hand tokens*: H_t is de-normalized, posed by
  the hand layer, and a PointNet (``HandPointEncoder``) turns a fixed subset of the vertices into
  one token each, plus the timestep embedding. Without it (the ablation, SceneDiffuser-style)
  only the parameter token is decoded.
The decoder self-attends among the queries and cross-attends to the scene tokens (with an MLP
position encoding of their xyz) and the global token F_s. The parameter token's output goes
through an MLP to Ĥ_0 (x0-prediction, the paper's choice). Pre-LayerNorm layers.

The hand layer is given to the constructor (``s2hgrasp.hand.load_hand(...)`` or any module with
``forward_vector(H (B, 61)) -> .vertices (B, V, 3)``); it works in the model's re-centred frame.
"""

from __future__ import annotations

import dataclasses
import math

import torch
from torch import nn

from s2hgrasp.diffusion.normalization import HandNormalizer
from s2hgrasp.hand.params import HAND_DIM
from s2hgrasp.models.hand_encoder import HandPointEncoder, select_vertex_subset
from s2hgrasp.models.scene_encoder import SceneEncoding

__all__ = ["DiffuGraspConfig", "DiffuGraspDenoiser", "timestep_embedding"]


@dataclasses.dataclass
class DiffuGraspConfig:
    """Width and depth of the denoiser; ``hand_vertices``: size of the encoded vertex subset."""

    dim: int = 256
    heads: int = 8
    layers: int = 4
    ff_dim: int = 512
    dropout: float = 0.0
    hand_vertices: int = 64
    length_scale: float = 0.1


def timestep_embedding(
    timesteps: torch.Tensor, dim: int, max_period: float = 10000.0
) -> torch.Tensor:
    """Sinusoidal embedding (Vaswani et al. 2017; DDPM): timesteps (B,) -> (B, dim) float."""
    half = dim // 2
    freqs = torch.exp(
        -math.log(max_period)
        * torch.arange(half, dtype=torch.float32, device=timesteps.device)
        / half
    )
    args = timesteps.float()[:, None] * freqs[None]
    emb = torch.cat([torch.cos(args), torch.sin(args)], dim=-1)
    if dim % 2:
        emb = torch.cat([emb, torch.zeros_like(emb[:, :1])], dim=-1)
    return emb


class DiffuGraspDenoiser(nn.Module):
    """(H_t normalized (B, 61), t (B,), scene encoding) -> Ĥ_0 normalized (B, 61).

    hand: hand layer (see module docstring); normalizer: the 61-vector normalization;
    scene_dim: width C of the scene tokens; global_dim: width of F_s.
    """

    def __init__(
        self,
        *,
        cfg: DiffuGraspConfig,
        hand: nn.Module,
        normalizer: HandNormalizer,
        scene_dim: int,
        global_dim: int,
        use_hand_encoder: bool = True,
    ) -> None:
        super().__init__()
        D = cfg.dim
        self.cfg = cfg
        self.normalizer = normalizer
        self.use_hand_encoder = use_hand_encoder
        self.hand = hand  # shared with the full model; its buffers are not in the state dict
        self.time_mlp = nn.Sequential(nn.Linear(D, D), nn.SiLU(), nn.Linear(D, D))
        self.param_in = nn.Linear(HAND_DIM, D)
        if use_hand_encoder:
            with torch.no_grad():
                rest = hand.forward_vector(
                    torch.zeros(1, HAND_DIM, dtype=torch.float32, device=_device_of(hand))
                ).vertices[0]
            ids = select_vertex_subset(rest.float().cpu(), cfg.hand_vertices)
            self.register_buffer("vertex_ids", ids, persistent=False)
            self.hand_encoder = HandPointEncoder(
                rest_vertices=rest.float().cpu()[ids], dim=D, length_scale=cfg.length_scale
            )
        self.scene_in = nn.Linear(scene_dim, D)
        self.scene_pos = nn.Sequential(nn.Linear(3, D), nn.SiLU(), nn.Linear(D, D))
        self.global_in = nn.Linear(global_dim, D)
        layer = nn.TransformerDecoderLayer(
            d_model=D,
            nhead=cfg.heads,
            dim_feedforward=cfg.ff_dim,
            dropout=cfg.dropout,
            activation="gelu",
            batch_first=True,
            norm_first=True,
        )
        self.decoder = nn.TransformerDecoder(layer, num_layers=cfg.layers)
        self.out = nn.Sequential(
            nn.LayerNorm(D), nn.Linear(D, D), nn.SiLU(), nn.Linear(D, HAND_DIM)
        )

    def memory(self, scene: SceneEncoding) -> torch.Tensor:
        """Cross-attention memory (B, M + 1, D): scene tokens with positions, then F_s."""
        tokens = self.scene_in(scene.tokens) + self.scene_pos(scene.xyz / self.cfg.length_scale)
        return torch.cat([tokens, self.global_in(scene.global_feature).unsqueeze(1)], dim=1)

    def forward(
        self,
        sample: torch.Tensor,
        timesteps: torch.Tensor,
        scene: SceneEncoding | None = None,
        memory: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """sample: (B, 61) normalized H_t; timesteps: (B,) long; scene: its encoding, or the
        precomputed ``memory`` (B, M + 1, D) (sampling reuses it across steps)."""
        if (scene is None) == (memory is None):
            raise ValueError("pass exactly one of scene and memory")
        if memory is None:
            memory = self.memory(scene)
        B = sample.shape[0]
        if memory.shape[0] != B:
            raise ValueError(f"scene batch {memory.shape[0]} != sample batch {B}")
        t_emb = self.time_mlp(timestep_embedding(timesteps, self.cfg.dim))  # (B, D)
        queries = [self.param_in(sample).unsqueeze(1)]
        if self.use_hand_encoder:
            H = self.normalizer.denormalize(sample)
            vertices = self.hand.forward_vector(H.to(self.hand_dtype)).vertices
            subset = vertices[:, self.vertex_ids].to(sample.dtype)  # (B, K, 3)
            queries.append(self.hand_encoder(subset))
        q = torch.cat(queries, dim=1) + t_emb.unsqueeze(1)  # (B, 1 [+ K], D)
        h = self.decoder(q, memory)
        return self.out(h[:, 0])

    @property
    def hand_dtype(self) -> torch.dtype:
        return _dtype_of(self.hand)


def _device_of(module: nn.Module) -> torch.device:
    for t in list(module.buffers()) + list(module.parameters()):
        return t.device
    return torch.device("cpu")


def _dtype_of(module: nn.Module) -> torch.dtype:
    for t in list(module.buffers()) + list(module.parameters()):
        if t.is_floating_point():
            return t.dtype
    return torch.float32
