"""A learned holding critic: the chance that a hand holds the object, from the cloud alone.

Whether a fixed hand keeps an object from falling turns on more than any energy of the visible
surface can say (the README's "Why refined hands do not hold"): where the fingers wrap the
unseen back, whether something supports the object from below. The critic learns it from
simulation, as grasp evaluators of 6-DoF grasping do (6-DOF GraspNet's evaluator, Mousavian et
al. ICCV 2019): ``scripts/train_critic.py`` draws refined grasps on the training scenes of a
built dataset, simulates each against the true mesh (the metric protocol of
``s2hgrasp.metrics``) and fits the critic to "the object moved less than ``HELD_CM``". At
sampling time the critic sees only what a user has: the hand and the observed object points
with the table plane; never the true mesh.

Inputs, in the critic's frame (:func:`critic_frame`: origin under the observed points'
centroid on the table, z up along the table normal, x the horizontal direction toward the
camera, so "the unseen back" is always −x and "below" always −z):

- ``NUM_HAND_POINTS`` hand vertices (a fixed subset; each gets a learned embedding, so the
  network knows a fingertip from the palm): position, the offset to the nearest observed
  object point and its length;
- ``NUM_OBJECT_POINTS`` observed object points: position, the offset to the nearest of those
  hand vertices and its length.

Two PointNets (shared MLPs, max and mean pooled) and a small head give one logit per grasp.
Used by :func:`s2hgrasp.sampling.keep_best` when ``GuidanceConfig.select == "critic"``.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import torch
from torch import Tensor, nn

from s2hgrasp.geometry.knn import farthest_point_sample

__all__ = [
    "CRITIC_FORMAT",
    "HELD_CM",
    "NUM_HAND_POINTS",
    "NUM_OBJECT_POINTS",
    "HoldingCritic",
    "critic_features",
    "critic_frame",
    "cached_critic",
    "candidate_features",
    "critic_hand_ids",
    "fit_critic",
    "holding_objective",
    "holding_probability",
    "roc_auc",
    "selection_stats",
    "SelectionStats",
    "load_critic",
    "pick_object_points",
    "save_critic",
]

NUM_HAND_POINTS = 256
NUM_OBJECT_POINTS = 512
HELD_CM = 2.0  # the label: the object moved less than this in simulation
CRITIC_FORMAT = "s2hgrasp-holding-critic-1"
# Feature scales: positions in decimetres, offsets and distances in units of 1/30 m, so that
# the inputs are of order one.
_SCALE = (10.0, 10.0, 10.0, 30.0, 30.0, 30.0, 30.0)


def critic_frame(object_points: Tensor, plane: Tensor) -> tuple[Tensor, Tensor]:
    """(R (B, 3, 3), origin (B, 3)): local = (p − origin) @ Rᵀ. object_points: (B, N, 3) camera
    frame (the camera at the origin); plane: (B, 4) n·x + d = 0 with n up. Rows of R: x, the
    horizontal direction from the points' centroid toward the camera; y = z × x; z = n."""
    n = plane[:, :3] / plane[:, :3].norm(dim=1, keepdim=True).clamp_min(1e-12)
    d = plane[:, 3] / plane[:, :3].norm(dim=1).clamp_min(1e-12)
    c = object_points.mean(1)
    origin = c - ((c * n).sum(1) + d)[:, None] * n
    to_camera = -c
    x = to_camera - (to_camera * n).sum(1, keepdim=True) * n
    # a camera straight above the centroid: any horizontal direction will do
    fallback = torch.linalg.cross(n, torch.tensor([1.0, 0.0, 0.0]).to(n).expand_as(n), dim=1)
    fallback = torch.where(
        fallback.norm(dim=1, keepdim=True) > 1e-6,
        fallback,
        torch.linalg.cross(n, torch.tensor([0.0, 1.0, 0.0]).to(n).expand_as(n), dim=1),
    )
    x = torch.where(x.norm(dim=1, keepdim=True) > 1e-9, x, fallback)
    x = x / x.norm(dim=1, keepdim=True)
    y = torch.linalg.cross(n, x, dim=1)
    return torch.stack([x, y, n], dim=1), origin


