"""Guided denoising steps and test-time refinement on the physics energy of sampled hands.

Used by :func:`s2hgrasp.sampling.sample_grasps`; the settings are
:class:`s2hgrasp.guidance.config.GuidanceConfig`, the energy ``s2hgrasp.guidance.energy``.

- :func:`guidance_problem`: what the energy sees for a batch of B scenes, from the input cloud
  only (never the true mesh or the annotated grasp):
  the table plane is the caller's (a capture's RANSAC plane), else a least-squares fit to the
  labelled table points (0 labels; at least ``min_object_points`` of them), else the model's
  regressed plane. The fit comes before the regressed plane because, on the shipped example,
  the small model's regressed plane is off by about a centimetre at the object while the
  fit is exact to the sensor noise; both are input-only.
  The object points are the labelled object points (1 labels), or without labels the points
  more than ``object_height`` above that plane, ∪ an estimate of the unseen back
  (``GuidanceConfig.object_estimate``): those points mirrored through a vertical plane behind
  them (``s2hgrasp.guidance.symmetry``; the plane passes through ``view_centre`` of the observed
  points, or with ``mirror_centre="completion"`` through the centroid of the model's completion
  points above the plane when there are any), and/or the completion points themselves
  (S2HGrasp's GSP, a two-stage pipeline's PCN). They are subsampled (or repeated) to one
  size per batch, at most ``surface_points``, with a generator seeded from the sampling
  generator's seed (so guidance does not shift the sampling's random stream), and given normals
  (``object_surface``). A scene with fewer than ``min_object_points`` observed object points,
  or without a plane, is inactive: its energy is 0 and its grasps are left as drawn (a warning
  is printed). The other things on the table near the object (``obstacle_points``, which
  ``s2hgrasp.capture.preprocess`` keeps) become a second surface (:func:`obstacle_surface`)
  the energy keeps hands out of.
- :func:`guided_x0`: one normalised gradient step on a denoiser's Ĥ_0.
- :func:`refine`: Adam on energy + prior; non-finite values keep the last finite sample.

Both see the K grasps of a scene together, so the energy's optional repulsion between them
(``EnergyWeights.repulsion``, off by default) acts in the guided steps and in refinement.

Everything is batched over scenes and grasps; nothing loops over vertices or points.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import weakref
from collections.abc import Callable
from typing import Any

import torch
from torch import Tensor

from s2hgrasp.geometry.knn import farthest_point_sample, knn_points
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.guidance.energy import (
    EnergyWeights,
    ObjectSurface,
    _nearest,
    _penetration,
    grasp_energy,
    object_surface,
    pull_vertex_ids,
)
from s2hgrasp.guidance.symmetry import mirror_points, silhouette_centre
from s2hgrasp.hand.params import BETAS, HAND_DIM, HAND_POSE, TRANSL

__all__ = [
    "GuidanceProblem",
    "RefineResult",
    "fit_plane",
    "lift_above_table",
    "guidance_problem",
    "guided_x0",
    "energy_vertex_ids",
    "obstacle_surface",
    "problem_distance",
    "problem_energy",
    "refine",
]


@dataclasses.dataclass
class GuidanceProblem:
    """The energy of one batch. surface: B scenes' object points and normals; plane: (B, 4)
    n·x + d = 0, n unit and up; active: (B,) bool, scenes the energy applies to; hand: the hand
    layer; weights: the energy weights; vertex_ids: (V',) scored vertices or None (all);
    observed: (B, M) bool or None, which of ``surface.points`` the camera saw (the others stand
    for the unseen back: mirror or completion); None: all of them. obstacles: the other things
    on the table (points with normals facing the camera), or None."""

    surface: ObjectSurface
    plane: Tensor
    active: Tensor
    hand: Any
    weights: EnergyWeights
    vertex_ids: Tensor | None
    observed: Tensor | None = None
    obstacles: ObjectSurface | None = None


def fit_plane(points: Tensor) -> Tensor:
    """Least-squares plane of (n, 3) points: (4,) [n, d], n·x + d = 0, |n| = 1, oriented so that
    the camera (the origin of the camera frame, which sees the table's top) is on the + side."""
    c = points.mean(dim=0)
    _, _, vh = torch.linalg.svd((points - c).double(), full_matrices=False)
    n = vh[-1].to(points.dtype)
    d = -(n * c).sum()
    if d < 0:
        n, d = -n, -d
    return torch.cat([n, d.reshape(1)])


def _warn(msg: str) -> None:
    print(f"warning: {msg}", file=sys.stderr)


def _subset_generator(generator: torch.Generator | None, device: torch.device) -> torch.Generator:
    seed = 0 if generator is None else int(generator.initial_seed())
    gen_device = generator.device if generator is not None else device
    return torch.Generator(device=gen_device).manual_seed((seed * 31 + 7) % 2**63)


def guidance_problem(
    *,
    points: Tensor,
    point_labels: Tensor | None,
    completion: Tensor | None,
    table_plane: Tensor | None,
    model_plane: Tensor | None,
    hand: Any,
    config: GuidanceConfig,
    generator: torch.Generator | None = None,
    obstacle_points: Tensor | None = None,
) -> GuidanceProblem:
    """What the energy sees (module docstring).

    points: (B, N, 3) the scene clouds, camera frame; point_labels: (B, N) 1 object / 0 table, or
    None; completion: (B, Nf, 3) completed object points, or None; table_plane: (B, 4) given
    plane or None; model_plane: (B, 4) the model's regressed plane or None; hand: the hand layer;
    obstacle_points: (B, P, 3) points of the other things on the table (rows of NaN pad a
    scene with fewer), or None.
    """
    B, N, _ = points.shape
    device = points.device
    points = points.detach().float()
    planes = torch.zeros(B, 4, device=device)
    active = torch.ones(B, dtype=torch.bool, device=device)
    objects: list[Tensor] = []
    observed: list[int] = []  # per scene: the first this many object points were seen
    for b in range(B):  # scenes differ in their numbers of object and table points
        if table_plane is not None:
            plane = table_plane[b].float()
        elif (
            point_labels is not None
            and int((point_labels[b] == 0).sum()) >= config.min_object_points
        ):
            plane = fit_plane(points[b][point_labels[b] == 0])
        elif model_plane is not None:
            plane = model_plane[b].float()
        else:
            plane = None
        if plane is None:
            _warn(f"scene {b}: no table plane (no labels, none given, none regressed); not guided")
            active[b] = False
            objects.append(points[b, :3])
            observed.append(3)
            continue
        plane = torch.cat(
            [
                plane[:3] / plane[:3].norm().clamp_min(1e-12),
                plane[3:] / plane[:3].norm().clamp_min(1e-12),
            ]
        )
        planes[b] = plane
        if point_labels is not None:
            obj = points[b][point_labels[b] == 1]
        else:
            obj = points[b][points[b] @ plane[:3] + plane[3] > config.object_height]
        if len(obj) < config.min_object_points:
            _warn(
                f"scene {b}: {len(obj)} object points (< {config.min_object_points}); "
                "sampled without guidance"
            )
            active[b] = False
            objects.append(points[b, :3] if len(obj) < 3 else obj)
            observed.append(len(objects[-1]))
            continue
        observed.append(len(obj))
        comp = None
        if completion is not None:
            comp = completion[b].detach().float()
            comp = comp[comp @ plane[:3] + plane[3] > 0]
            if len(comp) == 0:
                comp = None
        back = []
        if config.object_estimate in ("mirror", "both"):
            use_comp = comp is not None and config.mirror_centre == "completion"
            centre = comp.mean(0) if use_comp else None
            try:
                if config.mirror_centre == "silhouette":
                    centre = silhouette_centre(obj, plane)
                back.append(mirror_points(obj, plane=plane, centre=centre))
            except ValueError as err:  # a camera straight above the object: no mirror plane
                _warn(f"scene {b}: {err}; not mirrored")
        if config.object_estimate in ("completion", "both") and comp is not None:
            back.append(comp)
        objects.append(torch.cat([obj, *back]))
    M = min(config.surface_points, max(len(o) for o in objects))
    gen = _subset_generator(generator, device)
    picked, seen = [], []
    for o, n_seen in zip(objects, observed, strict=True):
        n = len(o)
        if n >= M:
            idx = torch.randperm(n, generator=gen, device=gen.device)[:M]
        else:
            extra = torch.randint(n, (M - n,), generator=gen, device=gen.device)
            idx = torch.cat([torch.arange(n, device=gen.device), extra])
        idx = idx.to(device)
        picked.append(o[idx])
        seen.append(idx < n_seen)
    w = config.weights
    observed_mask = torch.stack(seen)
    surface = object_surface(
        torch.stack(picked),
        k=config.normal_neighbours,
        max_points=None,
        generator=None,
        observed=observed_mask,
        grid_padding=max(w.max_depth, w.pull_radius) + 0.01,
        grid_size=config.grid_size,
        inside=config.inside,
        completion_offset=config.completion_offset,
    )
    ids = None
    if config.vertex_samples > 0:
        ids = energy_vertex_ids(hand, num_samples=config.vertex_samples).to(device)
    obstacles = None
    if obstacle_points is not None and w.obstacles != 0:
        obstacles = obstacle_surface(obstacle_points, planes=planes, config=config)
    return GuidanceProblem(
        surface=surface,
        plane=planes,
        active=active,
        hand=hand,
        weights=config.weights,
        vertex_ids=ids,
        observed=observed_mask,
        obstacles=obstacles,
    )


# A scene without obstacles gets this one point, this far below its table (m): out of reach.
_NO_OBSTACLE_DEPTH = 10.0


def obstacle_surface(
    points: Tensor, *, planes: Tensor, config: GuidanceConfig
) -> ObjectSurface | None:
    """The :class:`ObjectSurface` of the other things on the table, or None when no scene has
    any. points: (B, P, 3) camera frame, NaN rows padding; planes: (B, 4) the scenes' tables.
    The points are what the camera saw of them, so their normals face the camera (the origin);
    a scene with fewer than 3 points gets one point far below its table instead."""
    _check_obstacles(points, planes.shape[0])
    points = points.detach().float().to(planes.device)
    finite = torch.isfinite(points).all(dim=-1)  # (B, P)
    if int(finite.sum(dim=1).max()) < 3:
        return None
    rows = []
    for b in range(points.shape[0]):
        p = points[b][finite[b]]
        if len(p) < 3:
            below = -_NO_OBSTACLE_DEPTH * planes[b, :3] - planes[b, 3] * planes[b, :3]
            p = below.expand(3, 3)
        rows.append(p)
    P = max(len(p) for p in rows)
    padded = torch.stack([torch.cat([p, p[-1:].expand(P - len(p), 3)]) for p in rows])
    w = config.weights
    return object_surface(
        padded,
        k=config.normal_neighbours,
        max_points=None,
        observed=torch.ones(padded.shape[:2], dtype=torch.bool, device=padded.device),
        grid_padding=max(w.max_depth, w.pull_radius) + 0.01,
        # Obstacles spread over tens of cm: coarse cells with more candidates each. On a
        # capture's 1,024 points of three cans round an object, the nearest point of 99.3 %
        # of queries within 5 cm of them is exact (0.1 % off by more than 2 mm), for a
        # twentieth of the build time of a 32³ grid.
        grid_size=config.grid_size,
        grid_candidates=64,
    )


def _check_obstacles(points: Tensor, B: int) -> None:
    if not isinstance(points, Tensor) or points.ndim != 3 or points.shape[-1] != 3:
        shape = tuple(points.shape) if isinstance(points, Tensor) else type(points).__name__
        raise ValueError(f"obstacle_points must be (B, P, 3), got {shape}")
    if points.shape[0] != B:
        raise ValueError(f"obstacle_points has {points.shape[0]} scenes, the points {B}")


_VERTEX_IDS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()  # hand -> {n: ids}


def energy_vertex_ids(hand: Any, *, num_samples: int) -> Tensor:
    """(V',) sorted vertex ids the guidance energy scores: a farthest-point subsample of the
    rest hand (``num_samples``, deterministic) ∪ the pulled contact vertices (palm and
    fingertip zones), about half of what scoring every contact zone costs."""
    cache = _VERTEX_IDS.setdefault(hand, {})
    if num_samples not in cache:
        with torch.no_grad():
            zero = torch.zeros(1, HAND_DIM, device=hand.device, dtype=hand.dtype)
            rest = hand.forward_vector(zero).vertices
            fps = farthest_point_sample(rest, min(num_samples, rest.shape[1]))[0]
        cache[num_samples] = torch.unique(torch.cat([fps, pull_vertex_ids(hand).to(fps.device)]))
    return cache[num_samples]


def problem_energy(H: Tensor, *, problem: GuidanceProblem) -> Tensor:
    """H: (B, K, 61) camera-frame hands -> (B, K) total energy (0 for inactive scenes)."""
    hand = problem.hand
    dtype = getattr(hand, "dtype", H.dtype)
    terms = grasp_energy(
        H.to(dtype),
        hand=hand,
        surface=problem.surface,
        plane=problem.plane.to(dtype),
        weights=problem.weights,
        vertex_ids=problem.vertex_ids,
        obstacles=problem.obstacles,
    )
    total = terms.total.to(H.dtype)
    return torch.where(problem.active[:, None], total, torch.zeros_like(total))


def problem_distance(H: Tensor, *, problem: GuidanceProblem) -> Tensor:
    """H: (B, K, 61) camera-frame hands -> (B, K) least distance (m) of the scored vertices to
    the energy's observed object points (``problem.observed``; all of its points when None), 0
    for inactive scenes. The points standing for the unseen back are left out: a hand that
    touches only them touches a guess (a mirror image can reach centimetres past the object)."""
    hand = problem.hand
    dtype = getattr(hand, "dtype", H.dtype)
    B, K, _ = H.shape
    with torch.no_grad():
        flat = H.reshape(B * K, HAND_DIM).to(dtype)
        if problem.vertex_ids is None:
            verts = hand.forward_vector(flat).vertices
        else:
            verts = hand.forward_vector(flat, vertex_ids=problem.vertex_ids.to(H.device)).vertices
        verts = verts.reshape(B, -1, 3)
        points = problem.surface.points.to(verts.dtype)
        if problem.observed is not None:  # unobserved points moved out of reach (1 km)
            far = torch.full_like(points, 1e3)
            points = torch.where(problem.observed.to(points.device)[..., None], points, far)
        d2 = knn_points(verts, points, 1).dists[..., 0]  # squared distances (B, K·V')
        dist = d2.clamp_min(0).sqrt().view(B, K, -1).amin(-1).to(H.dtype)
    return torch.where(problem.active[:, None], dist, torch.zeros_like(dist))


def guided_x0(
    x0: Tensor,
    *,
    to_camera: Callable[[Tensor], Tensor],
    problem: GuidanceProblem,
    config: GuidanceConfig,
    clip: float | None = None,
) -> Tensor:
    """One guidance step on a denoiser's prediction.

    x0: (B·K, 61) normalised Ĥ_0, scene-major as the sampler's rows (row b·K + k is grasp k
    of scene b; ``to_camera`` views them as (B, K)); to_camera: normalised (B·K, 61) ->
    camera-frame (B, K, 61), differentiable (the repulsion term, when on, couples the K grasps
    of a scene through it); clip: the
    solver's clamp of Ĥ_0 (applied first, as the solver would). Returns (B·K, 61): Ĥ_0 moved by
    −scale · g/‖g‖ per grasp (g the energy gradient), each component clipped to ±config.clip;
    a grasp whose gradient is zero or not finite does not move.
    """
    x = x0.detach()
    if clip is not None:
        x = x.clamp(-clip, clip)
    with torch.enable_grad():
        u = x.clone().requires_grad_(True)
        energy = problem_energy(to_camera(u), problem=problem)
        (g,) = torch.autograd.grad(energy.sum(), u)
    ok = torch.isfinite(g).all(dim=-1, keepdim=True)
    g = torch.where(ok, g, torch.zeros_like(g))
    norm = g.norm(dim=-1, keepdim=True)
    step = torch.where(norm > 0, -config.scale * g / norm.clamp_min(1e-20), torch.zeros_like(g))
    return x + step.clamp(-config.clip, config.clip)


@dataclasses.dataclass
class RefineResult:
    """hand: (B, K, 61) refined grasps; nonfinite: (B, K) bool; energy_before / energy_after:
    (B, K) energy of the input and of the returned grasps; steps: Adam steps run."""

    hand: Tensor
    nonfinite: Tensor
    energy_before: Tensor
    energy_after: Tensor
    steps: int


def refine(
    H: Tensor,
    *,
    problem: GuidanceProblem,
    config: GuidanceConfig,
    normalizer: Any = None,
) -> RefineResult:
    """Test-time refinement: ``config.refine_steps`` Adam steps on energy + prior.

    H: (B, K, 61) camera-frame grasps (what the model drew). The variable is the normalised
    61-vector u (``normalizer``, default ``HandNormalizer()``), the objective per grasp
    E(H(u)) + prior_weight · ‖u − u_drawn‖² (+ ``holding_weight`` · −log P(held) by the holding
    critic, :func:`s2hgrasp.guidance.critic.holding_objective`, when that weight is > 0). The
    returned grasp is the iterate of lowest objective (the drawn one when nothing improved),
    clamped to the joint limits when ``clamp_joint_limits``. Non-finite energy or gradient:
    that grasp keeps its last finite sample, stops moving, and is flagged in ``nonfinite``; no
    NaN is ever returned. A grasp that does not move is returned bit for bit.
    """
    if normalizer is None:
        from s2hgrasp.diffusion.normalization import HandNormalizer

        normalizer = HandNormalizer()
    H = H.detach()
    B, K, _ = H.shape
    w = config.prior_weight
    holding = None
    if config.holding_weight > 0:
        from s2hgrasp.guidance.critic import holding_objective

        holding = holding_objective(problem=problem, critic=config.critic)

    u0 = normalizer.normalize(H)

    def objective(u: Tensor) -> tuple[Tensor, Tensor]:
        hands = normalizer.denormalize(u)
        energy = problem_energy(hands, problem=problem)
        total = energy + w * (u - u0).square().sum(-1)
        if holding is not None:
            total = total + config.holding_weight * holding(hands)
        return energy, total

    u = u0.clone().requires_grad_(True)
    opt = torch.optim.Adam([u], lr=config.refine_lr)
    # Cosine decay to a tenth: large early moves out of the object, small late ones settle.
    n = max(1, config.refine_steps)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * min(s, n) / n))
    )
    # β (the hand's shape) stays as drawn: Adam moves every free coordinate by about the
    # learning rate, and a shape drifting on a near-zero gradient only adds noise.
    free = torch.ones(HAND_DIM, dtype=H.dtype, device=H.device)
    free[BETAS] = 0.0
    last = u0.clone()
    best = u0.clone()
    best_obj = torch.full((B, K), float("inf"), device=H.device, dtype=H.dtype)
    frozen = torch.zeros(B, K, dtype=torch.bool, device=H.device)
    before = None
    with torch.enable_grad():
        for _ in range(config.refine_steps):
            energy, obj = objective(u)
            (g,) = torch.autograd.grad(obj.sum(), u)
            if before is None:
                before = energy.detach().clone()
            ok = torch.isfinite(obj) & torch.isfinite(g).all(-1) & ~frozen
            frozen |= ~ok
            with torch.no_grad():
                last = torch.where(ok[..., None], u, last)
                better = ok & (obj < best_obj)
                best = torch.where(better[..., None], u, best)
                best_obj = torch.where(better, obj.detach(), best_obj)
            u.grad = torch.where(ok[..., None], g, torch.zeros_like(g)) * free
            opt.step()
            sched.step()
            with torch.no_grad():
                u.copy_(torch.where(frozen[..., None], last, u))
        with torch.no_grad():  # the iterate after the last step
            _, obj = objective(u)
            ok = torch.isfinite(obj) & torch.isfinite(u).all(-1) & ~frozen
            better = ok & (obj < best_obj)
            best = torch.where(better[..., None], u, best)
    nonfinite = frozen
    with torch.no_grad():
        moved = (best != u0).any(-1)
        out = torch.where(moved[..., None], normalizer.denormalize(best), H)
        if config.clamp_joint_limits:
            out = torch.where(moved[..., None], _clamp_pose(out, problem.hand.joint_limits), H)
        after = problem_energy(out, problem=problem)
        bad = ~torch.isfinite(out).all(-1) | ~torch.isfinite(after)
        if bool(bad.any()):
            fallback = normalizer.denormalize(last)
            out = torch.where(bad[..., None], fallback, out)
            out = torch.where(torch.isfinite(out).all(-1, keepdim=True), out, H)
            nonfinite = nonfinite | bad
            after = problem_energy(out, problem=problem)
        if before is None:
            before = problem_energy(H, problem=problem)
    assert out.shape == (B, K, HAND_DIM)
    return RefineResult(
        hand=out,
        nonfinite=nonfinite,
        energy_before=before,
        energy_after=after,
        steps=config.refine_steps,
    )


