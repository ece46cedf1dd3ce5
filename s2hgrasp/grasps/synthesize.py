"""Batched grasp synthesis by gradient descent on a DexGraspNet-style energy.

For one object, B candidates start from :func:`s2hgrasp.grasps.init.initial_grasps` (approach
directions around the object, palm toward the surface, power or precision pose) and Adam
optimizes (β, θ, R, T) together on

    E = w_c E_contact + w_fc E_fc + w_p(t) (E_hand-in-object + E_object-in-hand)
        + w_s E_self + w_j E_joint-limits + w_q E_pose-prior + w_t E_table + w_β ‖β‖²

(energy.py has each term). The penetration weight w_p(t) ramps up over the first
``anneal_fraction`` of the iterations: first approach and contact, then clean up penetration.
The pose prior pulls each candidate toward its own (noisy power or precision) start pose, so
the batch keeps its spread of poses. "Object inside the hand" uses capsules along the bones
(``energy.capsule_penetration_energy``), "hand inside the object" the SDF grid at every hand
vertex. The global rotation is optimized as a left increment exp(ω)·R₀ (well conditioned everywhere)
and converted to the 61-vector's axis-angle only at the end. Joints are clamped to their limits
before scoring; the best candidates by energy are scored with the evaluation metrics and kept
if they pass :class:`~s2hgrasp.grasps.filter.FilterConfig`.

Randomness comes only from a ``torch.Generator`` seeded from (object id, seed) (the same
object gives the same grasps whatever the order, shard or resume), and the CPU kernels used are
deterministic, so a run is reproducible per seed on a given device; CUDA runs are reproducible
up to the non-deterministic float atomics of ``index_add`` (not byte-identical to CPU).
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import torch
import trimesh

from s2hgrasp.devices import resolve_device
from s2hgrasp.geometry import MeshQuery
from s2hgrasp.grasps import energy as E
from s2hgrasp.grasps.filter import FilterConfig, rejection_reason, vertex_finger_labels
from s2hgrasp.grasps.init import (
    FINGER_CHAINS,
    HandFrame,
    hand_frame,
    initial_grasps,
)
from s2hgrasp.grasps.io import GraspSet
from s2hgrasp.hand.lbs import axis_angle_to_matrix, matrix_to_axis_angle
from s2hgrasp.hand.params import join_hand_params


@dataclass
class EnergyWeights:
    """Weights of the energy terms (see the module docstring)."""

    contact: float = 1.0
    force_closure: float = 0.02
    hand_penetration: float = 3.0
    object_in_hand: float = 3.0
    self_penetration: float = 300.0
    joint_limits: float = 1.0
    pose_prior: float = 0.01
    table: float = 3.0
    betas: float = 1e-3


@dataclass
class SynthConfig:
    """Every option of grasp synthesis; YAML files in configs/grasps/ hold what differs."""

    hand: str = "open"  # "open" or a path to MANO_RIGHT.pkl
    device: str = "auto"  # "auto", "cpu" or "cuda"
    seed: int = 0
    batch_size: int = 64  # candidates optimized together per round
    rounds: int = 2  # at most this many rounds per object while fewer than K are kept
    iterations: int = 80
    anneal_fraction: float = 0.5
    lr_pose: float = 0.02
    lr_rotation: float = 0.02
    lr_transl: float = 0.002
    lr_betas: float = 0.01
    # Initialization.
    precision_fraction: float = 0.4
    gap_min: float = 0.005
    gap_max: float = 0.02
    beta_range: float = 1.0  # β uniform in ±beta_range (0: the mean shape)
    pose_noise: float = 0.3
    # Table: "none" (object frame, no table) or "bottom" (the plane z = min z of the object).
    table: Literal["none", "bottom"] = "none"
    table_min_up: float = 0.0  # with a table: smallest z of an approach direction
    # Object field and energy samples.
    sdf_resolution: int = 64
    sdf_padding: float = 0.03
    surface_samples: int = 2048
    object_points: int = 1024  # object surface points tested against the hand
    capsule_shrink: float = 0.9  # capsule radius / local hand thickness (object-in-hand)
    # Scoring: every candidate gets the cheap metrics; those that pass, best energy first, the
    # simulation.
    score_top: int = 48  # at most this many candidates per round go to the simulation
    sim_chunk: int = 8  # candidates simulated at a time (stop early once K are kept)
    metric_workers: int = 0  # worker processes for the metrics (0 = in this process)
    torch_threads: int = 0  # torch CPU threads (0 = torch's default)
    weights: EnergyWeights = field(default_factory=EnergyWeights)
    filter: FilterConfig = field(default_factory=FilterConfig)


def object_seed(*, object_id: str, seed: int) -> int:
    """A stable 63-bit seed for (object, run seed): the same on every machine and run."""
    return zlib.crc32(f"{object_id}:{seed}".encode()) * 1_000_003 + seed


def object_field_from_mesh(
    *,
    vertices: np.ndarray,
    faces: np.ndarray,
    resolution: int,
    padding: float,
    surface_samples: int,
    seed: int,
) -> E.ObjectField:
    """Signed-distance grid (exact, from MeshQuery) and surface sample of a watertight mesh.

    vertices: (V, 3) float, object frame metres; faces: (F, 3) int
    """
    query = MeshQuery(vertices, faces)
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=False)
    points, face_idx = trimesh.sample.sample_surface(mesh, surface_samples, seed=seed)
    normals = mesh.face_normals[face_idx]
    return E.build_object_field(
        sdf_fn=query.signed_distance,
        lo=vertices.min(axis=0),
        hi=vertices.max(axis=0),
        surface_points=points,
        surface_normals=normals,
        resolution=resolution,
        padding=padding,
    )


@dataclass
class OptimResult:
    """One optimized batch (object frame).

    hand: (B, 61) float32, joints clamped to limits; energy: (B,) final total energy
    history: (iterations,) mean energy per step; precision: (B,) bool start type
    terms: name -> (B,) final value of each term (unweighted)
    """

    hand: torch.Tensor
    energy: torch.Tensor
    history: np.ndarray
    precision: torch.Tensor
    terms: dict[str, torch.Tensor]


@dataclass
class ObjectResult:
    """What synthesis produced for one object."""

    grasps: GraspSet
    attempted: int
    scored: int
    rejected: dict[str, int]
    seconds: float


class GraspSynthesizer:
    """Holds a hand model and the per-hand tables the energy needs; synthesizes per object.

    hand: a HandLayer (``s2hgrasp.hand.load_hand``) with the interface of docs/interfaces.md.
    """

    def __init__(self, *, hand: torch.nn.Module, cfg: SynthConfig, hand_model: str) -> None:
        self.cfg = cfg
        self.hand_model = hand_model
        self.device = resolve_device(cfg.device)
        if cfg.torch_threads > 0:
            torch.set_num_threads(cfg.torch_threads)
        self.hand = hand.to(self.device)
        dev = self.device
        self.finger_labels = vertex_finger_labels(skinning_weights=hand.weights)
        # Rest geometry (β = 0, flat, identity orientation).
        zeros = torch.zeros(1, 10, device=dev)
        rest = hand(
            betas=zeros,
            hand_pose=torch.zeros(1, 45, device=dev),
            global_orient=torch.zeros(1, 3, device=dev),
            transl=torch.zeros(1, 3, device=dev),
        )
        rest_v, rest_j = rest.vertices[0].detach(), rest.joints[0].detach()
        self.zone_names = tuple(n for n, ids in hand.contact_zones.items() if len(ids) > 0)
        zones = [hand.contact_zones[n].to(dev).long() for n in self.zone_names]
        k = max(len(z) for z in zones)
        self.zone_ids = torch.stack([torch.cat([z, z[:1].expand(k - len(z))]) for z in zones])
        self.zone_mask = torch.stack(
            [torch.arange(k, device=dev) < len(z) for z in zones]
        )  # (Z, k)
        palm = hand.contact_zones["palm"].to(dev).long()
        self.frame: HandFrame = hand_frame(
            joints=rest_j.cpu().double(), palm_centre=rest_v[palm].mean(0).cpu().double()
        )
        self.frame = HandFrame(**{k_: v.float() for k_, v in vars(self.frame).items()})
        self.capsule_bones, self.capsule_radii = _hand_capsules(
            joints=rest_j, vertices=rest_v, shrink=cfg.capsule_shrink
        )
        self.sphere_t, self.sphere_seg, self.radii, self.pair_i, self.pair_j = _finger_spheres(
            joints=rest_j, vertices=rest_v
        )

    # ------------------------------------------------------------------------------------------
    def _pose_world(
        self,
        *,
        betas: torch.Tensor,
        hand_pose: torch.Tensor,
        rotation: torch.Tensor,
        transl: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Vertices and joints in the object frame: x = R (x_hand − J0) + J0 + T."""
        B = betas.shape[0]
        zeros = torch.zeros(B, 3, device=betas.device)
        out = self.hand(betas=betas, hand_pose=hand_pose, global_orient=zeros, transl=zeros)
        j0 = self.hand.rest_joints(betas)[:, 0]  # (B, 3)
        rt = rotation.transpose(1, 2)
        verts = (out.vertices - j0[:, None]) @ rt + (j0 + transl)[:, None]
        joints = (out.joints - j0[:, None]) @ rt + (j0 + transl)[:, None]
        return verts, joints

    def _spheres(self, joints: torch.Tensor) -> torch.Tensor:
        """(B, S, 3) centres of the finger spheres, interpolated along the bones."""
        a = joints[:, self.sphere_seg[:, 0]]
        b = joints[:, self.sphere_seg[:, 1]]
        return a + self.sphere_t[None, :, None] * (b - a)

    def energy_terms(
        self,
        *,
        verts: torch.Tensor,
        joints: torch.Tensor,
        hand_pose: torch.Tensor,
        betas: torch.Tensor,
        prior: torch.Tensor,
        zone_weight: torch.Tensor,
        field: E.ObjectField,
        object_points: torch.Tensor,
        plane: torch.Tensor | None,
    ) -> dict[str, torch.Tensor]:
        """Every energy term, (B,) each, for hands posed in the object frame."""
        sdf = field.sdf(verts)  # (B, V)
        zone_sdf = sdf[:, self.zone_ids]  # (B, Z, k)
        zone_pts = verts[:, self.zone_ids]  # (B, Z, k, 3)
        contacts = E.zone_contacts(
            zone_points=zone_pts, zone_sdf=zone_sdf, zone_mask=self.zone_mask
        )
        normals = field.normals(contacts)
        centre = field.surface_points.mean(0)
        terms = {
            "contact": E.contact_energy(
                zone_sdf=zone_sdf, zone_mask=self.zone_mask, zone_weight=zone_weight
            ),
            "force_closure": E.force_closure_energy(
                contact_points=contacts, contact_normals=normals, weights=zone_weight, centre=centre
            ),
            "hand_penetration": E.hand_penetration_energy(vertex_sdf=sdf),
            "object_in_hand": E.capsule_penetration_energy(
                points=object_points,
                a=joints[:, self.capsule_bones[:, 0]],
                b=joints[:, self.capsule_bones[:, 1]],
                radii=self.capsule_radii,
            ),
            "self_penetration": E.self_penetration_energy(
                centres=self._spheres(joints),
                radii=self.radii,
                pair_i=self.pair_i,
                pair_j=self.pair_j,
            ),
            "joint_limits": self.hand.joint_limits.penalty(hand_pose),
            "pose_prior": E.pose_prior_energy(hand_pose=hand_pose, prior_pose=prior),
            "betas": betas.square().sum(-1),
        }
        terms["table"] = (
            E.table_energy(vertices=verts, plane=plane)
            if plane is not None
            else torch.zeros_like(terms["contact"])
        )
        return terms

    def optimize(
        self,
        *,
        field: E.ObjectField,
        generator: torch.Generator,
        plane: torch.Tensor | None = None,
        batch_size: int | None = None,
    ) -> OptimResult:
        """Optimize one batch of candidates on ``field`` (object frame)."""
        cfg = self.cfg
        dev = self.device
        B = batch_size or cfg.batch_size
        field = field.to(dev)
        # Starts are drawn in a frame whose +z is the table normal (approach directions on the
        # cap above the table), then moved rigidly back into the object frame.
        up = np.eye(3) if plane is None else up_frame(normal=plane[:3].detach().cpu().numpy())
        tilted = not np.array_equal(up, np.eye(3))
        up_t = torch.as_tensor(up, dtype=torch.float32)
        surface = field.surface_points.cpu()
        init = initial_grasps(
            batch_size=B,
            frame=self.frame,
            limits=self.hand.joint_limits,
            wrist=self.hand.rest_joints(torch.zeros(1, 10, device=dev))[0, 0].detach().cpu(),
            surface_points=surface @ up_t.T if tilted else surface,
            generator=generator,
            zone_names=self.zone_names,
            precision_fraction=cfg.precision_fraction,
            gap_range=(cfg.gap_min, cfg.gap_max),
            beta_range=cfg.beta_range,
            pose_noise=cfg.pose_noise,
            table_min_up=cfg.table_min_up if plane is not None else None,
        )
        if tilted:
            # x_obj = Uᵀ x_up, so R = Uᵀ R_up and T = Uᵀ (J0 + T_up) − J0 (rotation about J0(β)).
            j0 = self.hand.rest_joints(init.betas.to(dev))[:, 0].detach().cpu()
            init.rotation = up_t.T @ init.rotation
            init.transl = (j0 + init.transl) @ up_t - j0
            init.approach = init.approach @ up_t
        pick = torch.randperm(len(field.surface_points), generator=generator)[: cfg.object_points]
        object_points = field.surface_points[pick.to(dev)]
        betas = init.betas.to(dev).requires_grad_()
        hand_pose = init.hand_pose.to(dev).requires_grad_()
        omega = torch.zeros(B, 3, device=dev, requires_grad=True)
        transl = init.transl.to(dev).requires_grad_()
        rot0 = init.rotation.to(dev)
        # Each candidate's own noisy start is its pose prior: keeps the grasps diverse.
        prior = init.hand_pose.to(dev).clone()
        zone_weight = init.zone_weight.to(dev)
        opt = torch.optim.Adam(
            [
                {"params": [betas], "lr": cfg.lr_betas},
                {"params": [hand_pose], "lr": cfg.lr_pose},
                {"params": [omega], "lr": cfg.lr_rotation},
                {"params": [transl], "lr": cfg.lr_transl},
            ]
        )
        w = cfg.weights
        history = np.zeros(cfg.iterations)
        ramp_steps = max(1, int(cfg.anneal_fraction * cfg.iterations))
        for step in range(cfg.iterations):
            ramp = 0.1 + 0.9 * min(1.0, step / ramp_steps)
            rotation = axis_angle_to_matrix(omega) @ rot0
            verts, joints = self._pose_world(
                betas=betas, hand_pose=hand_pose, rotation=rotation, transl=transl
            )
            terms = self.energy_terms(
                verts=verts,
                joints=joints,
                hand_pose=hand_pose,
                betas=betas,
                prior=prior,
                zone_weight=zone_weight,
                field=field,
                object_points=object_points,
                plane=plane,
            )
            total = self._total(terms, w, ramp)
            opt.zero_grad(set_to_none=True)
            total.sum().backward()
            opt.step()
            history[step] = total.detach().mean().item()
        with torch.no_grad():
            pose = self.hand.joint_limits.clamp(hand_pose)
            rotation = axis_angle_to_matrix(omega) @ rot0
            verts, joints = self._pose_world(
                betas=betas, hand_pose=pose, rotation=rotation, transl=transl
            )
            terms = self.energy_terms(
                verts=verts,
                joints=joints,
                hand_pose=pose,
                betas=betas,
                prior=prior,
                zone_weight=zone_weight,
                field=field,
                object_points=object_points,
                plane=plane,
            )
            total = self._total(terms, w, 1.0)
            H = join_hand_params(
                betas=betas.detach(),
                hand_pose=pose,
                global_orient=matrix_to_axis_angle(rotation),
                transl=transl.detach(),
            )
        return OptimResult(
            hand=H.float(),
            energy=total,
            history=history,
            precision=init.precision,
            terms={k: v.detach() for k, v in terms.items()},
        )

    @staticmethod
    def _total(terms: dict[str, torch.Tensor], w: EnergyWeights, ramp: float) -> torch.Tensor:
        return (
            w.contact * terms["contact"]
            + w.force_closure * terms["force_closure"]
            + ramp * w.hand_penetration * terms["hand_penetration"]
            + ramp * w.object_in_hand * terms["object_in_hand"]
            + w.self_penetration * terms["self_penetration"]
            + w.joint_limits * terms["joint_limits"]
            + w.pose_prior * terms["pose_prior"]
            + ramp * w.table * terms["table"]
            + w.betas * terms["betas"]
        )

    # ------------------------------------------------------------------------------------------
    def hand_vertices(self, H: torch.Tensor) -> np.ndarray:
        """(N, 61) -> (N, V, 3) float64 vertices, through the hand layer's own 61-vector path."""
        with torch.no_grad():
            return self.hand.forward_vector(H.to(self.device)).vertices.double().cpu().numpy()

    def synthesize_object(
        self,
        *,
        obj: object,
        per_object: int,
        scorer: GraspScorer,
        table: np.ndarray | None = None,
        seed_name: str | None = None,
    ) -> ObjectResult:
        """Optimize rounds of candidates on ``obj`` until ``per_object`` grasps pass the filter.

        obj: an ObjectMesh (vertices (V, 3), faces, object_id, category).
        table: (4,) an explicit table plane n·x + d = 0 in the object frame (n up) used by the
        starts, the energy and the filter instead of ``cfg.table``; None: ``cfg.table``.
        seed_name: the name the random stream is seeded from (default the object id), so that
        several runs on one object (one per table pose) draw independent candidates.
        """
        cfg = self.cfg
        start = time.perf_counter()
        seed = object_seed(object_id=seed_name or obj.object_id, seed=cfg.seed)
        generator = torch.Generator().manual_seed(seed)
        field = object_field_from_mesh(
            vertices=np.asarray(obj.vertices),
            faces=np.asarray(obj.faces),
            resolution=cfg.sdf_resolution,
            padding=cfg.sdf_padding,
            surface_samples=cfg.surface_samples,
            seed=seed % (2**32),
        )
        plane = (
            table_plane(vertices=np.asarray(obj.vertices), mode=cfg.table)
            if table is None
            else np.asarray(table, dtype=np.float64).reshape(4)
        )
        plane_t = (
            None if plane is None else torch.as_tensor(plane, dtype=torch.float32).to(self.device)
        )
        kept_h: list[np.ndarray] = []
        kept_m: list[object] = []
        rejected: dict[str, int] = {}
        attempted = scored = 0
        has_table = plane is not None
        for _ in range(cfg.rounds):
            result = self.optimize(field=field, generator=generator, plane=plane_t)
            attempted += len(result.hand)
            order = torch.argsort(result.energy.cpu())  # best energy first
            H = result.hand[order].cpu()
            verts = self.hand_vertices(H)
            # Stage 1: the cheap metrics (signed distance, voxel count) on every candidate.
            cheap = scorer.score(hand_vertices=verts, obj=obj, plane=plane, metrics=CHEAP_METRICS)
            passing = []
            for i, m in enumerate(cheap):
                reason = rejection_reason(
                    metrics=dataclasses.replace(m, displacement_cm=0.0),
                    cfg=cfg.filter,
                    has_table=has_table,
                )
                if reason is None:
                    passing.append(i)
                else:
                    rejected[reason] = rejected.get(reason, 0) + 1
            # Stage 2: the simulation, best passing candidates first, in chunks, until enough
            # grasps are kept or ``score_top`` were simulated.
            picked = passing[: cfg.score_top]
            for c in range(0, len(picked), cfg.sim_chunk):
                if len(kept_h) >= per_object:
                    rejected["not simulated"] = rejected.get("not simulated", 0) + len(picked) - c
                    break
                chunk = picked[c : c + cfg.sim_chunk]
                sims = scorer.score(
                    hand_vertices=verts[chunk], obj=obj, plane=plane, metrics=("displacement",)
                )
                scored += len(chunk)
                for i, sim in zip(chunk, sims, strict=True):
                    m = dataclasses.replace(cheap[i], displacement_cm=sim.displacement_cm)
                    reason = rejection_reason(metrics=m, cfg=cfg.filter, has_table=has_table)
                    if reason is None:
                        kept_h.append(H[i].numpy())
                        kept_m.append(m)
                    else:
                        rejected[reason] = rejected.get(reason, 0) + 1
            if len(kept_h) >= per_object:
                break
        kept_h, kept_m = kept_h[:per_object], kept_m[:per_object]
        grasps = grasp_set_from_metrics(
            hand=np.array(kept_h, dtype=np.float32).reshape(-1, 61),
            metrics=kept_m,
            hand_model=self.hand_model,
            object_id=obj.object_id,
            category=obj.category,
            seed=cfg.seed,
            source="synthesized",
            attempted=attempted,
        )
        return ObjectResult(
            grasps=grasps,
            attempted=attempted,
            scored=scored,
            rejected=rejected,
            seconds=time.perf_counter() - start,
        )


