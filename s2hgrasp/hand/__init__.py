"""Hand models behind one interface: the official MANO (user-supplied) and the shipped open hand.

``load_hand("open")`` or ``load_hand(Path("MANO_RIGHT.pkl"))`` -> :class:`HandLayer`; the
61-vector helpers and the one rigid transform of hand parameters are in
:mod:`s2hgrasp.hand.params`.
"""

from s2hgrasp.hand.layer import HandLayer, HandOutput, hand_model_name, load_hand, open_hand_path
from s2hgrasp.hand.limits import JointLimits
from s2hgrasp.hand.mano_io import HandModelData, HandModelError, read_hand_file
from s2hgrasp.hand.params import (
    HAND_DIM,
    join_hand_params,
    split_hand_params,
    transform_hand_params,
)

__all__ = [
    "HAND_DIM",
    "HandLayer",
    "HandModelData",
    "HandModelError",
    "HandOutput",
    "JointLimits",
    "hand_model_name",
    "join_hand_params",
    "load_hand",
    "open_hand_path",
    "read_hand_file",
    "split_hand_params",
    "transform_hand_params",
]
