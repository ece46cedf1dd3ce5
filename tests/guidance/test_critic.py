"""The holding critic (``s2hgrasp.guidance.critic``): its frame and inputs against direct
computations, its invariance to where the camera stands, the AUC against a rank formula, the
selection against a hand count, fitting a rule it can learn, and clear errors on bad files."""

import math

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation
from scipy.stats import rankdata

from s2hgrasp.guidance.critic import (
    HoldingCritic,
    critic_features,
    critic_frame,
    critic_hand_ids,
    fit_critic,
    load_critic,
    pick_object_points,
    roc_auc,
    save_critic,
    selection_stats,
)
from s2hgrasp.hand import load_hand


def _scene(seed=0):
    g = torch.Generator().manual_seed(seed)
    plane = torch.tensor([[0.0, -1.0, 0.0, 0.2]])  # table y = 0.2, up is −y (camera frame)
    obj = torch.rand(1, 300, 3, generator=g) * torch.tensor([0.06, 0.1, 0.06])
    obj = obj + torch.tensor([0.05, 0.1, 0.6])
    hand = obj.mean(1)[:, None, None] + 0.05 * torch.randn(1, 3, 40, 3, generator=g)
    return hand, obj, plane


def test_frame_is_upright_and_faces_the_camera():
    _, obj, plane = _scene()
    R, origin = critic_frame(obj, plane)
    assert torch.allclose(R[0] @ R[0].T, torch.eye(3), atol=1e-6)
    assert math.isclose(float(torch.linalg.det(R[0])), 1.0, abs_tol=1e-6)
    assert torch.allclose(R[0, 2], torch.tensor([0.0, -1.0, 0.0]))  # z is the table normal
    c = obj.mean(1)[0]
    assert math.isclose(float(origin[0, 1]), 0.2, abs_tol=1e-6)  # on the table
    assert torch.allclose(origin[0, [0, 2]], c[[0, 2]], atol=1e-6)  # under the centroid
    toward = torch.tensor([-c[0], 0.0, -c[2]])  # horizontal, from the centroid to the camera
    assert torch.allclose(R[0, 0], toward / toward.norm(), atol=1e-6)


def test_frame_of_a_camera_straight_above():
    plane = torch.tensor([[0.0, 0.0, -1.0, 0.5]])  # table z = 0.5 below a camera looking down
    obj = torch.tensor([[[0.0, 0.0, 0.45], [0.01, 0.0, 0.45], [-0.01, 0.0, 0.45]]])
    R, _ = critic_frame(obj, plane)
    assert torch.all(torch.isfinite(R))
    assert torch.allclose(R[0] @ R[0].T, torch.eye(3), atol=1e-6)


def test_features_match_a_direct_computation():
    hand, obj, plane = _scene(1)
    hf, of = critic_features(hand, obj, plane)
    R, o = critic_frame(obj, plane)
    h = ((hand[0, 2] - o[0]) @ R[0].T).numpy()
    p = ((obj[0] - o[0]) @ R[0].T).numpy()
    d = np.linalg.norm(h[:, None] - p[None], axis=-1)
    i = 17
    j = d[i].argmin()
    expect = np.concatenate([h[i] * 10, (p[j] - h[i]) * 30, [d[i, j] * 30]])
    np.testing.assert_allclose(hf[0, 2, i].numpy(), expect, atol=1e-5)
    k = 123
    m = d[:, k].argmin()
    expect = np.concatenate([p[k] * 10, (h[m] - p[k]) * 30, [d[m, k] * 30]])
    np.testing.assert_allclose(of[0, 2, k].numpy(), expect, atol=1e-5)


def test_features_do_not_depend_on_how_the_camera_is_turned():
    hand, obj, plane = _scene(2)
    Q = torch.as_tensor(
        Rotation.from_euler("xyz", [0.3, -1.1, 0.7]).as_matrix(), dtype=torch.float32
    )
    turned = torch.cat([plane[:, :3] @ Q.T, plane[:, 3:]], 1)
    a = critic_features(hand, obj, plane)
    b = critic_features(hand @ Q.T, obj @ Q.T, turned)
    for x, y in zip(a, b, strict=True):
        assert torch.allclose(x, y, atol=1e-4)


def test_pick_object_points_subsets_or_repeats():
    pts = torch.arange(30.0).reshape(10, 3)
    g = torch.Generator().manual_seed(0)
    few = pick_object_points(pts, 4, generator=g)
    assert few.shape == (4, 3) and len({tuple(r) for r in few.tolist()}) == 4
    many = pick_object_points(pts, 25, generator=g)
    assert many.shape == (25, 3)
    assert {tuple(r) for r in many.tolist()} == {tuple(r) for r in pts.tolist()}
    with pytest.raises(ValueError, match="at least one"):
        pick_object_points(pts[:0], 4)


def test_auc_matches_the_rank_formula():
    rng = np.random.default_rng(0)
    score = rng.normal(size=200).round(1)  # with ties
    held = rng.random(200) < 0.3 + 0.4 * (score > 0)
    r = rankdata(score)
    p, n = held.sum(), (~held).sum()
    expect = (r[held].sum() - p * (p + 1) / 2) / (p * n)
    assert math.isclose(roc_auc(torch.tensor(score), torch.tensor(held)), expect, rel_tol=1e-9)
    assert math.isnan(roc_auc(torch.tensor([1.0, 2.0]), torch.tensor([True, True])))