CHEAP_METRICS = ("penetration_depth", "penetration_volume", "contact", "table_penetration")


class GraspScorer:
    """Scores hands against one object with ``s2hgrasp.metrics`` (the evaluation protocol).

    hand_faces: (F, 3) closed hand faces; vertex_finger: (V,) finger label per vertex
    gravity: (3,) m/s² in the object frame; workers: metric worker processes (0 = inline)
    """

    def __init__(
        self,
        *,
        hand_faces: np.ndarray,
        vertex_finger: np.ndarray,
        gravity: tuple[float, float, float],
        workers: int = 0,
    ) -> None:
        self.hand_faces = np.asarray(hand_faces)
        self.vertex_finger = np.asarray(vertex_finger)
        self.gravity = np.asarray(gravity, dtype=np.float64)
        self.workers = workers

    def score(
        self,
        *,
        hand_vertices: np.ndarray,
        obj: object,
        plane: np.ndarray | None,
        metrics: tuple[str, ...],
    ) -> list:
        """hand_vertices: (N, V, 3) object-frame metres -> N GraspMetrics (only ``metrics``)."""
        from s2hgrasp.metrics import score_grasps

        if len(hand_vertices) == 0:
            return []
        return score_grasps(
            hand_vertices=hand_vertices,
            hand_faces=self.hand_faces,
            objects=[obj] * len(hand_vertices),
            gravity=self.gravity,
            plane=plane,
            vertex_finger=self.vertex_finger,
            metrics=metrics,
            workers=self.workers,
            progress=False,
        )


