"""One sampling path for every grasp generator: evaluation, capture and the models' ``sample``.

The pieces:

- :class:`GraspGenerator`, the protocol every generating network implements (``S2HGraspNet``,
  ``GraspCVAE``, ``TwoStageNet``; PCN, which only completes clouds, does not): ``hand`` (its hand
  layer), ``input_contract`` (what clouds it takes) and ``sample(points, num_grasps=, generator=,
  point_labels=) -> GraspSamples``. :func:`is_grasp_generator` is the one test of it.
- :class:`GraspSamples`, what every generator returns (camera frame, metres).
- :class:`SamplingConfig`, the one place for sampling defaults: the solver (``"ddim"`` or
  ``"dpmsolver++"``), the steps and η (None: the checkpoint's) and the physics guidance
  (:class:`s2hgrasp.guidance.config.GuidanceConfig`).
- :func:`sample_grasps`, the one sampling function. For a diffusion model (one with the pieces
  of :class:`DiffusionGraspModel`: encode once, one denoising call, the map back to the camera
  frame) the loop lives here, outside the scheduler and the model (the diffusers habit): each
  step the denoiser predicts the normalised Ĥ_0, guidance may correct it
  (:func:`s2hgrasp.guidance.guided.guided_x0`), and the scheduler steps with it. A one-pass
  generator (GraspCVAE) is called through its ``sample``; a two-stage pipeline completes the
  cloud with its PCN and samples its second stage on the completed cloud. Refinement
  (``mode="refined"``) then runs a few Adam steps on the physics energy of the drawn hands
  and closes their fingers onto the object (``GuidanceConfig.close_press``),
  and with any guidance the hands are last lifted clear of the table plane
  (``GuidanceConfig.table_clearance``). With ``guidance.best_of`` = M > 1, M × K candidates
  per scene go through all of that and the K best are returned (:func:`keep_best`): those of
  least final energy, or with ``guidance.select = "critic"`` those the holding critic
  (``s2hgrasp.guidance.critic``) thinks likeliest to hold; with ``guidance.distinct`` the
  choice passes over near-copies of a grasp already kept (:func:`same_grasp`), so that the K
  returned differ.

With ``guidance.mode == "none"`` the result is, seed for seed, the plain DDIM sampler's
(a test keeps the earlier loop as its reference).

What the energy sees is what the network sees, never the true mesh or the annotated grasp:
``s2hgrasp.guidance.guided.guidance_problem`` documents the object points and the table plane.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Literal, Protocol, runtime_checkable

import torch
from torch import nn

from s2hgrasp.config import check_one_of
from s2hgrasp.guidance.config import SELECTIONS, GuidanceConfig
from s2hgrasp.hand.params import HAND_DIM

__all__ = [
    "DiffusionContext",
    "DiffusionGraspModel",
    "DiffusionSampling",
    "GraspGenerator",
    "GraspSamples",
    "GuidanceReport",
    "InputContract",
    "SamplerKind",
    "SamplingConfig",
    "generator_refusal",
    "is_grasp_generator",
    "keep_best",
    "make_step_sampler",
    "same_grasp",
    "sample_grasps",
]

SamplerKind = Literal["ddim", "dpmsolver++"]
SAMPLERS: tuple[str, ...] = ("ddim", "dpmsolver++")


@dataclasses.dataclass
class SamplingConfig:
    """How grasps are drawn: the one place for sampling defaults (YAML-configurable).

    sampler: the diffusion solver ("ddim" or "dpmsolver++"; unused by one-pass generators);
    steps: solver steps (None: the checkpoint's ``diffusion.sample_steps``); eta: DDIM η
    (None: the checkpoint's); guidance: physics guidance and refinement.
    """

    sampler: SamplerKind = "ddim"
    steps: int | None = None
    eta: float | None = None
    guidance: GuidanceConfig = dataclasses.field(default_factory=GuidanceConfig)

    def validate(self) -> None:
        check_one_of("sampler", self.sampler, SAMPLERS)
        if self.steps is not None and self.steps < 1:
            raise ValueError(f"steps must be at least 1, got {self.steps}")
        if self.eta is not None and self.eta < 0:
            raise ValueError(f"eta must be >= 0, got {self.eta}")
        self.guidance.validate()


@dataclasses.dataclass
class GuidanceReport:
    """What guidance did to a batch (B scenes, K grasps each).

    mode: the mode applied ("none", "guided" or "refined"; a one-pass generator asked for
    "guided" reports "none"); guided: (B,) bool, scenes the energy saw (False: too few object
    points, sampled without guidance); refine_steps: Adam steps run (0 without refinement);
    nonfinite: (B, K) bool, grasps whose energy or gradient became non-finite during refinement
    (the last finite sample was kept); energy_before / energy_after: (B, K) total energy of the
    drawn grasp before refinement and of the returned one (equal without refinement);
    distance: (B, K) least distance (m) of the returned hand's scored vertices to the energy's
    observed object points (not its estimate of the unseen back; 0 for a scene guidance did not
    see), or None; holding: (B, K) the holding critic's probability that the returned hand
    holds the object (``GuidanceConfig.select == "critic"``; NaN for a scene guidance did not
    see), or None.
    """

    mode: str
    guided: torch.Tensor
    refine_steps: int
    nonfinite: torch.Tensor
    energy_before: torch.Tensor
    energy_after: torch.Tensor
    distance: torch.Tensor | None = None
    holding: torch.Tensor | None = None


@dataclasses.dataclass
class GraspSamples:
    """What every grasp generator returns, in the caller's (camera) frame, metres.

    hand: (B, K, 61) grasps; table_plane: (B, 4) regressed plane n·x + d = 0, or None (a model
    without a plane head); completion: (B, Nf, 3) the completed object points the grasps were
    generated on (S2HGrasp's GSP, a two-stage pipeline's PCN), or None; category_logits:
    (B, num_categories), or None; guidance: what guidance did (None when it was off).
    """

    hand: torch.Tensor
    table_plane: torch.Tensor | None = None
    completion: torch.Tensor | None = None
    category_logits: torch.Tensor | None = None
    guidance: GuidanceReport | None = None


@dataclasses.dataclass(frozen=True)
class InputContract:
    """The clouds a generator takes. num_points: points per cloud it was trained on (None: not
    fixed by the network; the dataset's is 2000); needs_point_labels: whether ``sample`` needs
    the (B, N) object/table labels (a two-stage pipeline whose PCN encodes the object only)."""

    num_points: int | None = None
    needs_point_labels: bool = False


@runtime_checkable
class GraspGenerator(Protocol):
    """A network that generates grasps (S2HGrasp, GraspCVAE, a two-stage pipeline)."""

    hand: nn.Module

    @property
    def input_contract(self) -> InputContract: ...

    def sample(
        self,
        points: torch.Tensor,
        *,
        num_grasps: int = 1,
        generator: torch.Generator | None = None,
        point_labels: torch.Tensor | None = None,
    ) -> GraspSamples: ...


def is_grasp_generator(model: Any) -> bool:
    """Whether ``model`` generates grasps (implements :class:`GraspGenerator`); False for PCN."""
    return isinstance(model, GraspGenerator)


def generator_refusal(model: nn.Module, cfg: Any = None) -> str | None:
    """Why the model of a checkpoint cannot sample grasps, or None when it can: a phrase that
    completes "checkpoint X is ...".

    cfg: the checkpoint's training config (``arch``, ``stage``): a ``gsp_pretrain`` run trained
    only the encoder and the completion head, so its denoiser is untrained.
    """
    if not is_grasp_generator(model):
        arch = getattr(cfg, "arch", None) or type(model).__name__
        return f"a point-cloud completion network ({arch}); it does not generate grasps"
    if getattr(cfg, "stage", "full") == "gsp_pretrain":
        return (
            "a GSP pre-training run (stage gsp_pretrain: only its encoder and completion head "
            "are trained, its denoiser is not); it does not generate grasps"
        )
    return None


# ---------------------------------------------------------------------------- diffusion pieces


@dataclasses.dataclass
class DiffusionSampling:
    """A diffusion model's schedule and sampling defaults (from its checkpoint's config).

    schedule: ``NoiseSchedule``; steps / eta: default solver steps and η; clip_x0: the clamp of
    the normalised Ĥ_0 (None: none); normalizer: ``HandNormalizer`` of the 61-vector.
    """

    schedule: Any
    steps: int
    eta: float
    clip_x0: float | None
    normalizer: Any


@dataclasses.dataclass
class DiffusionContext:
    """One batch's scene, encoded once: B scenes × K grasps.

    centroid: (B, 3) re-centring offset; memory: the denoiser's scene memory (B scenes,
    shared by each scene's K grasps, whose rows are scene-major); table_plane: (B, 4) camera
    frame or None; completion: (B, Nf, 3) camera frame or None; category_logits: (B, C) or
    None.
    """

    num_scenes: int
    num_grasps: int
    centroid: torch.Tensor
    memory: Any
    table_plane: torch.Tensor | None
    completion: torch.Tensor | None
    category_logits: torch.Tensor | None


@runtime_checkable
class DiffusionGraspModel(Protocol):
    """The pieces :func:`sample_grasps` needs from a diffusion generator (``S2HGraspNet``)."""

    @property
    def diffusion_sampling(self) -> DiffusionSampling: ...

    def sampling_context(self, points: torch.Tensor, *, num_grasps: int) -> DiffusionContext: ...

    def denoise(self, x: torch.Tensor, t: int, context: DiffusionContext) -> torch.Tensor: ...

    def camera_hands(self, x: torch.Tensor, context: DiffusionContext) -> torch.Tensor: ...


def make_step_sampler(kind: str, schedule: Any, *, clip_sample: float | None) -> Any:
    """The solver of ``kind`` over ``schedule`` (``set_timesteps``, ``timesteps``, ``step``)."""
    from s2hgrasp.diffusion.solvers import make_sampler

    check_one_of("sampler", kind, SAMPLERS)
    return make_sampler(kind, schedule, clip_sample=clip_sample)  # type: ignore[arg-type]


def _is_two_stage(model: Any) -> bool:
    return hasattr(model, "completed_cloud") and isinstance(
        getattr(model, "generator", None), nn.Module
    )


# ---------------------------------------------------------------------------- the one path


def sample_grasps(
    model: nn.Module,
    points: torch.Tensor,
    *,
    num_grasps: int,
    config: SamplingConfig,
    generator: torch.Generator | None = None,
    point_labels: torch.Tensor | None = None,
    table_plane: torch.Tensor | None = None,
    obstacle_points: torch.Tensor | None = None,
) -> GraspSamples:
    """K grasps per scene from any :class:`GraspGenerator`, with optional physics guidance.

    points: (B, N, 3) float scene clouds (object + table), camera frame, metres.
    num_grasps: K. config: solver, steps, η and guidance. generator: seeds the start noise (or
    the CVAE latents), η > 0 noise and the energy's point subsampling; the same seed gives the
    same grasps. point_labels: (B, N) 1 object / 0 table, or None (guidance then takes the
    points more than ``guidance.object_height`` above the table plane as the object).
    table_plane: (B, 4) n·x + d = 0, n up (e.g. a capture's RANSAC plane), or None (guidance
    fits one to the labelled table points, else takes the model's regressed plane).
    obstacle_points: (B, P, 3) points of the other things on the table, camera frame (NaN rows
    pad a scene with fewer), or None: guidance keeps the hands out of them; the network never
    sees them. Runs in eval mode (restored afterwards). Returns ``GraspSamples`` (B, K, 61).
    """
    if num_grasps < 1:
        raise ValueError(f"num_grasps must be >= 1, got {num_grasps}")
    if points.dim() != 3 or points.shape[-1] != 3:
        raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
    if point_labels is not None and point_labels.shape != points.shape[:2]:
        raise ValueError(
            f"point_labels must be {tuple(points.shape[:2])}, got {tuple(point_labels.shape)}"
        )
    if table_plane is not None and table_plane.shape != (points.shape[0], 4):
        raise ValueError(
            f"table_plane must be ({points.shape[0]}, 4), got {tuple(table_plane.shape)}"
        )
    if obstacle_points is not None and (
        obstacle_points.dim() != 3
        or obstacle_points.shape[0] != points.shape[0]
        or obstacle_points.shape[-1] != 3
    ):
        raise ValueError(
            f"obstacle_points must be ({points.shape[0]}, P, 3), got {tuple(obstacle_points.shape)}"
        )
    config.validate()
    was_training = model.training
    model.eval()
    try:
        points = points.float()
        if _is_two_stage(model):
            with torch.no_grad():
                cloud, _, completion = model.completed_cloud(points, point_labels)
            out = _sample(
                model.generator,
                net_points=cloud,
                scene_points=points,
                point_labels=point_labels,
                extra_object_points=completion,
                table_plane=table_plane,
                obstacle_points=obstacle_points,
                num_grasps=num_grasps,
                config=config,
                generator=generator,
            )
            return dataclasses.replace(out, completion=completion)
        return _sample(
            model,
            net_points=points,
            scene_points=points,
            point_labels=point_labels,
            extra_object_points=None,
            table_plane=table_plane,
            obstacle_points=obstacle_points,
            num_grasps=num_grasps,
            config=config,
            generator=generator,
        )
    finally:
        model.train(was_training)


def _sample(
    model: nn.Module, *, num_grasps: int, config: SamplingConfig, **inputs: Any
) -> GraspSamples:
    """One network's sampling (:func:`_draw`), then, with ``guidance.best_of`` > 1, the
    ``num_grasps`` best among ``best_of`` × ``num_grasps`` candidates (:func:`keep_best`)."""
    g = config.guidance
    if g.best_of <= 1 or g.mode == "none":
        return _draw(model, num_grasps=num_grasps, config=config, **inputs)
    out = _draw(model, num_grasps=num_grasps * g.best_of, config=config, **inputs)
    same = same_grasp(out.hand, model.hand) if g.distinct else None
    return keep_best(
        out, num_grasps=num_grasps, touch_distance=g.touch_distance, by=g.select, same=same
    )


def same_grasp(
    hand_params: torch.Tensor,
    hand: Any,
    *,
    same_wrist: float | None = None,
    same_angle: float | None = None,
) -> torch.Tensor:
    """(B, M, M) bool: which of each scene's M grasps (B, M, 61) are one grasp by the rule of
    the per-cloud "distinct" count (:mod:`s2hgrasp.metrics.diversity`): wrists (the hand
    layer's J0(β) + T) within ``same_wrist`` (default ``SAME_WRIST``, 2 cm) and orientations
    within ``same_angle`` (default ``SAME_ANGLE``, 30°) of each other. The diagonal is True."""
    from s2hgrasp.guidance.energy import hand_wrists
    from s2hgrasp.hand.lbs import axis_angle_to_matrix
    from s2hgrasp.hand.params import GLOBAL_ORIENT
    from s2hgrasp.metrics.diversity import SAME_ANGLE, SAME_WRIST

    same_wrist = SAME_WRIST if same_wrist is None else same_wrist
    same_angle = SAME_ANGLE if same_angle is None else same_angle
    with torch.no_grad():
        H = hand_params.detach().to(getattr(hand, "dtype", hand_params.dtype))
        wrist = hand_wrists(H, hand).double()
        R = axis_angle_to_matrix(H[..., GLOBAL_ORIENT].double())  # (B, M, 3, 3)
        trace = torch.einsum("bkij,blij->bkl", R, R)  # tr(R_kᵀ R_l) = 1 + 2 cos θ
        cos = ((trace - 1.0) / 2.0).clamp(-1.0, 1.0)
        near = torch.cdist(wrist, wrist) <= same_wrist
        return near & (cos >= math.cos(same_angle))


def keep_best(
    samples: GraspSamples,
    *,
    num_grasps: int,
    touch_distance: float | None = None,
    by: str = "energy",
    same: torch.Tensor | None = None,
) -> GraspSamples:
    """The ``num_grasps`` best grasps of each scene, in their drawn order: by "energy", those of
    the least ``guidance.energy_after``; by "critic", those of the greatest
    ``guidance.holding`` (the holding critic's probability). With ``touch_distance`` (m) and
    the report's ``distance``, grasps farther than that from the object rank after all that
    are not. A non-finite score ranks last; ties keep the earlier grasp, so a scene guidance
    could not see (energy 0 or NaN throughout) keeps its first ``num_grasps``. Without a
    guidance report, the first ``num_grasps``.

    same: (B, M, M) bool or None (:func:`same_grasp`): which candidates are one grasp. Given,
    the choice is greedy non-maximum suppression, as grasp detectors prune their candidates:
    the best candidate first, then each time the best one that is not the same grasp as any
    already chosen; a candidate away from the object (``touch_distance``) is never chosen
    for being different. When no such candidate is left, the rest are the best remaining,
    in rank order. Without a guidance report ``same`` is not used."""
    check_one_of("selection", by, SELECTIONS)
    report = samples.guidance
    B, M = samples.hand.shape[:2]
    if not 1 <= num_grasps <= M:
        raise ValueError(f"num_grasps must be in 1..{M}, got {num_grasps}")
    if report is None:
        keep = torch.arange(num_grasps, device=samples.hand.device).expand(B, num_grasps)
    else:
        if by == "energy":
            key = report.energy_after
        elif report.holding is None:  # guidance saw no scene: no critic scores, keep the first
            key = torch.full_like(report.energy_after, math.nan)
        else:
            key = -report.holding
        key = key.detach().to(samples.hand.device)
        key = torch.where(torch.isfinite(key), key, torch.full_like(key, math.inf))
        order = torch.sort(key, dim=1, stable=True).indices
        if touch_distance is not None and report.distance is not None:
            # a stable sort on "away" after the score sort: touching grasps first, each group
            # in score order
            away = (report.distance.to(key.device) > touch_distance).to(torch.uint8)
            order = order.gather(1, torch.sort(away.gather(1, order), dim=1, stable=True).indices)
        else:
            away = torch.zeros_like(key, dtype=torch.uint8)
        if same is None:
            order = order[:, :num_grasps]
        else:
            order = _distinct_first(order, same.to(order.device), away.bool(), num_grasps)
        keep = torch.sort(order, dim=1).values
    rows = torch.arange(B, device=keep.device)[:, None]
    if report is not None:
        report = dataclasses.replace(
            report,
            nonfinite=report.nonfinite[rows, keep],
            energy_before=report.energy_before[rows, keep],
            energy_after=report.energy_after[rows, keep],
            distance=None if report.distance is None else report.distance[rows, keep],
            holding=None if report.holding is None else report.holding[rows, keep],
        )
    return dataclasses.replace(samples, hand=samples.hand[rows, keep], guidance=report)


def _distinct_first(order: torch.Tensor, same: torch.Tensor, away: torch.Tensor, num: int):
    """Greedy non-maximum suppression (:func:`keep_best`). order: (B, M) candidate ids, best
    first; same: (B, M, M) bool; away: (B, M) bool, candidates that do not touch. Returns
    (B, num) ids in the order chosen."""
    B, M = order.shape
    if same.shape != (B, M, M):
        raise ValueError(f"same must be ({B}, {M}, {M}), got {tuple(same.shape)}")
    rows = torch.arange(B, device=order.device)
    chosen = torch.zeros(B, M, dtype=torch.bool, device=order.device)
    covered = away.clone()  # candidates no longer chosen for being different
    picks = []
    for _ in range(num):
        fresh = (~chosen & ~covered).gather(1, order)  # (B, M) in rank order
        left = (~chosen).gather(1, order)
        first = torch.where(
            fresh.any(dim=1), fresh.byte().argmax(dim=1), left.byte().argmax(dim=1)
        )  # argmax of a 0/1 row: its first 1
        pick = order[rows, first]
        chosen[rows, pick] = True
        covered |= same[rows, pick]
        picks.append(pick)
    return torch.stack(picks, dim=1)


def _draw(
    model: nn.Module,
    *,
    net_points: torch.Tensor,
    scene_points: torch.Tensor,
    point_labels: torch.Tensor | None,
    extra_object_points: torch.Tensor | None,
    table_plane: torch.Tensor | None,
    num_grasps: int,
    config: SamplingConfig,
    generator: torch.Generator | None,
    obstacle_points: torch.Tensor | None = None,
) -> GraspSamples:
    """One network's K draws per scene, guided and refined as ``config.guidance`` says.
    net_points: what the network sees (B, N', 3); scene_points, point_labels,
    extra_object_points: what the energy's object and table come from; obstacle_points: what
    it keeps the hands out of besides."""
    g = config.guidance
    B, K = net_points.shape[0], num_grasps
    diffusion = isinstance(model, DiffusionGraspModel)
    mode = g.mode
    if mode == "guided" and not diffusion:
        print(
            f"note: {type(model).__name__} draws grasps in one pass (no diffusion steps to "
            "guide); guidance 'guided' samples as 'none' (use 'refined' to refine them)"
        )
        mode = "none"
    problem = None
    hand = model.hand
    if diffusion:
        d = model.diffusion_sampling
        with torch.no_grad():
            ctx = model.sampling_context(net_points, num_grasps=K)
        model_plane, model_completion = ctx.table_plane, ctx.completion
        normalizer = d.normalizer
    else:
        with torch.no_grad():
            out = model.sample(net_points, num_grasps=K, generator=generator)
        model_plane, model_completion = out.table_plane, out.completion
        normalizer = getattr(model, "normalizer", None)
    if mode != "none":
        from s2hgrasp.guidance.guided import guidance_problem

        completions = [c for c in (model_completion, extra_object_points) if c is not None]
        problem = guidance_problem(
            points=scene_points,
            point_labels=point_labels,
            completion=torch.cat(completions, dim=1) if completions else None,
            table_plane=table_plane,
            model_plane=model_plane,
            hand=hand,
            config=g,
            generator=generator,
            obstacle_points=obstacle_points,
        )
        if not bool(problem.active.any()):
            problem = None
    if diffusion:
        steps = d.steps if config.steps is None else int(config.steps)
        eta = d.eta if config.eta is None else float(config.eta)
        sampler = make_step_sampler(config.sampler, d.schedule, clip_sample=d.clip_x0)
        sampler.set_timesteps(steps)
        device = net_points.device
        gen_device = generator.device if generator is not None else device
        x = torch.randn(B * K, HAND_DIM, generator=generator, device=gen_device).to(device)
        timesteps = [int(t) for t in sampler.timesteps.tolist()]
        first_guided = len(timesteps) - (g.last_steps or len(timesteps))
        for i, t in enumerate(timesteps):
            with torch.no_grad():
                x0 = model.denoise(x, t, ctx)
            if problem is not None and i >= first_guided:
                from s2hgrasp.guidance.guided import guided_x0

                x0 = guided_x0(
                    x0,
                    to_camera=lambda u: model.camera_hands(u, ctx),
                    problem=problem,
                    config=g,
                    clip=d.clip_x0,
                )
            with torch.no_grad():
                x = sampler.step(
                    model_output=x0, timestep=t, sample=x, eta=eta, generator=generator
                ).prev_sample
        with torch.no_grad():
            H = model.camera_hands(x, ctx)
        out = GraspSamples(
            hand=H,
            table_plane=ctx.table_plane,
            completion=ctx.completion,
            category_logits=ctx.category_logits,
        )
    if problem is None:
        if mode != "none" and g.mode != "none":
            return dataclasses.replace(
                out, guidance=_empty_report(mode="none", B=B, K=K, like=out.hand)
            )
        return out
    from s2hgrasp.guidance.guided import problem_energy, refine

    H = out.hand
    with torch.no_grad():
        before = problem_energy(H, problem=problem)
    steps_run = 0
    nonfinite = torch.zeros(B, K, dtype=torch.bool, device=H.device)
    after = before
    if mode == "refined" and g.refine_steps > 0:
        res = refine(H, problem=problem, config=g, normalizer=normalizer)
        H, nonfinite, after, steps_run = res.hand, res.nonfinite, res.energy_after, res.steps
        before = res.energy_before
        if g.settle_steps > 0 and g.weights.repulsion > 0:
            # Spread, then settle: the spread hands refined again without the repulsion, the
            # prior now anchored where the spread left them; energies from here on are scored
            # without the repulsion.
            alone = dataclasses.replace(g.weights, repulsion=0.0)
            problem = dataclasses.replace(problem, weights=alone)
            settle = dataclasses.replace(g, refine_steps=g.settle_steps, weights=alone)
            res = refine(H, problem=problem, config=settle, normalizer=normalizer)
            H, after = res.hand, res.energy_after
            nonfinite = nonfinite | res.nonfinite
            steps_run += res.steps
    # Closing and the table lift move hands after refinement: their energy is scored once,
    # after both.
    drawn = H
    if mode == "refined" and g.close_press is not None:
        from s2hgrasp.guidance.guided import close_fingers

        H = close_fingers(H, problem=problem, press=g.close_press, max_bend=g.close_max_bend)
    if g.table_clearance is not None:
        from s2hgrasp.guidance.guided import lift_above_table

        H = lift_above_table(H, problem=problem, clearance=g.table_clearance)
    if not torch.equal(H, drawn):
        with torch.no_grad():
            after = problem_energy(H, problem=problem)
    from s2hgrasp.guidance.guided import problem_distance

    distance = problem_distance(H.detach(), problem=problem)
    holding = None
    if g.select == "critic":
        from s2hgrasp.guidance.critic import holding_probability

        holding = holding_probability(H.detach(), problem=problem, critic=g.critic)
    report = GuidanceReport(
        mode=mode,
        guided=problem.active.clone(),
        refine_steps=steps_run,
        nonfinite=nonfinite,
        energy_before=before.detach(),
        energy_after=after.detach(),
        distance=distance,
        holding=holding,
    )
    return dataclasses.replace(out, hand=H.detach(), guidance=report)


def _empty_report(*, mode: str, B: int, K: int, like: torch.Tensor) -> GuidanceReport:
    nan = torch.full((B, K), float("nan"), device=like.device)
    return GuidanceReport(
        mode=mode,
        guided=torch.zeros(B, dtype=torch.bool, device=like.device),
        refine_steps=0,
        nonfinite=torch.zeros(B, K, dtype=torch.bool, device=like.device),
        energy_before=nan,
        energy_after=nan.clone(),
    )
