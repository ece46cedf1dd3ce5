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

``output: v`` keeps the x0 interface (the losses, samplers and guidance still receive Ĥ_0) but
reads the head as the velocity v of Salimans & Ho (ICLR 2022):
Ĥ_0 = sqrt(ᾱ_t) H_t − sqrt(1 − ᾱ_t) v̂. At low noise Ĥ_0 is then H_t plus a small correction, a
skip connection the plain head has to learn (the preconditioning of Karras et al., NeurIPS
2022); at high noise it is the head's output. ``x0`` (the default) is the paper's plain head.
``edm`` is that preconditioning sized to the data's spread σ_d (``sigma_data``, normalized
units): with σ² = (1 − ᾱ_t) / ᾱ_t, Ĥ_0 = c_skip H_t / sqrt(ᾱ_t) + c_out F, c_skip = σ_d² / (σ² +
σ_d²), c_out = σ σ_d / sqrt(σ² + σ_d²); ``v`` is the case σ_d = 1 (up to F's sign), which keeps
far more of H_t at mid noise than grasps normalized to a spread of about 0.2 call for.

Sampling cost. ``memory(scene)`` projects the scene once into each layer's cross-attention keys
and values (``SceneMemory``); the forward pass reuses them at every step and for all K grasps
of a scene (a sample batch of B·K rows, scene-major, against a memory of B scenes): the K
copies' queries attend to their scene's keys together, with no repeated memory. The layers are
``nn.TransformerDecoderLayer`` modules (their parameters, names and checkpoints unchanged), run
by ``_decode``: the same pre-LayerNorm arithmetic, with ``scaled_dot_product_attention``, and
in the last layer only for the parameter token, the one row the output head reads;
``forward_reference`` runs ``nn.TransformerDecoder`` itself on a repeated memory, the path the
tests and the benchmark compare against.

The hand layer is given to the constructor (``s2hgrasp.hand.load_hand(...)`` or any module with
``forward_vector(H (B, 61)) -> .vertices (B, V, 3)``); it works in the model's re-centred frame.
"""

from __future__ import annotations

import dataclasses
import math

import torch
import torch.nn.functional as F
from torch import nn

from s2hgrasp.diffusion.normalization import HandNormalizer
from s2hgrasp.hand.params import HAND_DIM
from s2hgrasp.models.hand_encoder import HandPointEncoder, select_vertex_subset
from s2hgrasp.models.scene_encoder import SceneEncoding

__all__ = ["DiffuGraspConfig", "DiffuGraspDenoiser", "SceneMemory", "timestep_embedding"]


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
    output: str = "x0"  # "x0": the head is Ĥ_0; "v": the head is v̂; "edm" (module docstring)
    sigma_data: float = 0.2  # σ_d of output "edm", normalized units


@dataclasses.dataclass
class SceneMemory:
    """What the decoder attends to, for B scenes, projected once per scene.

    tokens: (B, M + 1, D) scene tokens with positions, then F_s.
    keys, values: one (B, heads, M + 1, D / heads) per decoder layer, the cross-attention K, V.
    """

    tokens: torch.Tensor
    keys: tuple[torch.Tensor, ...]
    values: tuple[torch.Tensor, ...]

    @property
    def num_scenes(self) -> int:
        return int(self.tokens.shape[0])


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
    scene_dim: width C of the scene tokens; global_dim: width of F_s; alphas_cumprod: (T,) the
    noise schedule's ᾱ_t, needed by ``cfg.output == "v"``.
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
        alphas_cumprod: torch.Tensor | None = None,
    ) -> None:
        super().__init__()
        if cfg.output not in ("x0", "v", "edm"):
            raise ValueError(f"denoiser output must be x0, v or edm, got {cfg.output!r}")
        if cfg.output != "x0" and alphas_cumprod is None:
            raise ValueError(f"denoiser output {cfg.output} needs the schedule's alphas_cumprod")
        if cfg.output == "edm" and not cfg.sigma_data > 0:
            raise ValueError(f"denoiser sigma_data must be > 0, got {cfg.sigma_data}")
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
        if cfg.output != "x0":  # not saved: rebuilt from the config's schedule
            self.register_buffer(
                "alphas_cumprod", alphas_cumprod.detach().float().clone(), persistent=False
            )

    def _x0(
        self, head: torch.Tensor, sample: torch.Tensor, timesteps: torch.Tensor
    ) -> torch.Tensor:
        """Ĥ_0 from the head's output: itself (x0), or sqrt(ᾱ) H_t − sqrt(1 − ᾱ) v̂ (v)."""
        if self.cfg.output == "x0":
            return head
        a = self.alphas_cumprod[timesteps].to(head.dtype).unsqueeze(-1)
        if self.cfg.output == "v":
            return a.sqrt() * sample - (1 - a).sqrt() * head
        # edm, multiplied through by ᾱ so that ᾱ = 0 (t = T − 1) stays finite.
        s2 = self.cfg.sigma_data**2
        denom = (1 - a) + s2 * a
        return (s2 * a.sqrt() / denom) * sample + (
            self.cfg.sigma_data * (1 - a).sqrt() / denom.sqrt()
        ) * head

    def memory_tokens(self, scene: SceneEncoding) -> torch.Tensor:
        """Cross-attention memory (B, M + 1, D): scene tokens with positions, then F_s."""
        tokens = self.scene_in(scene.tokens) + self.scene_pos(scene.xyz / self.cfg.length_scale)
        return torch.cat([tokens, self.global_in(scene.global_feature).unsqueeze(1)], dim=1)

    def memory(self, scene: SceneEncoding | torch.Tensor) -> SceneMemory:
        """Project B scenes (their encoding, or ``memory_tokens`` (B, M + 1, D)) once for all
        steps and grasps: each layer's cross-attention keys and values."""
        tokens = scene if isinstance(scene, torch.Tensor) else self.memory_tokens(scene)
        B, M, D = tokens.shape
        h = self.cfg.heads
        keys, values = [], []
        for layer in self.decoder.layers:
            attn = layer.multihead_attn
            w, b = attn.in_proj_weight[D:], attn.in_proj_bias[D:]
            kv = F.linear(tokens, w, b).view(B, M, 2, h, D // h)  # (B, M, 2, heads, D/heads)
            keys.append(kv[:, :, 0].transpose(1, 2))
            values.append(kv[:, :, 1].transpose(1, 2))
        return SceneMemory(tokens=tokens, keys=tuple(keys), values=tuple(values))

    def queries(self, sample: torch.Tensor, timesteps: torch.Tensor) -> torch.Tensor:
        """The decoder's queries (B, 1 [+ V], D): parameter token [+ hand tokens] + time."""
        t_emb = self.time_mlp(timestep_embedding(timesteps, self.cfg.dim))  # (B, D)
        queries = [self.param_in(sample).unsqueeze(1)]
        if self.use_hand_encoder:
            H = self.normalizer.denormalize(sample)
            vertices = self.hand.forward_vector(H.to(self.hand_dtype)).vertices
            subset = vertices[:, self.vertex_ids].to(sample.dtype)  # (B, V, 3)
            queries.append(self.hand_encoder(subset))
        return torch.cat(queries, dim=1) + t_emb.unsqueeze(1)

    def forward(
        self,
        sample: torch.Tensor,
        timesteps: torch.Tensor,
        scene: SceneEncoding | None = None,
        memory: SceneMemory | torch.Tensor | None = None,
    ) -> torch.Tensor:
        """sample: (B·K, 61) normalized H_t, scene-major (rows b·K … b·K + K − 1 belong to
        scene b); timesteps: (B·K,) long; scene: the encoding of the B scenes, or their
        precomputed ``memory`` (a ``SceneMemory``, or tokens (B, M + 1, D)), which sampling
        reuses across steps. K ≥ 1 grasps per scene share the scene's keys and values."""
        if (scene is None) == (memory is None):
            raise ValueError("pass exactly one of scene and memory")
        if not isinstance(memory, SceneMemory):
            memory = self.memory(scene if memory is None else memory)
        N, S = sample.shape[0], memory.num_scenes
        if S == 0 or N % S:
            raise ValueError(f"sample batch {N} is not a multiple of the scene batch {S}")
        head = self.out(self._decode(self.queries(sample, timesteps), memory))
        return self._x0(head, sample, timesteps)

    def forward_reference(
        self, sample: torch.Tensor, timesteps: torch.Tensor, memory_tokens: torch.Tensor
    ) -> torch.Tensor:
        """``forward`` through ``nn.TransformerDecoder`` with the memory repeated per grasp
        (the way before ``SceneMemory``): memory_tokens (B, M + 1, D), sample (B·K, 61)."""
        K = sample.shape[0] // memory_tokens.shape[0]
        q = self.queries(sample, timesteps)
        head = self.out(self.decoder(q, memory_tokens.repeat_interleave(K, dim=0))[:, 0])
        return self._x0(head, sample, timesteps)

    def _decode(self, x: torch.Tensor, memory: SceneMemory) -> torch.Tensor:
        """Pre-LayerNorm decoder layers of ``self.decoder``: x (B·K, L, D) -> (B·K, D), the
        parameter token's output. The last layer computes only that token (its self-attention
        still reads the keys and values of all L tokens): the other rows are never read."""
        N, L, D = x.shape
        S = memory.num_scenes
        K, h, dh = N // S, self.cfg.heads, D // self.cfg.heads
        layers = self.decoder.layers
        for i, layer in enumerate(layers):
            last = i == len(layers) - 1
            sa = layer.self_attn
            p_drop = sa.dropout if self.training else 0.0
            y = layer.norm1(x)
            if last:
                q = F.linear(y[:, :1], sa.in_proj_weight[:D], sa.in_proj_bias[:D])
                q = q.view(N, 1, h, dh).transpose(1, 2)  # (N, heads, 1, D/h)
                kv = F.linear(y, sa.in_proj_weight[D:], sa.in_proj_bias[D:])
                k, v = kv.view(N, L, 2, h, dh).permute(2, 0, 3, 1, 4)  # (N, heads, L, D/h)
                x, L = x[:, :1], 1
            else:
                qkv = F.linear(y, sa.in_proj_weight, sa.in_proj_bias)
                q, k, v = qkv.view(N, L, 3, h, dh).permute(2, 0, 3, 1, 4)  # (N, heads, L, D/h)
            a = F.scaled_dot_product_attention(q, k, v, dropout_p=p_drop)
            x = x + layer.dropout1(sa.out_proj(a.transpose(1, 2).reshape(N, L, D)))
            ca = layer.multihead_attn
            p_drop = ca.dropout if self.training else 0.0
            q = F.linear(layer.norm2(x), ca.in_proj_weight[:D], ca.in_proj_bias[:D])
            q = q.view(S, K * L, h, dh).transpose(1, 2)  # (S, heads, K·L, D/h)
            a = F.scaled_dot_product_attention(
                q, memory.keys[i], memory.values[i], dropout_p=p_drop
            )
            x = x + layer.dropout2(ca.out_proj(a.transpose(1, 2).reshape(N, L, D)))
            ff = layer.linear2(layer.dropout(layer.activation(layer.linear1(layer.norm3(x)))))
            x = x + layer.dropout3(ff)
        if self.decoder.norm is not None:
            x = self.decoder.norm(x)
        return x[:, 0]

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