def table_plane(*, vertices: np.ndarray, mode: str) -> np.ndarray | None:
    """(4,) plane n·x + d = 0 under the object (z up) for mode "bottom", None for "none"."""
    if mode == "none":
        return None
    if mode == "bottom":
        return np.array([0.0, 0.0, 1.0, -float(np.min(vertices[:, 2]))])
    raise ValueError(f"table mode must be none or bottom, got {mode!r}")


def up_frame(*, normal: np.ndarray) -> np.ndarray:
    """(3, 3) rotation U with U @ normal = +z (rows: two unit tangents, then the unit normal).

    normal: (3,) non-zero. U is exactly the identity when the normal is +z, so the table mode
    "bottom" draws the same starts as before this frame existed.
    """
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    n = n / np.linalg.norm(n)
    if np.array_equal(n, np.array([0.0, 0.0, 1.0])):
        return np.eye(3)
    ref = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(ref, n)
    e1 /= np.linalg.norm(e1)
    return np.stack([e1, np.cross(n, e1), n])


def grasp_set_from_metrics(
    *,
    hand: np.ndarray,
    metrics: list,
    hand_model: str,
    object_id: str,
    category: str,
    seed: int,
    source: str,
    attempted: int,
) -> GraspSet:
    """A GraspSet from kept hands (K, 61) and their GraspMetrics."""
    return GraspSet(
        hand=hand,
        hand_model=hand_model,
        object_id=object_id,
        category=category,
        seed=seed,
        penetration_depth_cm=[m.penetration_depth_cm for m in metrics],
        penetration_volume_cm3=[m.penetration_volume_cm3 for m in metrics],
        displacement_cm=[m.displacement_cm for m in metrics],
        contact=[m.contact for m in metrics],
        fingers_in_contact=[m.fingers_in_contact for m in metrics],
        source=source,
        attempted=attempted,
    )


