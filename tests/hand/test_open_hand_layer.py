"""The shipped open hand through the hand layer (skipped until the asset is built)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
import trimesh
from hand_fixtures import check_bend_geometry, check_zones, reference_lbs

from s2hgrasp.hand import load_hand, open_hand_path

pytestmark = pytest.mark.skipif(
    not open_hand_path().is_file(),
    reason=f"open hand asset not built yet ({open_hand_path()})",
)


@pytest.fixture(scope="module")
def open_hand():
    return load_hand("open", dtype=torch.float64)


@pytest.fixture(scope="module")
def open_data() -> dict[str, np.ndarray]:
    with np.load(open_hand_path()) as npz:
        return {k: npz[k] for k in npz.files}


def test_loads_with_rest_frame_conventions(open_hand):
    assert open_hand.name == "open"
    J = open_hand.joint_template.numpy()
    np.testing.assert_allclose(J[0], 0.0, atol=1e-6)  # wrist at the origin
    assert np.all(J[[3, 6, 9, 12], 0] > J[[1, 4, 7, 10], 0])  # fingers along +x
    assert J[13, 2] < 0 and J[1, 2] < J[7, 2]  # thumb and index on the -z side
    n = np.cross(J[1] - J[0], J[7] - J[0])
    assert n[1] < 0 and abs(n[1]) > 0.9 * np.linalg.norm(n)  # palm normal ≈ -y


def test_closed_faces_are_watertight(open_hand):
    mesh = trimesh.Trimesh(open_hand.v_template.numpy(), open_hand.faces.numpy(), process=False)
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0


def test_skinning_matches_slow_reference(open_hand, open_data):
    g = torch.Generator().manual_seed(0)
    inputs = {
        "betas": torch.randn(1, 10, generator=g, dtype=torch.float64),
        "hand_pose": 0.4 * torch.randn(1, 45, generator=g, dtype=torch.float64),
        "global_orient": torch.randn(1, 3, generator=g, dtype=torch.float64),
        "transl": 0.1 * torch.randn(1, 3, generator=g, dtype=torch.float64),
    }
    out = open_hand(**inputs)
    ref_v, ref_j = reference_lbs(open_data, **{k: v[0].numpy() for k, v in inputs.items()})
    np.testing.assert_allclose(out.vertices[0].numpy(), ref_v, atol=1e-5, rtol=0)
    np.testing.assert_allclose(out.joints[0, :16].numpy(), ref_j, atol=1e-5, rtol=0)


def test_bend_curls_toward_the_palm(open_hand):
    check_bend_geometry(open_hand)


def test_contact_zones(open_hand):
    check_zones(open_hand)
