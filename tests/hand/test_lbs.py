"""Skinning and rotations against independent references (scipy Rotation loops, smplx)."""

from __future__ import annotations

import numpy as np
import pytest
import smplx.lbs
import torch
from hand_fixtures import PARENTS, make_synthetic_mano, reference_lbs
from scipy.spatial.transform import Rotation

from s2hgrasp.hand import HandLayer, read_hand_file
from s2hgrasp.hand.lbs import CHUNK, axis_angle_to_matrix, matrix_to_axis_angle


def _random_inputs(B: int, *, seed: int, dtype: torch.dtype) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    return {
        "betas": torch.randn(B, 10, generator=g, dtype=dtype),
        "hand_pose": 0.5 * torch.randn(B, 45, generator=g, dtype=dtype),
        "global_orient": 1.5 * torch.randn(B, 3, generator=g, dtype=dtype),
        "transl": 0.2 * torch.randn(B, 3, generator=g, dtype=dtype),
    }


def _layer(data: dict[str, np.ndarray], tmp_path, dtype: torch.dtype) -> HandLayer:
    path = tmp_path / "hand.npz"
    np.savez(path, **data)
    return HandLayer(read_hand_file(path), dtype=dtype)


@pytest.mark.parametrize("zero_posedirs", [False, True])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_skinning_matches_slow_reference(tmp_path, zero_posedirs, dtype):
    data = make_synthetic_mano(seed=3, zero_posedirs=zero_posedirs)
    hand = _layer(data, tmp_path, dtype)
    assert hand.has_posedirs == (not zero_posedirs)
    inputs = _random_inputs(2, seed=1, dtype=dtype)
    out = hand(**inputs)
    for b in range(2):
        ref_v, ref_j = reference_lbs(data, **{k: v[b].double().numpy() for k, v in inputs.items()})
        np.testing.assert_allclose(out.vertices[b].double().numpy(), ref_v, atol=1e-5, rtol=0)
        np.testing.assert_allclose(out.joints[b, :16].double().numpy(), ref_j, atol=1e-5, rtol=0)
        tips = ref_v[data["tip_vertex_ids"]]
        np.testing.assert_allclose(out.joints[b, 16:].double().numpy(), tips, atol=1e-5, rtol=0)


def test_skinning_matches_smplx_lbs(synthetic_mano, synthetic_hand):
    # B > CHUNK and not a multiple of it: exercises the chunked blend.
    B = CHUNK * 2 + 3
    inputs = _random_inputs(B, seed=2, dtype=torch.float64)
    d = {k: torch.as_tensor(v, dtype=torch.float64) for k, v in synthetic_mano.items()}
    V = d["v_template"].shape[0]
    verts, joints = smplx.lbs.lbs(
        betas=inputs["betas"],
        pose=torch.cat([inputs["global_orient"], inputs["hand_pose"]], dim=1),
        v_template=d["v_template"],
        shapedirs=d["shapedirs"],
        posedirs=d["posedirs"].reshape(V * 3, 135).T,
        J_regressor=d["J_regressor"],
        parents=torch.as_tensor(PARENTS),
        lbs_weights=d["weights"],
    )
    out = synthetic_hand(**inputs)
    shift = inputs["transl"].unsqueeze(1)
    # smplx's batch_rodrigues adds 1e-8 to every angle, hence 1e-7 and not machine precision.
    torch.testing.assert_close(out.vertices, verts + shift, atol=1e-7, rtol=0)
    torch.testing.assert_close(out.joints[:, :16], joints + shift, atol=1e-7, rtol=0)


def test_zero_pose_gives_template_and_shape_blend(synthetic_mano, synthetic_hand):
    # The file carries a non-zero hands_mean: θ = 0 must still be the flat template.
    assert synthetic_hand.hands_mean is not None and abs(synthetic_hand.hands_mean).sum() > 0
    zeros = {
        "hand_pose": torch.zeros(2, 45, dtype=torch.float64),
        "global_orient": torch.zeros(2, 3, dtype=torch.float64),
        "transl": torch.zeros(2, 3, dtype=torch.float64),
    }
    betas = torch.zeros(2, 10, dtype=torch.float64)
    betas[1] = torch.linspace(-2, 2, 10, dtype=torch.float64)
    out = synthetic_hand(betas=betas, **zeros)
    template = torch.as_tensor(synthetic_mano["v_template"])
    torch.testing.assert_close(out.vertices[0], template, atol=1e-12, rtol=0)
    shaped = template + torch.as_tensor(synthetic_mano["shapedirs"]) @ betas[1]
    torch.testing.assert_close(out.vertices[1], shaped, atol=1e-12, rtol=0)
    rest = torch.as_tensor(synthetic_mano["J_regressor"]) @ shaped
    torch.testing.assert_close(out.joints[1, :16], rest, atol=1e-12, rtol=0)
    torch.testing.assert_close(synthetic_hand.rest_joints(betas)[1], rest, atol=1e-12, rtol=0)


