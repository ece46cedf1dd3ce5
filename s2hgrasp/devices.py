"""``--device auto|cpu|cuda|cuda:N``: the one place a device name becomes a ``torch.device``.

Used by training (one GPU per ``torchrun`` process: ``cuda`` means ``cuda:<LOCAL_RANK>``),
evaluation and grasp synthesis. "auto" picks the GPU when CUDA is available, else the CPU; a
GPU asked for by name on a machine without CUDA is an error, not a silent fall-back to the CPU.
"""

from __future__ import annotations

import torch

__all__ = ["resolve_device"]


def resolve_device(name: str, *, local_rank: int = 0) -> torch.device:
    """``auto``: ``cuda:<local_rank>`` when CUDA is available, else ``cpu``; ``cuda``: the
    local GPU ``cuda:<local_rank>``; ``cpu`` and ``cuda:N`` as named. One-line ValueError for
    anything else, or for a CUDA device without CUDA."""
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} requested but CUDA is not available")
    if name == "cuda":
        return torch.device("cuda", local_rank)
    unknown = ValueError(f"unknown device {name!r} (use auto, cpu, cuda or cuda:N)")
    if name != "cpu" and not name.startswith("cuda:"):
        raise unknown
    try:
        return torch.device(name)
    except RuntimeError:
        raise unknown from None
