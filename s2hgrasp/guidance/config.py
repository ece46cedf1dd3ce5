"""Settings of physics-guided sampling and test-time refinement (``GuidanceConfig``).

One dataclass, loaded from YAML by ``s2hgrasp.config`` like every other config and written
beside every result (``grasps.json`` of ``scripts/sample.py``, ``summary.json`` of
``scripts/eval.py``). The modes:

- ``"none"``: the generator's own samples.
- ``"guided"``: at each of the last ``last_steps`` denoising steps the x0 prediction Ĥ_0 moves
  one normalised step down the energy gradient (DexGraspAnything, Zhong et al. CVPR 2025, which
  follows the physics-guided diffusion of DiffusionPolicy-style samplers): the gradient of the
  energy of the de-normalised hands w.r.t. the normalised Ĥ_0 is rescaled to the fixed length
  ``scale`` per grasp (so the step does not depend on the energy's units or magnitude), each
  component clipped to ±``clip``. A one-pass generator (GraspCVAE) has no steps to guide: there
  "guided" is "none" (a printed note says so).
- ``"refined"``: "guided" (where there are steps), then ``refine_steps`` Adam steps (learning
  rate ``refine_lr``, normalised units) on energy + ``prior_weight`` · ‖x − x_drawn‖² in the
  normalised 61-vector space (GraspTTA's test-time adaptation, with a prior that keeps the grasp
  near what the model drew). ``clamp_joint_limits`` clamps the final pose to the hand's joint
  limits.

The energy (``s2hgrasp.guidance.energy``) sees only the input cloud: object points (the labelled
ones, or those more than ``object_height`` above the table plane), an estimate of the unseen
back of the object (``object_estimate``: "mirror", the default, reflects the object points
through a vertical plane behind them, ``s2hgrasp.guidance.symmetry``; "completion" adds the
model's completion points instead; "both" adds both), and a table plane (the caller's, a fit to
the labelled table points, or the model's regressed plane).
A scene with fewer than ``min_object_points`` object points is sampled without guidance.

Diversity: ``weights.repulsion`` (0, off, by default) adds a repulsive kernel between the K
grasps of one scene (their wrists, scale ``weights.repulsion_wrist`` = 3 cm, and orientations,
``weights.repulsion_angle`` = 30°; ``s2hgrasp.guidance.energy``) to the energy of both the
guided steps and refinement, e.g. ``sampling.guidance.weights.repulsion=1.0`` on sample.py.
Grasps of different scenes never interact; with the weight 0 nothing changes, bit for bit.
``settle_steps`` then refines the spread hands without it, and ``distinct`` makes ``best_of``
keep candidates that differ before near-copies of those kept (``configs/sample/diverse.yaml``
turns on all three for the default model).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Literal

from s2hgrasp.config import check_one_of
from s2hgrasp.guidance.energy import EnergyWeights

__all__ = [
    "GUIDANCE_MODES",
    "MIRROR_CENTRES",
    "OBJECT_ESTIMATES",
    "SELECTIONS",
    "GuidanceConfig",
    "GuidanceMode",
    "default_energy_weights",
]

GuidanceMode = Literal["none", "guided", "refined"]
GUIDANCE_MODES: tuple[str, ...] = ("none", "guided", "refined")
OBJECT_ESTIMATES: tuple[str, ...] = ("mirror", "completion", "both")
MIRROR_CENTRES: tuple[str, ...] = ("completion", "view", "silhouette")
SELECTIONS: tuple[str, ...] = ("energy", "critic")  # how best_of ranks its candidates


def default_energy_weights() -> EnergyWeights:
    """The energy weights guidance uses by default (tuned on the shipped duck example and a few
    procedural objects rendered the same way, never on a benchmark test split)."""
    return EnergyWeights(
        penetration=1.0,
        surface_pull=30.0,
        table=5.0,
        joint_limits=1.0,
        self_penetration=100.0,
        pull_radius=0.03,
        table_margin=0.002,
        self_distance=0.015,
        max_depth=0.05,
    )


@dataclasses.dataclass
class GuidanceConfig:
    """Physics guidance of sampling (module docstring). Lengths in metres.

    mode: "none", "guided" or "refined". weights: the energy terms' weights and thresholds.
    last_steps: guide only the last this many denoising steps (None or 0: every step).
    scale: length of the per-grasp guidance step on the normalised Ĥ_0 (normalised units: the
    translation's 1.0 is ``diffusion.transl_bound``, 0.25 m by default). clip: per-component
    clamp of that step. refine_steps: Adam steps of refinement; refine_lr: its learning rate
    (normalised units); prior_weight: weight of ‖x − x_drawn‖² (normalised units) in the
    refinement objective. clamp_joint_limits: clamp the refined pose to the joint limits.
    vertex_samples: hand vertices the energy scores (a farthest-point subset ∪ the contact
    zones; 0: all). surface_points: object points kept for the energy (random subset).
    normal_neighbours: k of the normal estimate (observed points' normals face the camera at
    the camera-frame origin). grid_size: cells per side of the energy's nearest-point lookup
    (built once per batch over the object's box; 16 costs an eighth of 32). object_height:
    without labels, points farther than this above the table plane are the object.
    min_object_points: fewer object points than this: that scene is not guided (a warning is
    printed). inside: the inside test of the penetration term, "winding" (the object points'
    winding number; holds better and sinks deeper, at 2–3 times the sampling time) or "nearest"
    (the nearest point's normal); see :func:`s2hgrasp.guidance.energy.object_surface`.
    completion_offset: metres the completion points are moved out along their normals (the same
    function). table_clearance: metres or None; after guidance (and refinement) every hand is
    lifted along the table normal until all its vertices are at least this far above the table
    plane (:func:`s2hgrasp.guidance.guided.lift_above_table`); None leaves hands where they are.
    object_estimate: what stands for the unseen back of the object beside the observed points:
    "mirror" (the observed points reflected through a vertical plane behind them, see
    ``mirror_centre``), "completion" (the model's completion points), or "both".
    mirror_centre: where the mirror plane passes: "view" (the default,
    :func:`s2hgrasp.guidance.symmetry.view_centre`, from the observed points alone),
    "silhouette" (:func:`s2hgrasp.guidance.symmetry.silhouette_centre`, also from the observed
    points: nearer the true centre, but its refined hands held worse; README) or
    "completion" (the centroid of the model's completion, else "view"). The completion's
    centroid is the better centre on views like the training cameras and far the worse on
    others: on captures from cameras the datasets never use (``scripts/score_example.py
    --cameras``) it falls well in front of the object, the mirror then lies before the object's
    own front, and refinement pushes the hands off toward the camera (README, "Captures from
    other cameras").
    best_of: candidates per returned grasp. For K grasps of a scene, ``best_of`` × K are drawn,
    guided and refined together, and the K of least final energy are returned, in the order
    they were drawn (an energy that went non-finite ranks last; a scene guidance could not see
    keeps its first K). A candidate none of whose scored vertices is within ``touch_distance``
    metres of the observed object points ranks after every one that touches, whatever its
    energy (a hand away from the object has almost no energy, and is no grasp; one that touches
    only the mirrored or completed back touches a guess). 1: no selection. Sampling
    costs ``best_of`` times as much. With mode "none" there is no energy to rank by and nothing
    is selected.
    select: how ``best_of`` chooses: "energy" (the least final energy, as above) or "critic"
    (the greatest probability of holding by the learned holding critic,
    :mod:`s2hgrasp.guidance.critic`; the ``touch_distance`` rule applies first either way).
    With "critic" every returned grasp's probability is also reported (``holding`` in
    ``sample.py``'s JSON), ``best_of`` 1 included. critic: the critic's file (None: the
    shipped one, :data:`s2hgrasp.pretrained.HOLDING_CRITIC`).
    distinct: with ``best_of`` > 1, choose different grasps first (greedy non-maximum
    suppression, :func:`s2hgrasp.sampling.keep_best`): the best candidate, then each time the
    best one that is not the same grasp as one already chosen (wrists within 2 cm and
    orientations within 30°, the rule of the per-cloud "distinct" count), the rest by rank
    when none is left. It can only choose among what was drawn: a model whose candidates are
    one grasp needs ``weights.repulsion`` to spread them. False: the best by rank alone.
    settle_steps: with ``weights.repulsion`` > 0 and mode "refined", this many more Adam steps
    after refinement, without the repulsion and with the prior anchored at the spread hands
    (spread, then settle: each hand comes to rest where the repulsion left it instead of where
    the repulsion holds it against the energy); 0, the default, none.
    close_press: metres or None; after refinement each finger and the thumb close (bend at all
    their joints) until they press this far into the energy's object, by at most
    ``close_max_bend`` radians (:func:`s2hgrasp.guidance.guided.close_fingers`); None: off.
    Mode "refined" only; the selection of ``best_of`` ranks the closed hands.
    holding_weight: weight of the holding critic's −log P(held) (the file ``critic``) in the
    refinement objective (:func:`s2hgrasp.guidance.critic.holding_objective`, differentiable in
    the hand through the hand layer); 0, the default, leaves refinement as it is, bit for bit.
    """

    mode: GuidanceMode = "refined"
    weights: EnergyWeights = dataclasses.field(default_factory=default_energy_weights)
    last_steps: int | None = 5
    scale: float = 0.02
    clip: float = 0.02
    refine_steps: int = 30
    refine_lr: float = 0.015
    prior_weight: float = 1.0
    clamp_joint_limits: bool = True
    vertex_samples: int = 256
    surface_points: int = 1024
    normal_neighbours: int = 16
    grid_size: int = 16
    object_height: float = 0.005
    min_object_points: int = 32
    inside: str = "nearest"
    completion_offset: float = 0.0
    table_clearance: float | None = 0.001
    object_estimate: str = "mirror"
    mirror_centre: str = "view"
    best_of: int = 1
    touch_distance: float = 0.005
    select: str = "energy"
    critic: str | None = None
    distinct: bool = False
    settle_steps: int = 0
    close_press: float | None = 0.0015
    close_max_bend: float = 1.0
    holding_weight: float = 0.0

    def validate(self) -> None:
        check_one_of("guidance mode", self.mode, GUIDANCE_MODES)
        if self.last_steps is not None and self.last_steps < 0:
            raise ValueError(f"guidance last_steps must be >= 0, got {self.last_steps}")
        for name in (
            "scale",
            "clip",
            "refine_lr",
            "prior_weight",
            "object_height",
            "touch_distance",
            "holding_weight",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"guidance {name} must be >= 0, got {getattr(self, name)}")
        if isinstance(self.best_of, bool) or not isinstance(self.best_of, int) or self.best_of < 1:
            raise ValueError(f"guidance best_of must be an integer >= 1, got {self.best_of!r}")
        for name in ("refine_steps", "vertex_samples"):
            if getattr(self, name) < 0:
                raise ValueError(f"guidance {name} must be >= 0, got {getattr(self, name)}")
        w = self.weights
        if w.repulsion < 0 or w.repulsion_wrist <= 0 or not 0 < w.repulsion_angle <= math.pi:
            raise ValueError(
                "guidance weights.repulsion must be >= 0, repulsion_wrist > 0 and "
                f"repulsion_angle in (0, π], got {w.repulsion}, {w.repulsion_wrist}, "
                f"{w.repulsion_angle}"
            )
        if w.fingertips < 0 or not 1 <= w.fingertip_count <= 5:
            raise ValueError(
                "guidance weights.fingertips must be >= 0 and fingertip_count in 1..5, got "
                f"{w.fingertips}, {w.fingertip_count}"
            )
        if not (w.obstacles >= 0 and 0 <= w.obstacle_margin < w.max_depth):
            raise ValueError(
                "guidance weights.obstacles must be >= 0 and obstacle_margin in "
                f"[0, max_depth = {w.max_depth}) m, got {w.obstacles}, {w.obstacle_margin}"
            )
        if not 0 <= w.squeeze < w.pull_radius:
            raise ValueError(
                f"guidance weights.squeeze must be in [0, pull_radius = {w.pull_radius}) m, got "
                f"{w.squeeze}"
            )
        if (
            isinstance(self.settle_steps, bool)
            or not isinstance(self.settle_steps, int)
            or self.settle_steps < 0
        ):
            raise ValueError(
                f"guidance settle_steps must be an integer >= 0, got {self.settle_steps!r}"
            )
        if not isinstance(self.distinct, bool):
            raise ValueError(f"guidance distinct must be true or false, got {self.distinct!r}")
        if self.select not in SELECTIONS:
            raise ValueError(
                f"guidance select must be {' or '.join(SELECTIONS)}, got {self.select!r}"
            )
        uses_critic = self.select == "critic" or self.holding_weight > 0
        if uses_critic and self.critic is not None and not Path(self.critic).is_file():
            raise ValueError(f"guidance critic {self.critic}: no such file")
        if self.inside not in ("winding", "both", "nearest"):
            raise ValueError(
                f"guidance inside must be winding, both or nearest, got {self.inside!r}"
            )
        check_one_of("guidance object_estimate", self.object_estimate, OBJECT_ESTIMATES)
        check_one_of("guidance mirror_centre", self.mirror_centre, MIRROR_CENTRES)
        if self.close_press is not None and not 0 <= self.close_press <= 0.01:
            raise ValueError(
                f"guidance close_press must be None or in [0, 0.01] m, got {self.close_press}"
            )
        if not 0 < self.close_max_bend <= math.pi / 2:
            raise ValueError(
                f"guidance close_max_bend must be in (0, π/2] rad, got {self.close_max_bend}"
            )
        if self.table_clearance is not None and not 0 <= self.table_clearance <= 0.05:
            raise ValueError(
                f"guidance table_clearance must be in [0, 0.05] m, got {self.table_clearance}"
            )
        if self.surface_points < 16 or self.min_object_points < 3:
            raise ValueError("guidance surface_points must be >= 16 and min_object_points >= 3")