# ----------------------------------------------------------------------------------------------
PALM_BONES = ((0, 1), (0, 4), (0, 10), (0, 7), (0, 13))


def _hand_capsules(
    *, joints: torch.Tensor, vertices: torch.Tensor, shrink: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Capsules along the 15 finger bones and a palm fan (wrist → each knuckle).

    Radius of a capsule = shrink × the 25th percentile of the distances from the rest
    vertices nearest to it, i.e. about its inscribed thickness (at least 3 mm).
    joints: (21, 3), vertices: (V, 3) at rest. Returns bones (S, 2) joint ids, radii (S,).
    """
    bones = [
        (p, c)
        for chain in FINGER_CHAINS.values()
        for p, c in zip(chain[:-1], chain[1:], strict=True)
    ] + list(PALM_BONES)
    bone = torch.tensor(bones, device=joints.device)
    d = E.segment_distance(points=vertices, a=joints[None, bone[:, 0]], b=joints[None, bone[:, 1]])[
        0
    ]  # (V, S)
    nearest = d.argmin(dim=1)
    radii = torch.stack(
        [
            d[nearest == s, s].quantile(0.25) if bool((nearest == s).any()) else d[:, s].min()
            for s in range(len(bones))
        ]
    )
    return bone, (shrink * radii).clamp(min=0.003)


def _finger_spheres(
    *, joints: torch.Tensor, vertices: torch.Tensor, per_bone: int = 3, shrink: float = 0.85
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
    """Spheres along each phalanx for the self-penetration term.

    Radius = shrink × distance from the centre to the nearest rest vertex (the finger's local
    thickness). Pairs are spheres on different fingers that do not already overlap at rest.
    Returns t (S,), bone (S, 2) joint ids, radii (S,), pair_i, pair_j (Q,).
    """
    ts, bones, finger_of = [], [], []
    for f, chain in enumerate(FINGER_CHAINS.values()):
        for parent, child in zip(chain[:-1], chain[1:], strict=True):
            for k in range(per_bone):
                ts.append((k + 0.5) / per_bone)
                bones.append((parent, child))
                finger_of.append(f)
    t = torch.tensor(ts, dtype=joints.dtype, device=joints.device)
    bone = torch.tensor(bones, device=joints.device)
    centres = joints[bone[:, 0]] + t[:, None] * (joints[bone[:, 1]] - joints[bone[:, 0]])
    radii = shrink * torch.cdist(centres, vertices).min(dim=1).values
    finger = torch.tensor(finger_of, device=joints.device)
    i, j = torch.triu_indices(len(t), len(t), offset=1, device=joints.device)
    gap = (centres[i] - centres[j]).norm(dim=-1)
    keep = (finger[i] != finger[j]) & (gap > radii[i] + radii[j])
    return t, bone, radii, i[keep], j[keep]
