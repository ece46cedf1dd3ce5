"""A tiny model, dataset and config with the S2HGrasp calling convention, for engine tests.

The model reads a batch dict (points (B, N, 3), hand (B, 61), category (B,)) and returns a
losses dataclass with a scalar ``total`` and named terms, like the real network. It draws
random noise in every training forward (like the diffusion step), so that resume tests see
whether the RNG states were restored; ``noise: 0`` makes it deterministic (for the DDP check).
Imported by conftest.py and by the torchrun worker script beside it.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import torch
from torch import nn
from torch.utils.data import Dataset

from s2hgrasp.engine.config import DataConfig, OptimConfig, RunConfig, ScheduleConfig


@dataclasses.dataclass
class TinyModelConfig:
    hidden: int = 16
    noise: float = 0.1
    dropout: float = 0.1


@dataclasses.dataclass
class TinyTrainConfig:
    data: DataConfig = dataclasses.field(default_factory=DataConfig)
    model: TinyModelConfig = dataclasses.field(default_factory=TinyModelConfig)
    optim: OptimConfig = dataclasses.field(default_factory=OptimConfig)
    schedule: ScheduleConfig = dataclasses.field(default_factory=ScheduleConfig)
    run: RunConfig = dataclasses.field(default_factory=RunConfig)


@dataclasses.dataclass
class TinyLosses:
    total: torch.Tensor
    param: torch.Tensor
    category: torch.Tensor
    n_points: int  # not a tensor: must not be logged


class TinyNet(nn.Module):
    def __init__(self, cfg: TinyModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.encoder = nn.Sequential(nn.Linear(3, cfg.hidden), nn.ReLU())
        self.head = nn.Sequential(
            nn.Dropout(cfg.dropout), nn.Linear(cfg.hidden + 61, cfg.hidden), nn.ReLU()
        )
        self.out_hand = nn.Linear(cfg.hidden, 61)
        self.out_cat = nn.Linear(cfg.hidden, 4)

    def forward(self, batch: dict[str, torch.Tensor]) -> TinyLosses:
        points, hand = batch["points"], batch["hand"]
        B, N, _ = points.shape
        feat = self.encoder(points).mean(dim=1)  # (B, hidden)
        noisy = hand + self.cfg.noise * torch.randn_like(hand) if self.training else hand
        h = self.head(torch.cat([feat, noisy], dim=-1))
        param = (self.out_hand(h) - hand).abs().mean()
        category = nn.functional.cross_entropy(self.out_cat(h), batch["category"])
        return TinyLosses(total=param + 0.5 * category, param=param, category=category, n_points=N)

    def gsp_losses(self, batch: dict[str, torch.Tensor]) -> TinyLosses:
        """A pre-training stage that trains only the encoder (like GSP pre-training)."""
        feat = self.encoder(batch["points"]).mean(dim=1)
        param = (feat.mean(dim=-1) - batch["points"].norm(dim=-1).mean(dim=-1)).pow(2).mean()
        zero = param.new_zeros(())
        return TinyLosses(total=param, param=param, category=zero, n_points=0)


def build_tiny(cfg: TinyTrainConfig) -> TinyNet:
    torch.manual_seed(1234)  # same initial weights in every process
    return TinyNet(cfg.model)


class TinyDataset(Dataset):
    """Deterministic synthetic samples: points, a 61-vector that depends on them, a category."""

    def __init__(self, n: int, *, n_points: int = 32, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)
        self.points = rng.normal(size=(n, n_points, 3)).astype(np.float32)
        w = rng.normal(size=(3, 61)).astype(np.float32)
        self.hand = np.tanh(4.0 * self.points.mean(axis=1) @ w).astype(np.float32)
        self.category = (self.points[:, :, 0].mean(axis=1) > 0).astype(np.int64) + 2 * (
            self.points[:, :, 1].mean(axis=1) > 0
        ).astype(np.int64)

    def __len__(self) -> int:
        return len(self.points)

    def __getitem__(self, i: int) -> dict:
        return {
            "points": torch.from_numpy(self.points[i]),
            "hand": torch.from_numpy(self.hand[i]),
            "category": int(self.category[i]),
            "object_id": f"obj_{i:04d}",
        }


def tiny_config(out_dir: Path, name: str = "tiny", **sections: dict) -> TinyTrainConfig:
    """A quick config: batch 8, 3 epochs, no progress bar, validation every epoch."""
    cfg = TinyTrainConfig(
        data=DataConfig(batch_size=8, val_batch_size=16),
        optim=OptimConfig(lr=1e-2),
        schedule=ScheduleConfig(epochs=3, milestones=(1, 2)),
        run=RunConfig(
            name=name,
            out_dir=out_dir,
            progress=False,
            log_every_steps=2,
            val_every_epochs=1,
            keep_every_epochs=1,
            val_metric_scenes=0,
        ),
    )
    for section, values in sections.items():
        setattr(cfg, section, dataclasses.replace(getattr(cfg, section), **values))
    return cfg


# Overrides that make the real S2HGrasp network tiny (for tests that drive it end to end).
TINY_MODEL = [
    "model.encoder.sa1_samples=32",
    "model.encoder.sa1_neighbors=8",
    "model.encoder.sa1_mlp=[16,16]",
    "model.encoder.sa2_samples=8",
    "model.encoder.sa2_neighbors=8",
    "model.encoder.sa2_mlp=[32,32]",
    "model.encoder.token_dim=32",
    "model.encoder.global_dim=32",
    "model.encoder.transformer_neighbors=4",
    "model.denoiser.dim=32",
    "model.denoiser.heads=2",
    "model.denoiser.layers=1",
    "model.denoiser.ff_dim=64",
    "model.denoiser.hand_vertices=8",
    "model.perception.num_coarse=16",
]
