"""Pretrained checkpoints shipped with the package (model-only, see ``export_checkpoint``).

``s2hgrasp_small_view.pt`` (the default, :data:`SHIPPED_CHECKPOINT`): S2HGrasp (DiffuGrasp +
Global Perception) trained with ``configs/small_cpu.yaml`` sizes on the ``small`` procedural
dataset (View-S2HGD split) with the open hand; one grasp per cloud.

``s2hgrasp_medium_view_edm.pt`` (:data:`EDM_CHECKPOINT`): the same sizes with the edm denoiser
head (``configs/medium/s2hgrasp_view_edm_cams.yaml``), trained on the ``medium_cams`` dataset
(the ``medium`` objects seen by cameras at random distances and elevations); several different
grasps per cloud. Sample it with ``configs/sample/edm_head.yaml``.

``holding_critic_medium.pt`` (:data:`HOLDING_CRITIC`, the default): the holding critic
(``s2hgrasp.guidance.critic``) that ``guidance.select: critic`` ranks candidates with and
``guidance.holding_weight`` refines with, trained by ``scripts/train_critic.py`` on the shipped
model's refined grasps of the ``medium`` dataset's View training scenes (200 objects).
``holding_critic_small.pt`` (:data:`HOLDING_CRITIC_SMALL`): the first one, trained the same way
on the ``small`` dataset (60 objects); kept so that the README's numbers measured with it
reproduce (``guidance.critic=s2hgrasp/pretrained/holding_critic_small.pt``).

The README's model cards give the data, commands and metrics of each.
"""

from pathlib import Path

SHIPPED_CHECKPOINT = Path(__file__).parent / "s2hgrasp_small_view.pt"
EDM_CHECKPOINT = Path(__file__).parent / "s2hgrasp_medium_view_edm.pt"
HOLDING_CRITIC = Path(__file__).parent / "holding_critic_medium.pt"
HOLDING_CRITIC_SMALL = Path(__file__).parent / "holding_critic_small.pt"
