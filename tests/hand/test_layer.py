"""HandLayer interface: keyword inputs, validation, forward_vector, devices, dtypes."""

from __future__ import annotations

import pytest
import torch

from s2hgrasp.hand import HAND_DIM, HandOutput, load_hand, split_hand_params


def _inputs(B: int, dtype=torch.float64) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(B)
    return {
        "betas": torch.randn(B, 10, generator=g, dtype=dtype),
        "hand_pose": 0.3 * torch.randn(B, 45, generator=g, dtype=dtype),
        "global_orient": torch.randn(B, 3, generator=g, dtype=dtype),
        "transl": torch.randn(B, 3, generator=g, dtype=dtype),
    }


def test_output_shapes_and_forward_vector(synthetic_hand):
    inputs = _inputs(5)
    out = synthetic_hand(**inputs)
    assert isinstance(out, HandOutput)
    V = synthetic_hand.num_vertices
    assert out.vertices.shape == (5, V, 3) and out.joints.shape == (5, 21, 3)
    assert out.rest_joints.shape == (5, 16, 3) and out.joint_rotations.shape == (5, 16, 3, 3)
    H = torch.cat([inputs[k] for k in ("betas", "hand_pose", "global_orient", "transl")], dim=1)
    assert H.shape[1] == HAND_DIM
    vec = synthetic_hand.forward_vector(H)
    torch.testing.assert_close(vec.vertices, out.vertices, atol=0, rtol=0)
    torch.testing.assert_close(
        synthetic_hand(**split_hand_params(H)).joints, out.joints, atol=0, rtol=0
    )
    # Each hand of a batch is independent of the others.
    single = synthetic_hand(**{k: v[2:3] for k, v in inputs.items()})
    torch.testing.assert_close(single.vertices[0], out.vertices[2])


def test_inputs_are_keyword_only_and_validated(synthetic_hand):
    inputs = _inputs(2)
    with pytest.raises(TypeError):
        synthetic_hand(*inputs.values())
    with pytest.raises(TypeError):
        synthetic_hand(**inputs, hand_poze=inputs["hand_pose"])
    bad_shape = {**inputs, "hand_pose": torch.zeros(2, 48, dtype=torch.float64)}
    with pytest.raises(ValueError, match=r"hand_pose must have shape \(B, 45\)"):
        synthetic_hand(**bad_shape)
    with pytest.raises(ValueError, match="batch sizes differ"):
        synthetic_hand(**{**inputs, "transl": torch.zeros(3, 3, dtype=torch.float64)})
    with pytest.raises(TypeError, match="betas has dtype torch.float32"):
        synthetic_hand(**{**inputs, "betas": inputs["betas"].float()})
    with pytest.raises(TypeError, match="torch.Tensor"):
        synthetic_hand(**{**inputs, "global_orient": [[0.0, 0.0, 0.0]] * 2})
    with pytest.raises(ValueError, match=r"\(B, 61\)"):
        synthetic_hand.forward_vector(torch.zeros(2, 58, dtype=torch.float64))


def test_float32_layer_agrees_with_float64(synthetic_npz, synthetic_hand):
    hand32 = load_hand(synthetic_npz)
    assert hand32.dtype == torch.float32 and hand32.faces.dtype == torch.long
    inputs = _inputs(4)
    out64 = synthetic_hand(**inputs)
    out32 = hand32(**{k: v.float() for k, v in inputs.items()})
    torch.testing.assert_close(out32.vertices.double(), out64.vertices, atol=2e-6, rtol=0)


def test_buffers_are_not_in_the_state_dict(synthetic_hand):
    # A model holding a hand layer must not copy the hand asset into its checkpoints.
    assert synthetic_hand.state_dict() == {}
    assert len(list(synthetic_hand.parameters())) == 0


@pytest.mark.gpu
@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs CUDA")
def test_cuda_matches_cpu(synthetic_npz):
    cpu = load_hand(synthetic_npz, dtype=torch.float64)
    gpu = load_hand(synthetic_npz, dtype=torch.float64, device="cuda")
    assert gpu.joint_limits.frames.is_cuda and gpu.contact_zones["palm"].is_cuda
    inputs = _inputs(3)
    out = gpu(**{k: v.cuda() for k, v in inputs.items()})
    torch.testing.assert_close(out.vertices.cpu(), cpu(**inputs).vertices, atol=1e-10, rtol=0)
    H = torch.cat(list(inputs.values()), dim=1).cuda().requires_grad_(True)
    gpu.forward_vector(H).vertices.sum().backward()
    assert torch.isfinite(H.grad).all()
    assert gpu.joint_limits.penalty(H[:, 10:55]).device.type == "cuda"
