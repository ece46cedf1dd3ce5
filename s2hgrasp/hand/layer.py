"""The hand layer: a differentiable MANO-format hand (nn.Module) and its loader.

``load_hand("open")`` gives the shipped license-free hand, ``load_hand(Path("MANO_RIGHT.pkl"))``
the official MANO model (user-supplied). Both run through one skinning path
(:mod:`s2hgrasp.hand.lbs`). Inputs follow smplx's names and meaning (``betas``,
``hand_pose``, ``global_orient``, ``transl``; vertices = LBS(β, θ, R) + T, R about the wrist
joint J0(β)).

flat_hand_mean: θ is used as given, θ = 0 is the flat hand. MANO files carry ``hands_mean``
(a slightly curled mean pose); it is NOT added (kept as ``HandLayer.hands_mean`` for anyone
converting poses from code that used ``flat_hand_mean=False``: θ_flat = θ + hands_mean).

Keypoints (``HandOutput.joints``, 21): the 16 posed joints in MANO order (wrist; index,
middle, pinky, ring, thumb 1-3), then the tip vertices of thumb, index, middle, ring, pinky.

Buffers are registered non-persistent: a model that holds a hand layer does not copy the hand
asset into its checkpoints (the hand is rebuilt from its file).
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from s2hgrasp.hand.lbs import kinematic_levels, linear_blend_skinning
from s2hgrasp.hand.limits import JointLimits
from s2hgrasp.hand.mano_io import HandModelData, HandModelError, read_hand_file
from s2hgrasp.hand.params import HAND_DIM, NUM_BETAS, split_hand_params
from s2hgrasp.hand.zones import ZONE_NAMES, contact_zones

OPEN_HAND_ASSET = "open_hand_right.npz"


@dataclass
class HandOutput:
    """Result of a hand layer forward pass (batch B, V vertices), metres."""

    vertices: Tensor  # (B, V, 3) posed, translated vertices
    joints: Tensor  # (B, 21, 3) 16 MANO joints + 5 tips (thumb, index, middle, ring, pinky)
    rest_joints: Tensor  # (B, 16, 3) J(β) in the rest pose, before any pose or translation
    joint_rotations: Tensor  # (B, 16, 3, 3) world rotation of each joint's frame


class HandLayer(nn.Module):
    """Differentiable MANO-format hand. Build with :func:`load_hand`.

    Attributes: ``faces`` (F, 3) long closed faces, ``faces_open`` as in the file,
    ``tip_vertex_ids`` (5,), ``contact_zones`` (name -> ids), ``contact_vertex_ids``,
    ``joint_limits`` (:class:`JointLimits`), ``name``, ``num_vertices``.
    """

    def __init__(self, model: HandModelData, *, dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        if not dtype.is_floating_point:
            raise ValueError(f"hand layer dtype must be floating point, got {dtype}")
        self.name = model.name
        self.source = model.source
        V = model.v_template.shape[0]
        J = model.J_regressor.shape[0]
        self.num_vertices = V

        def buf(name: str, value: np.ndarray, tensor_dtype: torch.dtype = dtype) -> None:
            self.register_buffer(name, torch.as_tensor(value, dtype=tensor_dtype), persistent=False)

        joint_template = model.J_regressor @ model.v_template  # (J, 3)
        joint_shapedirs = np.einsum("jv,vcs->jcs", model.J_regressor, model.shapedirs)
        # Weights are renormalised (files sum to 1 within 1e-3; this makes folding the
        # translation into the joint transforms exact to rounding).
        weights = model.weights / model.weights.sum(axis=1, keepdims=True)
        buf("v_template", model.v_template)  # (V, 3)
        buf("J_regressor", model.J_regressor)  # (16, V)
        buf("weights", weights)  # (V, 16)
        buf("joint_template", joint_template)  # (16, 3)
        buf("joint_shapedirs", joint_shapedirs.reshape(J * 3, NUM_BETAS).T.copy())  # (10, 3J)
        # Component-major copies for the skinning path (see s2hgrasp.hand.lbs).
        buf("_v_template_cm", model.v_template.T.copy())  # (3, V)
        buf("_shapedirs_cm", model.shapedirs.transpose(2, 1, 0).reshape(NUM_BETAS, 3 * V))
        buf("_weights_t", weights.T.copy())  # (16, V)
        # The pose blend is exact to skip when the model has no pose-corrective shapes.
        self.has_posedirs = bool(np.any(model.posedirs != 0))
        posedirs = model.posedirs.transpose(2, 1, 0).reshape(-1, 3 * V)  # (135, 3V)
        buf("_posedirs_cm", posedirs if self.has_posedirs else np.zeros(0))
        buf("parents", model.parents, torch.long)
        buf("faces", model.faces, torch.long)
        buf("faces_open", model.faces_open, torch.long)
        buf("tip_vertex_ids", model.tip_vertex_ids, torch.long)
        self.hands_mean = None if model.hands_mean is None else model.hands_mean.copy()

        self._levels = kinematic_levels(model.parents.tolist())
        for d, (children, parents) in enumerate(self._levels):
            buf(f"_level{d}_children", np.asarray(children), torch.long)
            buf(f"_level{d}_parents", np.asarray(parents), torch.long)

        # Rest-pose (β = 0, θ = 0) geometry for limits and zones.
        rest_vertices = model.v_template
        try:
            self.joint_limits = JointLimits.from_rest(
                rest_joints=joint_template,
                parents=model.parents,
                tip_positions=rest_vertices[model.tip_vertex_ids],
                dtype=dtype,
            )
            zones = contact_zones(
                vertices=rest_vertices,
                faces=model.faces,
                weights=model.weights,
                rest_joints=joint_template,
            )
        except ValueError as exc:
            raise HandModelError(f"{model.source}: not a plausible right hand: {exc}") from None
        for zone, ids in zones.items():
            buf(f"_zone_{zone}", ids, torch.long)
        union = np.unique(np.concatenate(list(zones.values()))).astype(np.int64)
        buf("contact_vertex_ids", union, torch.long)

    # ----------------------------------------------------------------------------------------
    @property
    def dtype(self) -> torch.dtype:
        return self.v_template.dtype

    @property
    def device(self) -> torch.device:
        return self.v_template.device

    @property
    def contact_zones(self) -> dict[str, Tensor]:
        """name -> (k,) long vertex ids: "palm", "thumb_1" … "pinky_3"."""
        return {zone: getattr(self, f"_zone_{zone}") for zone in ZONE_NAMES}

    def _levels_on_device(self) -> list[tuple[Tensor, Tensor]]:
        return [
            (getattr(self, f"_level{d}_children"), getattr(self, f"_level{d}_parents"))
            for d in range(len(self._levels))
        ]

    def _check_input(self, name: str, value: Tensor, width: int) -> None:
        if not isinstance(value, Tensor):
            raise TypeError(f"{name} must be a torch.Tensor, got {type(value).__name__}")
        if value.ndim != 2 or value.shape[1] != width:
            raise ValueError(f"{name} must have shape (B, {width}), got {tuple(value.shape)}")
        if value.dtype != self.dtype:
            raise TypeError(f"{name} has dtype {value.dtype}, the hand layer is {self.dtype}")
        if value.device != self.device:
            raise ValueError(f"{name} is on {value.device}, the hand layer is on {self.device}")

    def rest_joints(self, betas: Tensor) -> Tensor:
        """betas: (B, 10). Returns (B, 16, 3) J(β) in the rest pose; [:, 0] is the wrist J0."""
        self._check_input("betas", betas, NUM_BETAS)
        J = self.joint_template.shape[0]
        return self.joint_template + (betas @ self.joint_shapedirs).view(-1, J, 3)

    def forward(
        self,
        *,
        betas: Tensor,
        hand_pose: Tensor,
        global_orient: Tensor,
        transl: Tensor,
        vertex_ids: Tensor | None = None,
    ) -> HandOutput:
        """Pose hands.

        betas: (B, 10) shape; hand_pose: (B, 45) axis-angle of the 15 finger joints (MANO
        order, θ = 0 flat hand); global_orient: (B, 3) axis-angle about the wrist joint;
        transl: (B, 3) metres, added to every output point. All in the layer's dtype/device.
        vertex_ids: (V',) long or None; skin only these vertices (faster when a caller needs
        a subset): ``vertices`` is then (B, V', 3), equal to ``vertices[:, vertex_ids]`` of
        the full output; the joints are unchanged.
        """
        self._check_input("betas", betas, NUM_BETAS)
        self._check_input("hand_pose", hand_pose, 45)
        self._check_input("global_orient", global_orient, 3)
        self._check_input("transl", transl, 3)
        sizes = {betas.shape[0], hand_pose.shape[0], global_orient.shape[0], transl.shape[0]}
        if len(sizes) != 1:
            raise ValueError(
                "batch sizes differ: betas, hand_pose, global_orient, transl have "
                f"{betas.shape[0]}, {hand_pose.shape[0]}, {global_orient.shape[0]}, "
                f"{transl.shape[0]}"
            )
        B = betas.shape[0]
        pose = torch.cat((global_orient, hand_pose), dim=1).view(B, -1, 3)  # (B, 16, 3)
        v_cm, shape_cm, w_t = self._v_template_cm, self._shapedirs_cm, self._weights_t
        pose_cm = self._posedirs_cm if self.has_posedirs else None
        tips = self.tip_vertex_ids
        if vertex_ids is not None:
            V = self.num_vertices
            if not isinstance(vertex_ids, Tensor) or vertex_ids.ndim != 1:
                raise ValueError("vertex_ids must be a 1-D tensor of vertex ids")
            sel = torch.cat(
                (vertex_ids.to(self.device, torch.long), tips)
            )  # the tips give the keypoints
            n = len(sel)
            # Component-major layouts (index c V + v): pick the columns of each component.
            v_cm = v_cm[:, sel]
            shape_cm = shape_cm.view(-1, 3, V)[:, :, sel].reshape(-1, 3 * n)
            if pose_cm is not None:
                pose_cm = pose_cm.view(-1, 3, V)[:, :, sel].reshape(-1, 3 * n)
            w_t = w_t[:, sel]
            tips = torch.arange(len(vertex_ids), n, device=self.device)
        res = linear_blend_skinning(
            betas=betas,
            pose=pose,
            transl=transl,
            v_template_cm=v_cm,
            shapedirs_cm=shape_cm,
            posedirs_cm=pose_cm,
            joint_template=self.joint_template,
            joint_shapedirs=self.joint_shapedirs,
            weights_t=w_t,
            levels=self._levels_on_device(),
        )
        joints = torch.cat((res.joints, res.vertices[:, tips]), dim=1)
        vertices = res.vertices if vertex_ids is None else res.vertices[:, : len(vertex_ids)]
        return HandOutput(
            vertices=vertices,
            joints=joints,
            rest_joints=res.rest_joints,
            joint_rotations=res.rotations,
        )

    def forward_vector(self, H: Tensor, *, vertex_ids: Tensor | None = None) -> HandOutput:
        """H: (B, 61) = [betas | hand_pose | global_orient | transl]; vertex_ids as in
        :meth:`forward`."""
        if not isinstance(H, Tensor) or H.ndim != 2 or H.shape[1] != HAND_DIM:
            shape = tuple(H.shape) if isinstance(H, Tensor) else type(H).__name__
            raise ValueError(f"hand parameters must have shape (B, {HAND_DIM}), got {shape}")
        return self(**split_hand_params(H), vertex_ids=vertex_ids)

    def extra_repr(self) -> str:
        return (
            f"name={self.name!r}, vertices={self.num_vertices}, faces={len(self.faces)}, "
            f"posedirs={'yes' if self.has_posedirs else 'none'}"
        )


def open_hand_path() -> Path:
    """Path of the shipped open hand asset (it may not exist in a partial checkout)."""
    return Path(str(resources.files("s2hgrasp.hand") / "assets" / OPEN_HAND_ASSET))


def hand_model_name(name_or_path: str | Path) -> str:
    """What files record as the hand model: "open", or the MANO-format file's name (no folder)."""
    return Path(name_or_path).name


def load_hand(
    name_or_path: str | Path,
    *,
    device: str | torch.device | None = None,
    dtype: torch.dtype = torch.float32,
) -> HandLayer:
    """Build a hand layer.

    name_or_path: "open" for the shipped open hand, or a path to a MANO-format ``.pkl``
    (e.g. the official MANO_RIGHT.pkl) or ``.npz``, as a str or Path: a ``--hand`` argument
    or a config's ``hand`` / ``hand_model`` value goes in as it is.
    Raises HandModelError (a ValueError) naming the file for anything unreadable.
    """
    if isinstance(name_or_path, str) and name_or_path == "open":
        path = open_hand_path()
        if not path.is_file():
            raise HandModelError(f"{path}: the open hand asset is missing from this install")
        model = read_hand_file(path, name="open")
    elif isinstance(name_or_path, str | Path):
        model = read_hand_file(Path(name_or_path))
    else:
        raise TypeError(f"name_or_path must be 'open' or a path, got {type(name_or_path).__name__}")
    layer = HandLayer(model, dtype=dtype)
    return layer if device is None else layer.to(device)
