"""GraspCVAE (GC): the conditional VAE of GraspTTA (Jiang et al., ICCV 2021), without TTA.

As in the S2HGrasp paper's comparison (sec. 5, "Comparing with GraspCVAE"), only the CVAE is
used: no ContactNet and no test-time adaptation. The condition is the single-view *scene*
cloud (object + table points), the same input S2HGrasp gets.

Architecture (GraspTTA's, sizes configurable):
- object encoder: PointNet on the scene cloud, re-centred on its centroid -> F_o;
- CVAE encoder (training only): PointNet on the posed ground-truth hand vertices (a fixed,
  well-spread subset) -> F_h; an MLP on [F_o, F_h] gives μ and log σ² of a 64-d latent;
- decoder: an MLP on [F_o, z] -> the 61 hand parameters, predicted *normalized*
  (``HandNormalizer``, the same box as DiffuGrasp) and mapped back.
At test time z ~ N(0, I) (the prior), one draw per grasp.

Losses (``GraspCVAELosses``): GraspTTA trains with a reconstruction term on the MANO
parameters and on the mesh vertices, the KL divergence, a penetration loss and a contact
consistency loss. Here: ``param`` = L1 on the normalized 61-vector and ``vertex`` = mean
squared vertex distance (the same terms as S2HGrasp's L_param / L_V, so the comparison isolates
the generator), ``kl`` = KL(q(z|·) ‖ N(0, I)) summed over latent dimensions and averaged over
the batch, and the optional ``cmap`` and ``penetration`` terms of ``s2hgrasp.models.losses``
computed on the *input* object points (GC has no completion; a weight of 0 turns them off).
GC has no table-plane head and no plane loss, as in GraspTTA.

Frames: like ``S2HGraspNet``, the model works in the cloud-centroid frame (translation only:
T' = T − c) and returns grasps in the caller's camera frame.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import torch
from torch import nn

from s2hgrasp.diffusion.normalization import HandNormalizer, default_bounds
from s2hgrasp.hand.params import HAND_DIM, TRANSL
from s2hgrasp.models.baselines.pointnet import PointNetEncoder
from s2hgrasp.models.hand_encoder import select_vertex_subset
from s2hgrasp.models.losses import (
    cmap_loss,
    param_loss,
    penetration_loss,
    vertex_loss,
    vertex_normals,
)
from s2hgrasp.sampling import GraspSamples, InputContract

__all__ = [
    "GraspCVAE",
    "GraspCVAEConfig",
    "GraspCVAELossWeights",
    "GraspCVAELosses",
    "batch_field",
    "gaussian_kl",
]


@dataclasses.dataclass
class GraspCVAELossWeights:
    """λ of each GraspCVAE term (module docstring). param / vertex / cmap / penetration match
    S2HGrasp's View-S2HGD weights; kl = 1 balances a 64-d KL of ~10–50 nats against the
    reconstruction terms."""

    param: float = 300.0
    vertex: float = 15.0
    kl: float = 1.0
    cmap: float = 300.0
    penetration: float = 15.0


@dataclasses.dataclass
class GraspCVAEConfig:
    """Sizes of GraspCVAE (stored in every checkpoint). Lengths in metres.

    Defaults follow GraspTTA's GraspCVAE: PointNet features of 1024 for the object and the
    hand, encoder MLP 1024+1024 -> 512 -> 256 -> (μ, log σ²), latent 64, decoder MLP
    1024+64 -> 256 -> 61.

    object_mlp / hand_mlp: PointNet widths of the scene and hand encoders; hand_vertices:
    size of the hand vertex subset the CVAE encoder sees; latent_dim: z; encoder_hidden /
    decoder_hidden: hidden widths of the posterior and decoder MLPs; transl_bound: half-width
    of the translation box of the normalization (re-centred frame).
    """

    latent_dim: int = 64
    object_mlp: tuple[int, ...] = (64, 128, 1024)
    hand_mlp: tuple[int, ...] = (64, 128, 1024)
    hand_vertices: int = 256
    encoder_hidden: tuple[int, ...] = (512, 256)
    decoder_hidden: tuple[int, ...] = (256,)
    transl_bound: float = 0.25
    cmap_threshold: float = 0.01
    penetration_max_dist: float = 0.02
    loss: GraspCVAELossWeights = dataclasses.field(default_factory=GraspCVAELossWeights)


@dataclasses.dataclass
class GraspCVAELosses:
    """Scalar loss terms and their weighted sum ``total`` (0-dim tensors)."""

    total: torch.Tensor
    param: torch.Tensor
    vertex: torch.Tensor
    kl: torch.Tensor
    cmap: torch.Tensor
    penetration: torch.Tensor


def batch_field(batch: Mapping[str, torch.Tensor] | Any, name: str) -> torch.Tensor:
    """A field of a batch dict or of a ``SampleBatch``; a clear error when missing."""
    try:
        return batch[name] if isinstance(batch, Mapping) else getattr(batch, name)
    except (KeyError, AttributeError):
        raise ValueError(f"batch has no field {name!r}") from None


def gaussian_kl(mu: torch.Tensor, logvar: torch.Tensor) -> torch.Tensor:
    """KL(N(μ, σ²) ‖ N(0, I)) per sample: mu, logvar (B, Z) -> (B,), summed over Z."""
    return 0.5 * (mu.pow(2) + logvar.exp() - 1.0 - logvar).sum(-1)


def _mlp(dims: tuple[int, ...]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for i in range(len(dims) - 1):
        layers.append(nn.Linear(dims[i], dims[i + 1]))
        if i < len(dims) - 2:
            layers.append(nn.LayerNorm(dims[i + 1]))
            layers.append(nn.ReLU(inplace=True))
    return nn.Sequential(*layers)


def _dtype_of(module: nn.Module) -> torch.dtype:
    for t in list(module.buffers()) + list(module.parameters()):
        if t.is_floating_point():
            return t.dtype
    return torch.float32


class GraspCVAE(nn.Module):
    """GraspTTA's GraspCVAE on scene clouds. hand: the hand layer (``load_hand``) or any module
    with ``forward_vector(H (B, 61)) -> .vertices (B, V, 3)``, ``faces`` and
    ``contact_vertex_ids``. Implements ``s2hgrasp.sampling.GraspGenerator``."""

    def __init__(self, cfg: GraspCVAEConfig, hand: nn.Module) -> None:
        super().__init__()
        if cfg.latent_dim < 1 or min((*cfg.encoder_hidden, *cfg.decoder_hidden), default=1) < 1:
            raise ValueError("GraspCVAE latent_dim and hidden widths must be positive")
        self.cfg = cfg
        self.hand = hand
        low, high = default_bounds(transl_bound=cfg.transl_bound)
        self.normalizer = HandNormalizer(low, high)
        self.object_encoder = PointNetEncoder(first=cfg.object_mlp)
        self.hand_encoder = PointNetEncoder(first=cfg.hand_mlp)
        with torch.no_grad():
            rest = hand.forward_vector(torch.zeros(1, HAND_DIM, dtype=self.hand_dtype)).vertices[0]
        ids = select_vertex_subset(rest.float().cpu(), cfg.hand_vertices)
        self.register_buffer("vertex_ids", ids, persistent=False)
        Fo, Fh = self.object_encoder.out_dim, self.hand_encoder.out_dim
        Z = cfg.latent_dim
        self.posterior = _mlp((Fo + Fh, *cfg.encoder_hidden, 2 * Z))
        self.decoder = _mlp((Fo + Z, *cfg.decoder_hidden, HAND_DIM))

    @property
    def hand_dtype(self) -> torch.dtype:
        return _dtype_of(self.hand)

    @property
    def input_contract(self) -> InputContract:
        """Scene clouds of any size (object + table points, xyz only); no labels needed."""
        return InputContract(num_points=None, needs_point_labels=False)

    def _hand_vertices(self, H: torch.Tensor) -> torch.Tensor:
        return self.hand.forward_vector(H.to(self.hand_dtype)).vertices.to(H.dtype)

    def decode(self, object_feature: torch.Tensor, z: torch.Tensor) -> torch.Tensor:
        """object_feature: (B, Fo); z: (B, Z) -> normalized Ĥ (B, 61)."""
        return self.decoder(torch.cat([object_feature, z], dim=-1))

    def forward(self, batch: Mapping[str, torch.Tensor] | Any) -> GraspCVAELosses:
        """Training losses. batch fields: points (B, N, 3), point_labels (B, N), hand (B, 61),
        camera frame (a dict or a ``SampleBatch``)."""
        cfg = self.cfg
        points = batch_field(batch, "points").float()
        labels = batch_field(batch, "point_labels")
        H_gt = batch_field(batch, "hand").float()
        B = points.shape[0]
        if H_gt.shape != (B, HAND_DIM):
            raise ValueError(f"hand must be ({B}, {HAND_DIM}), got {tuple(H_gt.shape)}")
        c = points.mean(dim=1)  # (B, 3) re-centring offset
        p = points - c[:, None]
        H0 = H_gt.clone()
        H0[:, TRANSL] = H0[:, TRANSL] - c
        x0 = self.normalizer.normalize(H0)

        f_o = self.object_encoder(p)  # (B, Fo)
        with torch.no_grad():
            v_gt = self._hand_vertices(H0)  # (B, V, 3)
        f_h = self.hand_encoder(v_gt[:, self.vertex_ids])  # (B, Fh)
        mu, logvar = self.posterior(torch.cat([f_o, f_h], dim=-1)).chunk(2, dim=-1)
        logvar = logvar.clamp(-20.0, 10.0)
        z = mu + torch.randn_like(mu) * (0.5 * logvar).exp()
        x0_pred = self.decode(f_o, z)
        H_pred = self.normalizer.denormalize(x0_pred)
        v_pred = self._hand_vertices(H_pred)

        w = cfg.loss
        zero = points.new_zeros(())
        l_param = param_loss(x0_pred, x0)
        l_vertex = vertex_loss(v_pred, v_gt)
        l_kl = gaussian_kl(mu, logvar).mean()
        mask = labels == 1
        ids = self.hand.contact_vertex_ids
        l_cmap = zero
        if w.cmap > 0:
            l_cmap = cmap_loss(
                pred_contact=v_pred[:, ids],
                gt_contact=v_gt[:, ids],
                object_points=p,
                object_mask=mask,
                threshold=cfg.cmap_threshold,
            )
        l_pen = zero
        if w.penetration > 0:
            l_pen = penetration_loss(
                hand_vertices=v_pred,
                hand_normals=vertex_normals(v_pred, self.hand.faces),
                object_points=p,
                object_mask=mask,
                max_dist=cfg.penetration_max_dist,
            )
        total = (
            w.param * l_param
            + w.vertex * l_vertex
            + w.kl * l_kl
            + w.cmap * l_cmap
            + w.penetration * l_pen
        )
        return GraspCVAELosses(
            total=total, param=l_param, vertex=l_vertex, kl=l_kl, cmap=l_cmap, penetration=l_pen
        )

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
    ) -> GraspSamples:
        """K grasps per scene, z drawn from the prior N(0, I), in one decoder pass.

        points: (B, N, 3) float scene clouds, camera frame, metres. num_grasps: K.
        generator: for z. point_labels: unused (GC sees xyz). steps, eta: accepted for the
        diffusion models' signature and unused. Guidance and refinement are
        ``s2hgrasp.sampling.sample_grasps``'s. Runs in eval mode (restored afterwards).
        Returns ``GraspSamples`` (hand (B, K, 61); no plane, completion or categories).
        """
        del steps, eta, point_labels
        if num_grasps < 1:
            raise ValueError(f"num_grasps must be >= 1, got {num_grasps}")
        if points.dim() != 3 or points.shape[-1] != 3:
            raise ValueError(f"points must be (B, N, 3), got {tuple(points.shape)}")
        was_training = self.training
        self.eval()
        try:
            points = points.float()
            B, K = points.shape[0], num_grasps
            c = points.mean(dim=1)
            f_o = self.object_encoder(points - c[:, None]).repeat_interleave(K, dim=0)
            gen_device = generator.device if generator is not None else points.device
            z = torch.randn(B * K, self.cfg.latent_dim, generator=generator, device=gen_device)
            H = self.normalizer.denormalize(self.decode(f_o, z.to(points.device)))
            H[:, TRANSL] = H[:, TRANSL] + c.repeat_interleave(K, dim=0)
            return GraspSamples(hand=H.view(B, K, HAND_DIM))
        finally:
            self.train(was_training)
