"""Hand point encoder of DiffuGrasp (S2HGrasp, sec. 3.3): hand mesh vertices -> hand tokens.

The noised parameters H_t go through the hand layer; a fixed subset of its vertices (farthest
point sampling on the rest mesh, so the subset covers the whole hand) is encoded by a PointNet:
a shared per-vertex MLP on [posed xyz, rest xyz] (the rest position tells the net *which* vertex
it is looking at, since the mesh topology is fixed), a max-pooled global hand feature, and a
second MLP on [per-vertex, global] giving one token per subset vertex.

Coordinates enter the MLPs divided by ``length_scale`` (metres), so a 10 cm hand spans about
one unit.
"""

from __future__ import annotations

import torch
from torch import nn

from s2hgrasp.geometry.knn import farthest_point_sample

__all__ = ["HandPointEncoder", "select_vertex_subset"]


def select_vertex_subset(rest_vertices: torch.Tensor, num_vertices: int) -> torch.Tensor:
    """Indices (num_vertices,) long of a well-spread vertex subset of a rest hand mesh.

    rest_vertices: (V, 3) float, metres. Deterministic (FPS from vertex 0).
    """
    if rest_vertices.dim() != 2 or rest_vertices.shape[1] != 3:
        raise ValueError(f"rest_vertices must be (V, 3), got {tuple(rest_vertices.shape)}")
    n = min(num_vertices, rest_vertices.shape[0])
    return farthest_point_sample(rest_vertices[None].float(), n)[0]


class HandPointEncoder(nn.Module):
    """PointNet over a fixed vertex subset -> hand tokens (B, K, dim).

    rest_vertices: (K, 3) float rest positions of the subset vertices (metres).
    dim: token width; hidden: per-vertex MLP width; length_scale: metres per input unit.
    """

    def __init__(
        self, *, rest_vertices: torch.Tensor, dim: int, hidden: int = 128, length_scale: float = 0.1
    ) -> None:
        super().__init__()
        self.length_scale = length_scale
        self.register_buffer("rest", rest_vertices.float() / length_scale, persistent=False)
        self.point_mlp = nn.Sequential(
            nn.Linear(6, hidden),
            nn.LayerNorm(hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, hidden),
            nn.ReLU(inplace=True),
        )
        self.token_mlp = nn.Sequential(
            nn.Linear(2 * hidden, dim),
            nn.LayerNorm(dim),
            nn.ReLU(inplace=True),
            nn.Linear(dim, dim),
        )

    def forward(self, vertices: torch.Tensor) -> torch.Tensor:
        """vertices: (B, K, 3) float posed subset vertices (re-centred frame, metres)."""
        B, K, _ = vertices.shape
        if K != self.rest.shape[0]:
            raise ValueError(f"expected {self.rest.shape[0]} subset vertices, got {K}")
        x = torch.cat([vertices / self.length_scale, self.rest.expand(B, K, 3)], dim=-1)
        h = self.point_mlp(x)  # (B, K, hidden)
        g = h.max(dim=1, keepdim=True).values.expand_as(h)  # (B, K, hidden)
        return self.token_mlp(torch.cat([h, g], dim=-1))  # (B, K, dim)