def _clamp_pose(H: Tensor, limits: Any) -> Tensor:
    """(B, K, 61) hands with their hand pose clamped to the joint limits (the rest unchanged)."""
    B, K, _ = H.shape
    pose = H[..., HAND_POSE].reshape(B * K, 45).to(limits.lower.dtype)
    clamped = limits.clamp(pose).to(H.dtype).view(B, K, 45)
    return torch.cat([H[..., : HAND_POSE.start], clamped, H[..., HAND_POSE.stop :]], -1)


def lift_above_table(H: Tensor, *, problem: GuidanceProblem, clearance: float) -> Tensor:
    """Translate each hand along its scene's table normal so that its lowest vertex (all of
    them, not the energy's subset) is at least ``clearance`` metres above the plane: the
    table as a hard constraint after the soft one. A table term strong enough to clear the
    last millimetres by gradient steps also lifts hands off the objects they hold (Adam
    scales every coordinate by its largest gradient), so the last step is this rigid lift.

    H: (B, K, 61) camera-frame hands. Returns (B, K, 61): translation moved by lift · n, lift
    ≥ 0; hands already clear, and every hand of an inactive scene, are returned bit for bit.
    """
    B, K, _ = H.shape
    hand = problem.hand
    dtype = getattr(hand, "dtype", H.dtype)
    with torch.no_grad():
        verts = hand.forward_vector(H.reshape(B * K, HAND_DIM).to(dtype)).vertices
        verts = verts.view(B, K, -1, 3).to(H.dtype)
        plane = problem.plane.to(H.dtype)  # (B, 4), unit normal, up
        height = (verts @ plane[:, None, :3, None]).squeeze(-1) + plane[:, None, None, 3]
        lift = torch.relu(clearance - height.min(dim=-1).values)  # (B, K)
        lift = torch.where(problem.active[:, None], lift, torch.zeros_like(lift))
        moved = H.clone()
        moved[..., TRANSL] = H[..., TRANSL] + lift[..., None] * plane[:, None, :3]
        return torch.where((lift > 0)[..., None], moved, H)