def test_selection_takes_the_best_scored_grasp_of_each_scene():
    scene = torch.tensor([0, 0, 0, 1, 1])
    grasp = torch.tensor([1, 0, 2, 0, 1])  # drawn order: scene 0 first drew row 1
    disp = torch.tensor([5.0, 9.0, 1.0, 3.0, 2.0], dtype=torch.float64)
    depth = torch.tensor([0.1, 0.2, 0.3, 0.4, 0.5], dtype=torch.float64)
    score = torch.tensor([0.2, 0.1, 0.9, 0.5, 0.5])  # scene 1: a tie keeps the first drawn
    s = selection_stats(score=score, displacement=disp, depth=depth, scene=scene, grasp=grasp)
    assert s.scenes == 2
    assert math.isclose(s.first_displacement, (9.0 + 3.0) / 2)
    assert math.isclose(s.critic_displacement, (1.0 + 3.0) / 2)
    assert math.isclose(s.oracle_displacement, (1.0 + 2.0) / 2)
    assert math.isclose(s.first_depth, (0.2 + 0.4) / 2)
    assert math.isclose(s.critic_depth, (0.3 + 0.4) / 2)


@pytest.fixture(scope="module")
def hand():
    return load_hand("open")


def test_the_critic_learns_whether_the_hand_is_below_the_object(hand):
    """A rule the inputs carry: 'held' when the hand's points lie below the object's centroid
    (the critic's frame has z up). Fitted on some objects, it must rank others."""
    torch.manual_seed(0)
    g = torch.Generator().manual_seed(3)
    G, P, N = 320, 32, 64
    obj = torch.rand(G, N, 3, generator=g) * 0.08 + torch.tensor([0.0, 0.05, 0.6])
    plane = torch.tensor([[0.0, -1.0, 0.0, 0.2]]).expand(G, 4)
    centre = obj.mean(1)
    lift = torch.rand(G, generator=g) * 0.12 - 0.06  # metres above (−y) the centroid
    pts = centre[:, None] + 0.02 * torch.randn(G, P, 3, generator=g)
    pts[..., 1] -= lift[:, None]
    held = lift < 0
    hf, of = critic_features(pts[:, None], obj, plane)
    critic = HoldingCritic(torch.arange(P), hidden=32, embed=4)
    train = torch.arange(G) < 240
    history = fit_critic(
        critic, hand_features=hf[:, 0], object_features=of[:, 0], held=held, train=train,
        epochs=30, batch_size=32, lr=3e-3,
    )  # fmt: skip
    assert len(history) == 30
    assert history[-1]["loss"] < history[0]["loss"]
    assert history[-1]["val_auc"] > 0.9


def test_critic_hand_ids_and_score_shapes(hand):
    ids = critic_hand_ids(hand, 64)
    assert len(ids) == 64 and len(torch.unique(ids)) == 64
    assert torch.all(ids[1:] > ids[:-1])
    critic = HoldingCritic(ids, hidden=16, embed=4)
    H = torch.zeros(2, 3, 61)
    verts = hand.forward_vector(H.reshape(-1, 61)).vertices.reshape(2, 3, -1, 3)
    _, obj, plane = _scene()
    logits = critic.score(verts, obj.expand(2, -1, -1), plane.expand(2, -1))
    assert logits.shape == (2, 3) and torch.all(torch.isfinite(logits))


def test_save_and_load_round_trip_and_bad_files(tmp_path, hand):
    critic = HoldingCritic(critic_hand_ids(hand, 32), hidden=16, embed=4).eval()
    path = save_critic(critic, tmp_path / "c.pt", info={"note": "test"})
    back = load_critic(path)
    x, y = torch.randn(2, 32, 7), torch.randn(2, 50, 7)
    assert torch.equal(critic(x, y), back(x, y))
    assert back.info == {"note": "test"}
    with pytest.raises(FileNotFoundError, match="not found"):
        load_critic(tmp_path / "missing.pt")
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="could not be read"):
        load_critic(tmp_path / "junk.pt")
    torch.save({"format": "something else"}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="not a holding critic"):
        load_critic(tmp_path / "other.pt")


def test_guidance_config_checks_the_selection_and_the_critic_file(tmp_path):
    from s2hgrasp.guidance.config import GuidanceConfig

    GuidanceConfig(select="critic").validate()  # the shipped critic
    with pytest.raises(ValueError, match="select must be energy or critic"):
        GuidanceConfig(select="luck").validate()
    with pytest.raises(ValueError, match="no such file"):
        GuidanceConfig(select="critic", critic=str(tmp_path / "none.pt")).validate()


def test_the_shipped_critics_load_and_the_default_is_the_medium_one(hand):
    from s2hgrasp.pretrained import HOLDING_CRITIC, HOLDING_CRITIC_SMALL

    assert HOLDING_CRITIC.name == "holding_critic_medium.pt"
    for path, data in ((HOLDING_CRITIC, "medium_table"), (HOLDING_CRITIC_SMALL, "small_table")):
        critic = load_critic(path)
        assert critic.info["data"].endswith(data)
        assert torch.equal(critic.hand_ids, critic_hand_ids(hand, len(critic.hand_ids)))