def test_translation_is_added_and_orientation_is_about_the_wrist(synthetic_hand):
    inputs = _random_inputs(3, seed=5, dtype=torch.float64)
    base = synthetic_hand(**{**inputs, "transl": torch.zeros(3, 3, dtype=torch.float64)})
    moved = synthetic_hand(**inputs)
    torch.testing.assert_close(moved.vertices, base.vertices + inputs["transl"][:, None])
    # The wrist joint does not move under any global orientation.
    wrist = synthetic_hand.rest_joints(inputs["betas"])[:, 0]
    torch.testing.assert_close(base.joints[:, 0], wrist, atol=1e-12, rtol=0)


def test_gradients_flow_to_all_inputs(synthetic_hand):
    inputs = _random_inputs(2, seed=7, dtype=torch.float64)
    for v in inputs.values():
        v.requires_grad_(True)
    out = synthetic_hand(**inputs)
    (out.vertices.square().sum() + out.joints.sin().sum()).backward()
    for name, v in inputs.items():
        assert v.grad is not None and torch.all(torch.isfinite(v.grad)), name
        assert v.grad.abs().sum() > 0, name


def test_gradcheck_small_model(tmp_path):
    data = make_synthetic_mano(seed=4)
    hand = _layer(data, tmp_path, torch.float64)
    inputs = _random_inputs(1, seed=8, dtype=torch.float64)
    inputs["hand_pose"][0, :3] = 0.0  # include the zero-angle branch of Rodrigues
    keys = list(inputs)

    def f(*args):
        out = hand(**dict(zip(keys, args, strict=True)))
        return out.vertices[:, ::37], out.joints

    args = tuple(v.clone().requires_grad_(True) for v in inputs.values())
    assert torch.autograd.gradcheck(f, args, eps=1e-6, atol=1e-6, fast_mode=True)


def test_axis_angle_to_matrix_matches_scipy():
    rng = np.random.default_rng(0)
    rotvecs = np.concatenate(
        [rng.standard_normal((50, 3)) * 2.0, 1e-9 * rng.standard_normal((5, 3)), np.zeros((1, 3))]
    )
    ours = axis_angle_to_matrix(torch.as_tensor(rotvecs)).numpy()
    np.testing.assert_allclose(ours, Rotation.from_rotvec(rotvecs).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_matrix_to_axis_angle_round_trip_including_near_pi(dtype):
    rng = np.random.default_rng(1)
    axes = rng.standard_normal((40, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = np.concatenate(
        [rng.uniform(0, np.pi, 20), np.pi - np.logspace(-8, -2, 10), np.logspace(-9, -3, 10)]
    )
    rotvecs = axes * angles[:, None]
    mats = torch.as_tensor(Rotation.from_rotvec(rotvecs).as_matrix(), dtype=dtype)
    back = matrix_to_axis_angle(mats)
    assert torch.all(back.norm(dim=1) <= np.pi + 1e-6)
    tol = 1e-10 if dtype == torch.float64 else 2e-6
    torch.testing.assert_close(axis_angle_to_matrix(back), mats, atol=tol, rtol=0)
    # Away from π the axis-angle itself is unique and must be recovered.
    away = angles < np.pi - 1e-3
    np.testing.assert_allclose(back.double().numpy()[away], rotvecs[away], atol=10 * tol)


def test_gradients_across_blend_chunks_match_single_hands(synthetic_hand):
    B = CHUNK + 5
    inputs = _random_inputs(B, seed=9, dtype=torch.float64)
    batched = {k: v.clone().requires_grad_(True) for k, v in inputs.items()}
    synthetic_hand(**batched).vertices.sin().sum().backward()
    for b in (0, CHUNK - 1, CHUNK, B - 1):
        single = {k: v[b : b + 1].clone().requires_grad_(True) for k, v in inputs.items()}
        synthetic_hand(**single).vertices.sin().sum().backward()
        for k in inputs:
            torch.testing.assert_close(batched[k].grad[b], single[k].grad[0], msg=f"{k}[{b}]")