def critic_features(
    hand_points: Tensor, object_points: Tensor, plane: Tensor
) -> tuple[Tensor, Tensor]:
    """Per-point inputs of :class:`HoldingCritic` (module docstring).

    hand_points: (B, K, P, 3) the scored hand vertices of K grasps per scene; object_points:
    (B, N, 3) observed object points; plane: (B, 4). Returns (B, K, P, 7) and (B, K, N, 7)."""
    R, origin = critic_frame(object_points, plane)
    obj = torch.einsum("bij,bnj->bni", R, object_points - origin[:, None])
    hnd = torch.einsum("bij,bkpj->bkpi", R, hand_points - origin[:, None, None])
    B, K, P, _ = hnd.shape
    objk = obj[:, None].expand(B, K, -1, -1)
    dist = torch.cdist(hnd, objk)  # (B, K, P, N)
    d_h, i_h = dist.min(3)
    d_o, i_o = dist.min(2)
    near_o = torch.gather(objk, 2, i_h[..., None].expand(-1, -1, -1, 3))
    near_h = torch.gather(hnd, 2, i_o[..., None].expand(-1, -1, -1, 3))
    scale = torch.tensor(_SCALE, dtype=hnd.dtype, device=hnd.device)
    hf = torch.cat([hnd, near_o - hnd, d_h[..., None]], -1) * scale
    of = torch.cat([objk, near_h - objk, d_o[..., None]], -1) * scale
    return hf, of


def critic_hand_ids(hand: Any, num_points: int = NUM_HAND_POINTS) -> Tensor:
    """(num_points,) sorted vertex ids of the rest hand, farthest-point sampled (deterministic:
    the first point is vertex 0)."""
    with torch.no_grad():
        rest = hand.forward_vector(torch.zeros(1, 61)).vertices[0].float()
    ids = farthest_point_sample(rest[None], num_points)[0]
    return torch.sort(ids).values


def pick_object_points(
    points: Tensor, count: int = NUM_OBJECT_POINTS, *, generator: torch.Generator | None = None
) -> Tensor:
    """(count, 3) of one scene's (M, 3) observed object points: a random subset, or every point
    and random repeats when there are fewer."""
    m = len(points)
    if m == 0:
        raise ValueError("the critic needs at least one observed object point")
    dev = generator.device if generator is not None else points.device
    if m >= count:
        idx = torch.randperm(m, generator=generator, device=dev)[:count]
    else:
        extra = torch.randint(m, (count - m,), generator=generator, device=dev)
        idx = torch.cat([torch.arange(m, device=dev), extra])
    return points[idx.to(points.device)]


class HoldingCritic(nn.Module):
    """logit(P(held)) of K grasps per scene (module docstring). hand_ids: (P,) the hand
    vertices it reads; hidden: width of the point MLPs."""

    def __init__(self, hand_ids: Tensor, *, hidden: int = 128, embed: int = 16) -> None:
        super().__init__()
        self.register_buffer("hand_ids", torch.as_tensor(hand_ids, dtype=torch.long))
        self.hidden, self.embed = hidden, embed
        P = len(self.hand_ids)
        self.vertex_embedding = nn.Embedding(P, embed)
        self.hand_mlp = nn.Sequential(
            nn.Linear(7 + embed, 64), nn.ReLU(), nn.Linear(64, hidden), nn.ReLU(),
            nn.Linear(hidden, hidden),
        )  # fmt: skip
        self.object_mlp = nn.Sequential(
            nn.Linear(7, 64), nn.ReLU(), nn.Linear(64, hidden), nn.ReLU(), nn.Linear(hidden, hidden)
        )
        self.head = nn.Sequential(
            nn.Linear(4 * hidden, hidden), nn.ReLU(), nn.Dropout(0.2), nn.Linear(hidden, 1)
        )

    def forward(self, hand_features: Tensor, object_features: Tensor) -> Tensor:
        """(..., P, 7), (..., N, 7) -> (...) logits."""
        lead = hand_features.shape[:-2]
        emb = self.vertex_embedding.weight.expand(*lead, -1, -1)
        a = self.hand_mlp(torch.cat([hand_features, emb], -1))
        b = self.object_mlp(object_features)
        z = torch.cat([a.amax(-2), a.mean(-2), b.amax(-2), b.mean(-2)], -1)
        return self.head(z).squeeze(-1)

    def score(self, hand_vertices: Tensor, object_points: Tensor, plane: Tensor) -> Tensor:
        """(B, K) logits. hand_vertices: (B, K, V, 3) all posed vertices; object_points:
        (B, N, 3) observed object points (:func:`pick_object_points`); plane: (B, 4)."""
        pts = hand_vertices[:, :, self.hand_ids.to(hand_vertices.device)]
        hf, of = critic_features(pts.float(), object_points.float(), plane.float())
        return self(hf, of)


