"""Baselines and ablations of the S2HGrasp paper (sec. 5), built by one small name -> builder
table (no string registry): ``build_arch(arch=..., model=..., baseline=...)``.

| arch | network | paper |
|---|---|---|
| "s2hgrasp" | ``S2HGraspNet`` (``use_global_perception``, ``use_hand_encoder``) | Tables 1, 2, 4 |
| "graspcvae" | ``GraspCVAE``, GraspTTA's CVAE without TTA | Tables 1, 4 |
| "pcn" | ``PCN``, stage 1 of the two-stage pipelines | Table 3 |
| "pcn_gc" | ``TwoStageNet(PCN, GraspCVAE)`` | Table 3 |
| "pcn_dg" | ``TwoStageNet(PCN, S2HGraspNet)``, ``use_global_perception: false`` | Table 3 |

Every network has the training engine's calling convention: ``model(batch) -> losses``
dataclass with a scalar ``total``; the grasp generators implement
``s2hgrasp.sampling.GraspGenerator`` (``hand``, ``input_contract``, ``sample(points,
num_grasps=K, generator=) -> GraspSamples`` in the caller's frame);
``s2hgrasp.sampling.is_grasp_generator`` (False for PCN) tells the engine whether grasp metrics
apply.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any, Literal

import torch
from torch import nn

from s2hgrasp.models.baselines.graspcvae import (
    GraspCVAE,
    GraspCVAEConfig,
    GraspCVAELosses,
    GraspCVAELossWeights,
)
from s2hgrasp.models.baselines.pcn import PCN, PCNConfig, PCNLosses
from s2hgrasp.models.baselines.two_stage import TwoStageNet, two_stage_init_weights
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig, S2HGraspNet

__all__ = [
    "ARCHS",
    "Arch",
    "BaselineConfig",
    "GraspCVAE",
    "GraspCVAEConfig",
    "GraspCVAELossWeights",
    "GraspCVAELosses",
    "PCN",
    "PCNConfig",
    "PCNLosses",
    "TwoStageNet",
    "build_arch",
    "build_from_config",
    "init_weights_for",
]

Arch = Literal["s2hgrasp", "graspcvae", "pcn", "pcn_gc", "pcn_dg"]
ARCHS: tuple[str, ...] = ("s2hgrasp", "graspcvae", "pcn", "pcn_gc", "pcn_dg")


@dataclasses.dataclass
class BaselineConfig:
    """Sizes of the baseline networks (the S2HGrasp / DiffuGrasp part is ``model``)."""

    graspcvae: GraspCVAEConfig = dataclasses.field(default_factory=GraspCVAEConfig)
    pcn: PCNConfig = dataclasses.field(default_factory=PCNConfig)


def _s2hgrasp(model: S2HGraspConfig, baseline: BaselineConfig, hand: nn.Module) -> nn.Module:
    return S2HGraspNet(model, hand)


def _graspcvae(model: S2HGraspConfig, baseline: BaselineConfig, hand: nn.Module) -> nn.Module:
    return GraspCVAE(baseline.graspcvae, hand)


def _pcn(model: S2HGraspConfig, baseline: BaselineConfig, hand: nn.Module | None) -> nn.Module:
    return PCN(baseline.pcn)


def _pcn_gc(model: S2HGraspConfig, baseline: BaselineConfig, hand: nn.Module) -> nn.Module:
    return TwoStageNet(pcn=PCN(baseline.pcn), generator=GraspCVAE(baseline.graspcvae, hand))


def _pcn_dg(model: S2HGraspConfig, baseline: BaselineConfig, hand: nn.Module) -> nn.Module:
    return TwoStageNet(pcn=PCN(baseline.pcn), generator=S2HGraspNet(model, hand))


_BUILDERS: dict[str, Callable[[S2HGraspConfig, BaselineConfig, Any], nn.Module]] = {
    "s2hgrasp": _s2hgrasp,
    "graspcvae": _graspcvae,
    "pcn": _pcn,
    "pcn_gc": _pcn_gc,
    "pcn_dg": _pcn_dg,
}


def build_arch(
    *,
    arch: str,
    model: S2HGraspConfig,
    baseline: BaselineConfig,
    hand: nn.Module | None = None,
) -> nn.Module:
    """The network named ``arch`` (table in the module docstring).

    model: the S2HGrasp / DiffuGrasp config (also names the hand model, ``model.hand_model``);
    baseline: the baseline sizes; hand: the hand layer, default ``load_hand(model.hand_model)``
    (not loaded for "pcn", which needs none).
    """
    if arch not in _BUILDERS:
        raise ValueError(f"unknown arch {arch!r}; choose from {', '.join(ARCHS)}")
    if hand is None and arch != "pcn":
        from s2hgrasp.hand import load_hand

        hand = load_hand(model.hand_model)
    return _BUILDERS[arch](model, baseline, hand)


def build_from_config(cfg: Any, hand: nn.Module | None = None) -> nn.Module:
    """The network of a training config: ``cfg.arch`` (default "s2hgrasp"), ``cfg.model`` and
    ``cfg.baseline`` (default sizes when the config has none)."""
    return build_arch(
        arch=getattr(cfg, "arch", "s2hgrasp"),
        model=cfg.model,
        baseline=getattr(cfg, "baseline", None) or BaselineConfig(),
        hand=hand,
    )


def init_weights_for(
    arch: str, weights: dict[str, torch.Tensor]
) -> tuple[dict[str, torch.Tensor], tuple[str, ...]]:
    """What ``init_from`` copies for ``arch``: (source weights renamed, name prefixes to copy).

    s2hgrasp: the encoder and GSP head of a GSP pre-training checkpoint, as before;
    pcn_gc / pcn_dg: every weight of a PCN checkpoint, into the frozen ``pcn.`` stage.
    Other archs have no initialisation source (ValueError).
    """
    if arch == "s2hgrasp":
        return weights, ("encoder.", "gsp.")
    if arch in ("pcn_gc", "pcn_dg"):
        return two_stage_init_weights(weights), ("pcn.",)
    raise ValueError(f"init_from is not used by arch {arch!r} (only s2hgrasp, pcn_gc, pcn_dg)")
