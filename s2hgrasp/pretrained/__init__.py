"""Pretrained checkpoints shipped with the package (model-only, see ``export_checkpoint``).

``s2hgrasp_small_view.pt``: S2HGrasp (DiffuGrasp + Global Perception) trained with
``configs/small_cpu.yaml`` on the ``small`` procedural dataset (View-S2HGD split) with the open
hand; the README's model card gives the data, command and metrics.
"""

from pathlib import Path

SHIPPED_CHECKPOINT = Path(__file__).parent / "s2hgrasp_small_view.pt"