# Digits of the 15 finger joints (hand_pose order: index, middle, pinky, ring, thumb; three
# joints each), and how much of a closing angle t each joint of a digit takes
# (proximal, middle, distal).
_DIGIT_JOINTS = ((0, 1, 2), (3, 4, 5), (6, 7, 8), (9, 10, 11), (12, 13, 14))
_FINGER_PROFILE = (1.0, 1.0, 0.8)
_THUMB_PROFILE = (0.3, 1.0, 1.0)


def _digit_of_vertex(hand: Any) -> Tensor:
    """(V,) long: the digit 0..4 (index, middle, pinky, ring, thumb: ``_DIGIT_JOINTS``) whose
    joint skins each vertex most, −1 for the palm (the wrist joint)."""
    joint = hand.weights.argmax(dim=1)  # (V,) 0 wrist, 1..15 finger joints
    return torch.where(joint > 0, (joint - 1) // 3, torch.full_like(joint, -1))


def close_fingers(
    H: Tensor, *, problem: GuidanceProblem, press: float, max_bend: float, steps: int = 24
) -> Tensor:
    """Close each finger until it presses ``press`` metres into the energy's object.

    A hand fixed in space holds an object only where it presses into it, and closing the
    fingers presses toward the palm and the thumb, from the side opposite the palm, whatever
    the estimate's normals say. Each digit bends all its joints about their anatomical bend
    axes (``JointLimits`` frames; per-joint shares ``_FINGER_PROFILE`` / ``_THUMB_PROFILE``)
    by the least angle t ∈ [0, max_bend] radians at which its deepest scored vertex reaches
    ``press`` (a grid of ``steps`` angles, then linear interpolation). A digit already that
    deep, or that reaches no object within ``max_bend``, keeps its pose; the palm never moves.
    The result is clamped to the joint limits.

    H: (B, K, 61) camera-frame hands. Returns (B, K, 61); hands of inactive scenes and hands
    none of whose digits closes are returned bit for bit.
    """
    if press < 0 or max_bend <= 0 or steps < 2:
        raise ValueError(
            f"close_fingers needs press >= 0, max_bend > 0, steps >= 2; got {press}, "
            f"{max_bend}, {steps}"
        )
    B, K, _ = H.shape
    hand = problem.hand
    dtype = getattr(hand, "dtype", H.dtype)
    limits = hand.joint_limits
    # Only the digits' vertices are posed and scored: the palm's depth never counts.
    digit = _digit_of_vertex(hand).to(H.device)
    ids = problem.vertex_ids
    ids = torch.arange(len(digit), device=H.device) if ids is None else ids.to(H.device)
    ids = ids[digit[ids] >= 0]
    digit = digit[ids]
    profile = torch.zeros(15, dtype=dtype, device=H.device)
    for d, joints in enumerate(_DIGIT_JOINTS):
        shares = _THUMB_PROFILE if d == 4 else _FINGER_PROFILE
        profile[list(joints)] = torch.tensor(shares, dtype=dtype, device=H.device)
    bend_axis = torch.zeros(15, 3, dtype=dtype, device=H.device)
    bend_axis[:, 2] = 1.0  # (twist, spread, bend) components
    one_bend = limits.from_components((profile[:, None] * bend_axis)[None]).view(15, 3)

    angles = torch.linspace(0.0, max_bend, steps, dtype=dtype, device=H.device)  # (T,)
    flat = H.reshape(B * K, HAND_DIM).to(dtype)
    with torch.no_grad():
        # Every digit bent by every grid angle at once: (T, B·K, 61).
        posed = flat[None].repeat(steps, 1, 1)
        posed[..., HAND_POSE] = flat[None, :, HAND_POSE] + angles[:, None, None] * one_bend.reshape(
            1, 1, 45
        )
        out = hand.forward_vector(posed.reshape(steps * B * K, HAND_DIM), vertex_ids=ids)
        V = out.vertices.shape[1]
        verts = out.vertices.reshape(steps, B, K * V, 3).permute(1, 0, 2, 3).reshape(B, -1, 3)
        near = _nearest(verts, problem.surface)
        depth = _penetration(near, problem.weights.max_depth).view(B, steps, K, V)
        # Deepest vertex of each digit: (B, T, K, 5).
        member = digit[None, :] == torch.arange(5, device=H.device)[:, None]  # (5, V)
        deepest = (depth[..., None, :] * member).amax(-1)
        reached = deepest >= press  # (B, T, K, 5)
        # The first grid angle that reaches (argmax returns the first maximum): (B, K, 5);
        # 0 when the digit is already there, or never gets there.
        first = reached.to(torch.int64).argmax(1)
        lo = (first - 1).clamp_min(0)
        d_hi = deepest.gather(1, first[:, None]).squeeze(1)
        d_lo = deepest.gather(1, lo[:, None]).squeeze(1)
        frac = ((press - d_lo) / (d_hi - d_lo).clamp_min(1e-9)).clamp(0.0, 1.0)
        t = torch.where(first > 0, angles[lo] + frac * (angles[first] - angles[lo]), 0.0)
        t = torch.where(problem.active[:, None, None], t, torch.zeros_like(t))  # (B, K, 5)
        per_joint = t.repeat_interleave(3, dim=-1)  # (B, K, 15), digit-major as _DIGIT_JOINTS
        delta = (per_joint[..., None] * one_bend).reshape(B, K, 45)
        bent = H.clone()
        bent[..., HAND_POSE] += delta.to(H.dtype)
        return torch.where((t > 0).any(-1, keepdim=True), _clamp_pose(bent, limits), H)