def save_critic(critic: HoldingCritic, path: str | Path, *, info: dict[str, Any]) -> Path:
    """Write the critic (weights, sizes, ``info``: how it was trained) atomically."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(
        {
            "format": CRITIC_FORMAT,
            "hidden": critic.hidden,
            "embed": critic.embed,
            "state": critic.state_dict(),
            "info": info,
        },
        tmp,
    )
    tmp.replace(path)
    return path


def load_critic(path: str | Path, *, device: str | torch.device = "cpu") -> HoldingCritic:
    """A critic written by :func:`save_critic`, in eval mode; a clear error otherwise."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"holding critic {path} not found")
    try:
        data = torch.load(path, map_location=device, weights_only=True)
    except Exception as err:  # a truncated or foreign file
        raise ValueError(f"holding critic {path} could not be read: {err}") from err
    if not isinstance(data, dict) or data.get("format") != CRITIC_FORMAT:
        raise ValueError(f"{path} is not a holding critic (format {CRITIC_FORMAT!r})")
    state = data["state"]
    critic = HoldingCritic(state["hand_ids"], hidden=int(data["hidden"]), embed=int(data["embed"]))
    critic.load_state_dict(state)
    critic.info = data.get("info", {})  # type: ignore[assignment]
    return critic.to(device).eval()


# ---------------------------------------------------------------------------- training


def candidate_features(
    *,
    hand: Any,
    hand_ids: Tensor,
    hands: Tensor,
    rows: Tensor,
    points: Tensor,
    labels: Tensor,
    planes: Tensor,
    generator: torch.Generator | None = None,
    chunk: int = 512,
) -> tuple[Tensor, Tensor]:
    """Critic inputs of G simulated grasps of S scenes: (G, P, 7), (G, N, 7).

    hand: the hand layer; hands: (G, 61) camera frame; rows: (G,) each grasp's scene in 0..S−1;
    points: (S, N, 3) clouds; labels: (S, N) 1 object / 0 table; planes: (S, 4). Each scene's
    observed object points are picked once (:func:`pick_object_points`)."""
    objects = torch.stack(
        [
            pick_object_points(points[s][labels[s] == 1].float(), generator=generator)
            for s in range(len(points))
        ]
    )
    hf, of = [], []
    with torch.no_grad():
        for s in range(0, len(hands), chunk):
            v = hand.forward_vector(hands[s : s + chunk].float()).vertices[:, hand_ids]
            r = rows[s : s + chunk]
            a, b = critic_features(v[:, None], objects[r], planes[r].float())
            hf.append(a[:, 0])
            of.append(b[:, 0])
    return torch.cat(hf), torch.cat(of)


