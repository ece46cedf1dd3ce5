"""The 61-vector helpers and the rigid transform of hand parameters."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from s2hgrasp.hand import join_hand_params, split_hand_params, transform_hand_params
from s2hgrasp.hand.params import BETAS, GLOBAL_ORIENT, HAND_DIM, HAND_POSE, TRANSL


def test_split_join_round_trip():
    H = torch.randn(4, HAND_DIM)
    parts = split_hand_params(H)
    assert {k: tuple(v.shape) for k, v in parts.items()} == {
        "betas": (4, 10),
        "hand_pose": (4, 45),
        "global_orient": (4, 3),
        "transl": (4, 3),
    }
    assert torch.equal(parts["hand_pose"], H[:, 10:55])
    assert torch.equal(join_hand_params(**parts), H)
    assert (BETAS.stop, HAND_POSE.stop, GLOBAL_ORIENT.stop, TRANSL.stop) == (10, 55, 58, 61)


def test_split_join_errors():
    with pytest.raises(ValueError, match=r"\(B, 61\)"):
        split_hand_params(torch.zeros(2, 60))
    with pytest.raises(ValueError, match="hand_pose"):
        join_hand_params(
            betas=torch.zeros(2, 10),
            hand_pose=torch.zeros(2, 44),
            global_orient=torch.zeros(2, 3),
            transl=torch.zeros(2, 3),
        )
    with pytest.raises(ValueError, match="batch sizes"):
        join_hand_params(
            betas=torch.zeros(2, 10),
            hand_pose=torch.zeros(2, 45),
            global_orient=torch.zeros(3, 3),
            transl=torch.zeros(2, 3),
        )


@pytest.mark.parametrize("per_sample", [True, False])
def test_transforming_parameters_equals_transforming_vertices(synthetic_hand, per_sample):
    B = 6
    g = torch.Generator().manual_seed(3)
    H = torch.randn(B, HAND_DIM, generator=g, dtype=torch.float64) * 0.4
    H[:, GLOBAL_ORIENT] *= 5.0  # orientations of all sizes, some past π before wrapping
    H[2, GLOBAL_ORIENT] = torch.tensor([0.0, 0.0, np.pi - 1e-6], dtype=torch.float64)
    n = B if per_sample else 1
    Rc = torch.as_tensor(np.stack([Rotation.random(random_state=s).as_matrix() for s in range(n)]))
    if per_sample:
        Rc[0] = torch.as_tensor(Rotation.from_rotvec([0.0, np.pi, 0.0]).as_matrix())
        axis = np.array([1.0, -2.0, 0.5]) / np.linalg.norm([1.0, -2.0, 0.5])
        Rc[1] = torch.as_tensor(Rotation.from_rotvec(axis * (np.pi - 1e-7)).as_matrix())
    tc = torch.randn(n, 3, generator=g, dtype=torch.float64)
    H2 = transform_hand_params(H, rotation=Rc, translation=tc, hand=synthetic_hand)
    assert torch.equal(H2[:, :55], H[:, :55])
    assert torch.all(H2[:, GLOBAL_ORIENT].norm(dim=1) <= np.pi + 1e-9)
    before = synthetic_hand.forward_vector(H)
    after = synthetic_hand.forward_vector(H2)
    expected = before.vertices @ Rc.expand(B, 3, 3).transpose(1, 2) + tc.expand(B, 3)[:, None]
    torch.testing.assert_close(after.vertices, expected, atol=1e-5, rtol=0)
    expected_joints = before.joints @ Rc.expand(B, 3, 3).transpose(1, 2) + tc.expand(B, 3)[:, None]
    torch.testing.assert_close(after.joints, expected_joints, atol=1e-5, rtol=0)


def test_naive_transform_is_wrong_when_the_wrist_is_off_origin(synthetic_hand):
    # Guards the test above: with J0(β) != 0 the naive T' = Rc T + tc misplaces the hand.
    H = torch.zeros(1, HAND_DIM, dtype=torch.float64)
    H[0, BETAS] = 3.0
    assert synthetic_hand.rest_joints(H[:, BETAS])[0, 0].norm() > 1e-3
    Rc = torch.as_tensor(Rotation.from_rotvec([0.0, 0.0, 2.0]).as_matrix())[None]
    tc = torch.zeros(1, 3, dtype=torch.float64)
    naive = H.clone()
    naive[:, GLOBAL_ORIENT] = torch.tensor([[0.0, 0.0, 2.0]], dtype=torch.float64)
    good = transform_hand_params(H, rotation=Rc, translation=tc, hand=synthetic_hand)
    target = synthetic_hand.forward_vector(H).vertices @ Rc[0].T
    assert (synthetic_hand.forward_vector(naive).vertices - target).abs().max() > 1e-3
    torch.testing.assert_close(synthetic_hand.forward_vector(good).vertices, target)


def test_transform_is_differentiable_and_validates(synthetic_hand):
    H = (0.3 * torch.randn(2, HAND_DIM, dtype=torch.float64)).requires_grad_(True)
    Rc = torch.as_tensor(Rotation.random(1, random_state=0).as_matrix()).requires_grad_(True)
    tc = torch.zeros(1, 3, dtype=torch.float64, requires_grad=True)
    transform_hand_params(H, rotation=Rc, translation=tc, hand=synthetic_hand).sum().backward()
    assert all(torch.isfinite(t.grad).all() and t.grad.abs().sum() > 0 for t in (H, Rc, tc))
    with pytest.raises(ValueError, match="rotation"):
        transform_hand_params(
            H.detach(),
            rotation=torch.eye(3)[None].expand(3, 3, 3),
            translation=tc,
            hand=synthetic_hand,
        )
    with pytest.raises(ValueError, match="translation"):
        transform_hand_params(
            H.detach(), rotation=Rc.detach(), translation=torch.zeros(2, 2), hand=synthetic_hand
        )
