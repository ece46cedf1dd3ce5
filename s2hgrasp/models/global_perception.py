"""Global Perception of S2HGrasp (paper, sec. 3.2): shape completion (GSP) and category (GCP).

GSP follows PCN (Yuan et al. 2018): from the global scene feature F_s an MLP regresses a coarse
cloud, and a folding decoder refines each coarse point into ``grid_size²`` fine points by
deforming a small 2D grid around it (concatenating F_s, the grid coordinates and the coarse
point). Both are supervised by Chamfer distance to the full object surface points; the loss is
``CD(coarse) + CD(fine)``, PCN's sum of both stages with weight 1 (documented choice).

GCP is a classification head over F_s trained with cross-entropy; ``macro_f1`` is the score the
paper reports for it (0.96 on S2HGD).

``TablePlaneHead`` regresses the table plane (n, d) from F_s, used by the plane loss.
Everything is in the model's re-centred frame, metres.
"""

from __future__ import annotations

import dataclasses

import torch
from torch import nn

__all__ = [
    "CompletionOutput",
    "ShapeCompletionHead",
    "CategoryHead",
    "TablePlaneHead",
    "macro_f1",
]


@dataclasses.dataclass
class CompletionOutput:
    """coarse: (B, Nc, 3) float; fine: (B, Nc·g², 3) float; re-centred frame, metres."""

    coarse: torch.Tensor
    fine: torch.Tensor


class ShapeCompletionHead(nn.Module):
    """PCN-style coarse-to-fine completion decoder (GSP).

    in_dim: width of F_s; num_coarse: Nc coarse points; grid_size: g (g² fine points per
    coarse point); grid_scale: half-width in metres of the folding grid; hidden: MLP width;
    coarse_scale: metres per unit of the coarse MLP output (keeps the last layer's outputs
    near unit size for an object of ~10 cm).
    """

    def __init__(
        self,
        *,
        in_dim: int,
        num_coarse: int = 256,
        grid_size: int = 2,
        grid_scale: float = 0.01,
        hidden: int = 512,
        coarse_scale: float = 0.1,
    ) -> None:
        super().__init__()
        self.num_coarse = num_coarse
        self.grid_size = grid_size
        self.coarse_scale = coarse_scale
        self.coarse_mlp = nn.Sequential(
            nn.Linear(in_dim, hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, num_coarse * 3),
        )
        g = torch.linspace(-grid_scale, grid_scale, grid_size)
        grid = torch.stack(torch.meshgrid(g, g, indexing="ij"), dim=-1).reshape(-1, 2)
        self.register_buffer("grid", grid / coarse_scale, persistent=False)  # (g², 2)
        self.fold = nn.Sequential(
            nn.Linear(in_dim + 2 + 3, hidden // 2),
            nn.ReLU(inplace=True),
            nn.Linear(hidden // 2, hidden // 2),
            nn.ReLU(inplace=True),
            nn.Linear(hidden // 2, 3),
        )

    def forward(self, global_feature: torch.Tensor) -> CompletionOutput:
        """global_feature: (B, G) float F_s."""
        B, G = global_feature.shape
        Nc, g2 = self.num_coarse, self.grid_size**2
        coarse_u = self.coarse_mlp(global_feature).view(B, Nc, 3)  # units of coarse_scale
        feat = global_feature[:, None, None, :].expand(B, Nc, g2, G)
        grid = self.grid[None, None].expand(B, Nc, g2, 2)
        centre = coarse_u[:, :, None, :].expand(B, Nc, g2, 3)
        offset = self.fold(torch.cat([feat, grid, centre], dim=-1))  # (B, Nc, g², 3)
        fine_u = (centre + offset).reshape(B, Nc * g2, 3)
        return CompletionOutput(
            coarse=coarse_u * self.coarse_scale, fine=fine_u * self.coarse_scale
        )


class CategoryHead(nn.Module):
    """GCP: F_s (B, G) -> category logits (B, num_categories)."""

    def __init__(self, *, in_dim: int, num_categories: int, hidden: int = 256) -> None:
        super().__init__()
        self.net = nn.Sequential(
            nn.Linear(in_dim, hidden),
            nn.LayerNorm(hidden),
            nn.ReLU(inplace=True),
            nn.Linear(hidden, num_categories),
        )

    def forward(self, global_feature: torch.Tensor) -> torch.Tensor:
        return self.net(global_feature)


class TablePlaneHead(nn.Module):
    """F_s (B, G) -> table plane (B, 4) = [n (unit), d] with n·x + d = 0, re-centred frame.

    d_scale: metres per unit of the raw offset output.
    """

    def __init__(self, *, in_dim: int, hidden: int = 128, d_scale: float = 0.1) -> None:
        super().__init__()
        self.d_scale = d_scale
        self.net = nn.Sequential(
            nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, 4)
        )

    def forward(self, global_feature: torch.Tensor) -> torch.Tensor:
        raw = self.net(global_feature)
        n = nn.functional.normalize(raw[:, :3], dim=-1, eps=1e-8)
        return torch.cat([n, raw[:, 3:] * self.d_scale], dim=-1)


def macro_f1(pred: torch.Tensor, target: torch.Tensor, num_classes: int) -> float:
    """Unweighted mean over classes of F1 = 2·TP / (2·TP + FP + FN).

    pred, target: (N,) long class ids in [0, num_classes). Classes absent from both pred and
    target are left out of the mean (their F1 is undefined), as scikit-learn does with
    ``labels`` restricted to the classes present.
    """
    if pred.shape != target.shape or pred.dim() != 1:
        raise ValueError(f"pred {tuple(pred.shape)} and target {tuple(target.shape)} must be (N,)")
    pred = pred.long().cpu()
    target = target.long().cpu()
    if pred.numel() and (
        min(pred.min(), target.min()) < 0 or max(pred.max(), target.max()) >= num_classes
    ):
        raise ValueError(f"class ids must lie in [0, {num_classes})")
    tp = torch.bincount(target[pred == target], minlength=num_classes).double()
    n_pred = torch.bincount(pred, minlength=num_classes).double()
    n_true = torch.bincount(target, minlength=num_classes).double()
    present = (n_pred + n_true) > 0
    if not present.any():
        raise ValueError("macro_f1 needs at least one sample")
    f1 = 2 * tp[present] / (n_pred[present] + n_true[present])
    return float(f1.mean())