def roc_auc(score: Tensor, held: Tensor) -> float:
    """Area under the ROC curve of ``score`` for the boolean ``held`` (ties count half); NaN
    when either class is empty."""
    from scipy.stats import mannwhitneyu

    score, held = score.double().flatten(), held.bool().flatten()
    p, n = int(held.sum()), int((~held).sum())
    if p == 0 or n == 0:
        return float("nan")
    # U of the held scores = pairs (held, not held) ranked right + half the ties
    u = mannwhitneyu(score[held].numpy(), score[~held].numpy(), method="asymptotic").statistic
    return float(u / (p * n))


def fit_critic(
    critic: HoldingCritic,
    *,
    hand_features: Tensor,
    object_features: Tensor,
    held: Tensor,
    train: Tensor,
    epochs: int = 8,
    batch_size: int = 128,
    lr: float = 1e-3,
    weight_decay: float = 1e-4,
    seed: int = 0,
    progress: Any = None,
) -> list[dict[str, float]]:
    """Fit ``critic`` to the labels ``held`` (G,) bool of the grasps with ``train`` (G,) True;
    the others are its validation. AdamW on the binary cross-entropy, shuffled with ``seed``.
    Returns one entry per epoch: train loss, train AUC (on at most 4,096 grasps) and
    validation AUC (NaN without validation grasps). progress: called with each entry."""
    y = held.float()
    tr = torch.nonzero(train).flatten()
    va = torch.nonzero(~train).flatten()
    if len(tr) == 0:
        raise ValueError("the critic has no training grasps")
    gen = torch.Generator().manual_seed(seed)
    opt = torch.optim.AdamW(critic.parameters(), lr=lr, weight_decay=weight_decay)
    loss_fn = nn.BCEWithLogitsLoss()
    history: list[dict[str, float]] = []

    def scores(idx: Tensor) -> Tensor:
        critic.eval()
        with torch.no_grad():
            return torch.cat(
                [
                    critic(hand_features[idx[s : s + 1024]], object_features[idx[s : s + 1024]])
                    for s in range(0, len(idx), 1024)
                ]
            ) if len(idx) else torch.zeros(0)  # fmt: skip

    for epoch in range(epochs):
        critic.train()
        order = tr[torch.randperm(len(tr), generator=gen)]
        total = 0.0
        for s in range(0, len(order), batch_size):
            b = order[s : s + batch_size]
            loss = loss_fn(critic(hand_features[b], object_features[b]), y[b])
            opt.zero_grad()
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(b)
        probe = tr[:4096]
        entry = {
            "epoch": float(epoch + 1),
            "loss": total / len(tr),
            "train_auc": roc_auc(scores(probe), held[probe]),
            "val_auc": roc_auc(scores(va), held[va]) if len(va) else float("nan"),
        }
        history.append(entry)
        if progress is not None:
            progress(entry)
    critic.eval()
    return history


@dataclasses.dataclass
class SelectionStats:
    """Mean over scenes of the displacement (cm) and depth (cm) of: the first drawn grasp, the
    grasp the critic ranks first, and the one that moved the object least (an oracle)."""

    scenes: int
    first_displacement: float
    critic_displacement: float
    oracle_displacement: float
    first_depth: float
    critic_depth: float


def selection_stats(
    *, score: Tensor, displacement: Tensor, depth: Tensor, scene: Tensor, grasp: Tensor
) -> SelectionStats:
    """Per scene (``scene``, G ids; ``grasp``, the drawn order): the first drawn grasp against
    the best-scored one (ties: the earlier drawn) and the oracle (module docstring)."""
    rows = []
    for s in torch.unique(scene):
        m = torch.nonzero(scene == s).flatten()
        m = m[torch.argsort(grasp[m], stable=True)]
        best = m[torch.argsort(-score[m], stable=True)[0]]
        rows.append(
            (
                displacement[m[0]],
                displacement[best],
                displacement[m].min(),
                depth[m[0]],
                depth[best],
            )
        )
    if not rows:
        raise ValueError("no scenes to select in")
    t = torch.tensor(rows, dtype=torch.float64)
    means = t.mean(0).tolist()
    return SelectionStats(len(rows), *means)


# ---------------------------------------------------------------------------- sampling

_LOADED: dict[tuple[str, str], HoldingCritic] = {}


