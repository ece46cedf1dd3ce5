"""The full S2HGrasp network (Wang et al., CVPR 2024): Global Perception + DiffuGrasp.

``S2HGraspNet(batch)`` computes the training losses (``S2HGraspLosses``, the same type in every
mode); ``sample(points, num_grasps=K, steps=..., eta=...)`` draws K grasps per scene by DDIM
through ``s2hgrasp.sampling.sample_grasps`` (which holds the denoising loop; the network exposes
its pieces: ``sampling_context`` encodes once, ``denoise`` is one x0 prediction,
``camera_hands`` maps back to the camera frame). It implements
``s2hgrasp.sampling.GraspGenerator``.

Frames. The model re-centres every scene on its cloud centroid c (camera frame minus c) and
works there; inputs and outputs are in the caller's camera frame. Re-centring is a pure
translation, and the hand layer's translation is additive (``vertices = LBS(β, θ, R) + T``, R
about the wrist joint, which moves with the hand), so the hand maps by ``T' = T − c`` with
β, θ, R unchanged; a plane n·x + d = 0 maps to ``d' = d + n·c``; points to ``x − c``.

Training step (paper, sec. 3.3): normalize H_0 (``HandNormalizer``), draw t uniformly in
[0, T) and ε ~ N(0, I), H_t = sqrt(ᾱ_t) H_0 + sqrt(1 − ᾱ_t) ε (the standard form; the paper's
equation swaps ᾱ_t and 1 − ᾱ_t, a typo), predict Ĥ_0, and apply the losses of
``s2hgrasp.models.losses`` (cmap and penetration on the completed cloud P^C, plane loss against
the regressed table plane, detached so that only its own supervision moves the plane head).

Ablations: ``use_hand_encoder=False`` decodes the noised parameters as a single token;
``use_global_perception=False`` drops the GSP/GCP heads and their losses (P^C is then the input
object points alone).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any, Literal

import torch
from torch import nn

from s2hgrasp.diffusion.normalization import HandNormalizer, default_bounds
from s2hgrasp.diffusion.schedule import NoiseSchedule, make_schedule
from s2hgrasp.guidance.config import GuidanceConfig
from s2hgrasp.hand.params import HAND_DIM, TRANSL
from s2hgrasp.models.diffugrasp import DiffuGraspConfig, DiffuGraspDenoiser
from s2hgrasp.models.global_perception import CategoryHead, ShapeCompletionHead, TablePlaneHead
from s2hgrasp.models.losses import (
    LossWeights,
    S2HGraspLosses,
    cmap_loss,
    completed_cloud,
    completion_loss,
    param_loss,
    penetration_loss,
    plane_fit_loss,
    plane_loss,
    vertex_loss,
    vertex_normals,
)
from s2hgrasp.models.scene_encoder import SceneEncoder, SceneEncoderConfig, SceneEncoding
from s2hgrasp.objects import CATEGORIES
from s2hgrasp.sampling import (
    DiffusionContext,
    DiffusionSampling,
    GraspSamples,
    InputContract,
    SamplingConfig,
    sample_grasps,
)

__all__ = [
    "S2HGraspConfig",
    "S2HGraspNet",
    "GraspSamples",
    "DiffusionConfig",
    "GlobalPerceptionConfig",
    "build_model",
]


@dataclasses.dataclass
class DiffusionConfig:
    """Noise schedule, normalization box of the translation and sampling defaults."""

    schedule: Literal["cosine", "linear"] = "cosine"
    num_train_timesteps: int = 1000
    transl_bound: float = 0.25  # metres, half-width of the T box in the re-centred frame
    clip_x0: float | None = 1.5  # clamp Ĥ_0 (normalized) during sampling; None: no clamp
    sample_steps: int = 50
    eta: float = 0.0


@dataclasses.dataclass
class GlobalPerceptionConfig:
    """GSP decoder size and the thresholds of P^C and the hand losses (metres)."""

    num_coarse: int = 256
    grid_size: int = 2
    grid_scale: float = 0.01
    completion_threshold: float = 0.01  # θ: drop GSP points within this of the input object
    cmap_threshold: float = 0.01  # τ: contact-map radius
    cmap_mask_from: Literal["gt", "pred"] = "gt"
    penetration_max_dist: float = 0.02


@dataclasses.dataclass
class S2HGraspConfig:
    """Everything needed to rebuild the network (stored in every checkpoint).

    hand_model: "open" (the shipped hand) or a path to a MANO-format file, for ``build_model``.
    num_categories: GCP classes (default: the procedural library's categories).
    """

    hand_model: str = "open"
    num_categories: int = len(CATEGORIES)
    use_global_perception: bool = True
    use_hand_encoder: bool = True
    encoder: SceneEncoderConfig = dataclasses.field(default_factory=SceneEncoderConfig)
    denoiser: DiffuGraspConfig = dataclasses.field(default_factory=DiffuGraspConfig)
    perception: GlobalPerceptionConfig = dataclasses.field(default_factory=GlobalPerceptionConfig)
    diffusion: DiffusionConfig = dataclasses.field(default_factory=DiffusionConfig)
    loss: LossWeights = dataclasses.field(default_factory=LossWeights)


def _field(batch: Mapping[str, torch.Tensor] | Any, name: str) -> torch.Tensor:
    """A batch may be a dict of tensors or an object with tensor attributes (``SampleBatch``)."""
    try:
        return batch[name] if isinstance(batch, Mapping) else getattr(batch, name)
    except (KeyError, AttributeError):
        raise ValueError(f"batch has no field {name!r}") from None


class S2HGraspNet(nn.Module):
    """S2HGrasp. hand: the hand layer (``s2hgrasp.hand.load_hand``) or any module with
    ``forward_vector(H (B, 61)) -> .vertices (B, V, 3)``, ``faces (F, 3)`` closed and
    outward-oriented, and ``contact_vertex_ids (k,)``."""

    def __init__(self, cfg: S2HGraspConfig, hand: nn.Module) -> None:
        super().__init__()
        self.cfg = cfg
        self.hand = hand
        low, high = default_bounds(transl_bound=cfg.diffusion.transl_bound)
        self.normalizer = HandNormalizer(low, high)
        self.schedule: NoiseSchedule = make_schedule(
            cfg.diffusion.schedule, cfg.diffusion.num_train_timesteps
        )
        self.encoder = SceneEncoder(cfg.encoder)
        G = cfg.encoder.global_dim
        self.plane_head = TablePlaneHead(in_dim=G)
        if cfg.use_global_perception:
            p = cfg.perception
            self.gsp = ShapeCompletionHead(
                in_dim=G, num_coarse=p.num_coarse, grid_size=p.grid_size, grid_scale=p.grid_scale
            )
            self.gcp = CategoryHead(in_dim=G, num_categories=cfg.num_categories)
        self.denoiser = DiffuGraspDenoiser(
            cfg=cfg.denoiser,
            hand=hand,
            normalizer=self.normalizer,
            scene_dim=cfg.encoder.token_dim,
            global_dim=G,
            use_hand_encoder=cfg.use_hand_encoder,
            alphas_cumprod=self.schedule.alphas_cumprod,
        )

    # -- helpers ----------------------------------------------------------------------------
    @staticmethod
    def centroid(points: torch.Tensor) -> torch.Tensor:
        """points: (B, N, 3) -> (B, 3) the re-centring offset c (cloud centroid)."""
        return points.mean(dim=1)

    def encode(self, points: torch.Tensor) -> tuple[SceneEncoding, torch.Tensor]:
        """points: (B, N, 3) camera frame -> (encoding in the re-centred frame, c (B, 3))."""
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        c = self.centroid(points)
        return self.encoder(points - c[:, None]), c

    def _hand_vertices(self, H: torch.Tensor) -> torch.Tensor:
        dtype = self.hand_dtype
        return self.hand.forward_vector(H.to(dtype)).vertices.to(H.dtype)

    @property
    def hand_dtype(self) -> torch.dtype:
        return self.denoiser.hand_dtype

    def _zero(self, like: torch.Tensor) -> torch.Tensor:
        return like.new_zeros(())

    # -- training ---------------------------------------------------------------------------
    def forward(self, batch: Mapping[str, torch.Tensor] | Any) -> S2HGraspLosses:
        """Training losses of one batch (fields of ``make_synthetic_batch`` / ``SampleBatch``):
        points (B, N, 3), point_labels (B, N), object_points_full (B, M, 3), category (B,),
        hand (B, 61), table_plane (B, 4), all camera frame."""
        cfg = self.cfg
        points = _field(batch, "points").float()
        B = points.shape[0]
        labels = _field(batch, "point_labels")
        H_gt = _field(batch, "hand").float()
        plane_gt = _field(batch, "table_plane").float()
        if H_gt.shape != (B, HAND_DIM):
            raise ValueError(f"hand must be ({B}, {HAND_DIM}), got {tuple(H_gt.shape)}")
        scene, c = self.encode(points)
        p = points - c[:, None]
        H0 = H_gt.clone()
        H0[:, TRANSL] = H0[:, TRANSL] - c
        plane0 = torch.cat(
            [plane_gt[:, :3], plane_gt[:, 3:] + (plane_gt[:, :3] * c).sum(-1, keepdim=True)], -1
        )

        w = cfg.loss
        zero = self._zero(points)
        gsp = gcp = zero
        completion = None
        F_s = scene.global_feature
        if cfg.use_global_perception:
            full = _field(batch, "object_points_full").float() - c[:, None]
            comp = self.gsp(F_s)
            completion = comp.fine
            gsp = completion_loss(coarse=comp.coarse, fine=comp.fine, target=full)
            gcp = nn.functional.cross_entropy(self.gcp(F_s), _field(batch, "category").long())
        plane_pred = self.plane_head(F_s)
        plane_fit = plane_fit_loss(plane_pred, plane0)

        # Diffusion: x0-prediction on normalized parameters.
        x0 = self.normalizer.normalize(H0)
        t = torch.randint(0, self.schedule.num_train_timesteps, (B,), device=points.device)
        noise = torch.randn_like(x0)
        x_t = self.schedule.add_noise(x0, noise, t)
        x0_pred = self.denoiser(x_t, t, scene=scene)
        H_pred = self.normalizer.denormalize(x0_pred)

        v_pred = self._hand_vertices(H_pred)
        with torch.no_grad():
            v_gt = self._hand_vertices(H0)
        cloud, mask = completed_cloud(
            points=p,
            object_mask=labels == 1,
            completion=completion,
            threshold=cfg.perception.completion_threshold,
        )
        ids = self.hand.contact_vertex_ids
        l_param = param_loss(x0_pred, x0)
        l_vertex = vertex_loss(v_pred, v_gt)
        l_cmap = cmap_loss(
            pred_contact=v_pred[:, ids],
            gt_contact=v_gt[:, ids],
            object_points=cloud,
            object_mask=mask,
            threshold=cfg.perception.cmap_threshold,
            mask_from=cfg.perception.cmap_mask_from,
        )
        l_pen = penetration_loss(
            hand_vertices=v_pred,
            hand_normals=vertex_normals(v_pred, self.hand.faces),
            object_points=cloud,
            object_mask=mask,
            max_dist=cfg.perception.penetration_max_dist,
        )
        l_plane = plane_loss(hand_vertices=v_pred, plane=plane_pred.detach())
        total = (
            w.param * l_param
            + w.vertex * l_vertex
            + w.cmap * l_cmap
            + w.penetration * l_pen
            + w.plane * l_plane
            + w.gsp * gsp
            + w.gcp * gcp
            + w.plane_fit * plane_fit
        )
        return S2HGraspLosses(
            total=total,
            param=l_param,
            vertex=l_vertex,
            cmap=l_cmap,
            penetration=l_pen,
            plane=l_plane,
            gsp=gsp,
            gcp=gcp,
            plane_fit=plane_fit,
        )

    def gsp_pretrain_losses(self, batch: Mapping[str, torch.Tensor] | Any) -> S2HGraspLosses:
        """The paper's GSP pre-training stage: only λ_GSP·L_GSP (encoder + GSP head)."""
        if not self.cfg.use_global_perception:
            raise ValueError("GSP pre-training needs use_global_perception=True")
        points = _field(batch, "points").float()
        scene, c = self.encode(points)
        full = _field(batch, "object_points_full").float() - c[:, None]
        comp = self.gsp(scene.global_feature)
        gsp = completion_loss(coarse=comp.coarse, fine=comp.fine, target=full)
        z = self._zero(points)
        return S2HGraspLosses(
            total=self.cfg.loss.gsp * gsp,
            param=z,
            vertex=z,
            cmap=z,
            penetration=z,
            plane=z,
            gsp=gsp,
            gcp=z,
            plane_fit=z,
        )

    # -- sampling (the loop is ``s2hgrasp.sampling.sample_grasps``) -------------------------
    @property
    def input_contract(self) -> InputContract:
        """Scene clouds of any size (object + table points, xyz only); no labels needed."""
        return InputContract(num_points=None, needs_point_labels=False)

    @property
    def diffusion_sampling(self) -> DiffusionSampling:
        """The noise schedule, the default steps / η, the Ĥ_0 clamp and the normalizer."""
        d = self.cfg.diffusion
        return DiffusionSampling(
            schedule=self.schedule,
            steps=d.sample_steps,
            eta=d.eta,
            clip_x0=d.clip_x0,
            normalizer=self.normalizer,
        )

    @torch.no_grad()
    def sampling_context(self, points: torch.Tensor, *, num_grasps: int) -> DiffusionContext:
        """Encode B scenes once for K grasps each: the denoiser's memory (one per scene) and
        the heads' outputs in the camera frame. points: (B, N, 3) camera frame, metres."""
        points = points.float()
        B, K = points.shape[0], num_grasps
        scene, c = self.encode(points)
        memory = self.denoiser.memory(scene)  # B scenes' K/V, shared by their K grasps
        F_s = scene.global_feature
        plane = self.plane_head(F_s)
        plane = torch.cat(
            [plane[:, :3], plane[:, 3:] - (plane[:, :3] * c).sum(-1, keepdim=True)], -1
        )
        completion = logits = None
        if self.cfg.use_global_perception:
            completion = self.gsp(F_s).fine + c[:, None]
            logits = self.gcp(F_s)
        return DiffusionContext(
            num_scenes=B,
            num_grasps=K,
            centroid=c,
            memory=memory,
            table_plane=plane,
            completion=completion,
            category_logits=logits,
        )

    @torch.no_grad()
    def denoise(self, x: torch.Tensor, t: int, context: DiffusionContext) -> torch.Tensor:
        """x: (B·K, 61) normalized H_t at timestep t -> (B·K, 61) normalized Ĥ_0."""
        t_batch = torch.full((x.shape[0],), int(t), dtype=torch.long, device=x.device)
        return self.denoiser(x, t_batch, memory=context.memory)

    def camera_hands(self, x: torch.Tensor, context: DiffusionContext) -> torch.Tensor:
        """x: (B·K, 61) normalized hands of the re-centred frame -> (B, K, 61) camera frame
        (differentiable: guidance takes gradients through it)."""
        B, K = context.num_scenes, context.num_grasps
        H = self.normalizer.denormalize(x)
        c = context.centroid.repeat_interleave(K, dim=0)
        H = torch.cat([H[:, : TRANSL.start], H[:, TRANSL] + c], dim=-1)
        return H.view(B, K, HAND_DIM)

    @torch.no_grad()
    def sample(
        self,
        points: torch.Tensor,
        *,
        num_grasps: int = 1,
        generator: torch.Generator | None = None,
        point_labels: torch.Tensor | None = None,
        steps: int | None = None,
        eta: float | None = None,
        sampler: str = "ddim",
    ) -> GraspSamples:
        """K grasps per scene by DDIM, without guidance: ``sample_grasps`` with
        ``SamplingConfig(guidance=GuidanceConfig(mode="none"))``.

        points: (B, N, 3) float scene clouds, camera frame, metres. num_grasps: K; steps: DDIM
        steps (default ``cfg.diffusion.sample_steps``); eta: η (default ``cfg.diffusion.eta``);
        generator: for the start noise and η > 0 noise; point_labels: unused (xyz only).
        Returns ``GraspSamples`` in the caller's frame.
        """
        del point_labels
        config = SamplingConfig(
            sampler=sampler,  # type: ignore[arg-type]
            steps=steps,
            eta=eta,
            guidance=GuidanceConfig(mode="none"),
        )
        return sample_grasps(
            self, points, num_grasps=num_grasps, config=config, generator=generator
        )


def build_model(cfg: S2HGraspConfig, hand: nn.Module | None = None) -> S2HGraspNet:
    """The network of ``cfg``; ``hand`` defaults to ``load_hand(cfg.hand_model)``."""
    if hand is None:
        from s2hgrasp.hand import load_hand

        hand = load_hand(cfg.hand_model)
    return S2HGraspNet(cfg, hand)