def cached_critic(path: str | Path | None, device: torch.device) -> HoldingCritic:
    """The critic at ``path`` (None: the shipped one), loaded once per path and device."""
    if path is None:
        from s2hgrasp.pretrained import HOLDING_CRITIC

        path = HOLDING_CRITIC
    key = (str(Path(path).resolve()), str(device))
    if key not in _LOADED:
        _LOADED[key] = load_critic(path, device=device)
    return _LOADED[key]


def _critic_object_points(problem: Any, active: list[int], device: torch.device) -> Tensor:
    """(len(active), NUM_OBJECT_POINTS, 3) observed object points of the active scenes, picked
    by one generator seeded once per batch, scene after scene."""
    gen = torch.Generator(device=device).manual_seed(0)
    observed = problem.observed
    return torch.stack(
        [
            pick_object_points(
                problem.surface.points[b][observed[b]] if observed is not None
                else problem.surface.points[b],
                generator=gen,
            )
            for b in active
        ]
    )  # fmt: skip


def holding_objective(*, problem: Any, critic: str | Path | None) -> Any:
    """A differentiable refinement term: H (B, K, 61) camera-frame hands -> (B, K)
    −log P(held) = softplus(−logit) by the critic, 0 for inactive scenes.

    The critic reads the hand vertices it was trained on and the batch's observed object
    points (picked once, as :func:`holding_probability` picks them); its gradient flows to H
    through the hand layer. Used by :func:`s2hgrasp.guidance.guided.refine` when
    ``GuidanceConfig.holding_weight`` > 0."""
    device = problem.plane.device
    model = cached_critic(critic, device)  # refine asks autograd for its variable's gradient only
    active = torch.nonzero(problem.active).flatten()
    if len(active) == 0:
        return lambda H: torch.zeros(H.shape[:2], dtype=H.dtype, device=H.device)
    objects = _critic_object_points(problem, active.tolist(), device)
    planes = problem.plane[active].float()
    ids = model.hand_ids.to(device)
    hand = problem.hand

    def objective(H: Tensor) -> Tensor:
        B, K, D = H.shape
        sub = H[active].reshape(-1, D).to(getattr(hand, "dtype", H.dtype))
        verts = hand.forward_vector(sub, vertex_ids=ids).vertices.reshape(len(active), K, -1, 3)
        hf, of = critic_features(verts.float(), objects, planes)
        term = torch.nn.functional.softplus(-model(hf, of)).to(H.dtype)
        out = torch.zeros(B, K, dtype=H.dtype, device=H.device)
        return out.index_put((active,), term)

    return objective


def holding_probability(H: Tensor, *, problem: Any, critic: str | Path | None) -> Tensor:
    """(B, K) the critic's probability that each hand holds, NaN for an inactive scene.

    H: (B, K, 61) camera-frame hands; problem: the batch's
    :class:`s2hgrasp.guidance.guided.GuidanceProblem` (its observed object points and table
    plane: the cloud alone); critic: a critic file or None (the shipped one). The object points
    are picked by one generator seeded once per batch, scene after scene, so a hand's
    probability depends on the batch's clouds and on no random state of the caller."""
    B, K = H.shape[:2]
    model = cached_critic(critic, H.device)
    out = torch.full((B, K), float("nan"), device=H.device)
    active = torch.nonzero(problem.active).flatten().tolist()
    if not active:
        return out
    objects = _critic_object_points(problem, active, H.device)
    step = 4  # scenes per critic call: bounds the (scenes, K, P, N) distance table
    with torch.no_grad():
        for s in range(0, len(active), step):
            idx = torch.as_tensor(active[s : s + step], device=H.device)
            verts = problem.hand.forward_vector(H[idx].reshape(-1, H.shape[-1]).float()).vertices
            verts = verts.reshape(len(idx), K, -1, 3)
            logits = model.score(verts, objects[s : s + step], problem.plane[idx])
            out[idx] = torch.sigmoid(logits)
    return out
