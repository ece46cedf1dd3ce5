"""Benchmark the S2HGrasp networks: encoders (vs. a yanx27-style PointNet++), training, sampling.

    python scripts/bench_model.py [--device cpu|cuda|auto] [--batch-size 32] [--repeats 3]
                                  [--no-reference] [--threads N] [--parts solvers]
    python scripts/bench_model.py --device cpu --threads 1 --parts train [--profile 12]

Prints a table (seconds per call and rates). On CPU it times "cpu"; with --device auto it also
times CUDA when present. The train part times full optimizer steps of --train-config's network
at its batch size (default configs/small_cpu.yaml: batch 16, 2000-point clouds), before (the
former neighbour searches and FPS loop, no EMA) and after (the current code with the EMA
update), alternating in one run; --profile N adds the N top operators of one step of each.
The guidance part (``--parts guidance``) samples 16 grasps of the example capture
(``data/examples/duck_on_table.ply``) with the shipped model and ``scripts/sample.py``'s
sampling defaults, unguided, guided and guided + refined, and with
``configs/sample/diverse.yaml`` (different grasps: 4 × 16 candidates, repulsion, settling,
distinct selection by the critic), alternating, and prints what guidance adds per call
(encode, solver loop, energy set-up, guidance and refinement; no files).

The training rows (:func:`training_rows`) time full optimizer steps of a training config's
network side by side: "before" runs the former neighbour searches and FPS loop
(``s2hgrasp.geometry.knn.reference_search``) without a weight average, "after" the current
code with the EMA update of ``run.ema_decay``, alternating so that both see the same load.

Also holds, for comparison only, a re-implementation of the common pure-PyTorch PointNet++ SSG
stack in the style of yanx27/Pointnet_Pointnet2_pytorch (our code, same algorithms): FPS with
masked assignment on (B, N) distances, a ball query that marks out-of-radius indices with N and
*sorts* the (B, S, N) index tensor, advanced-indexing gathers, and Conv2d + BatchNorm2d shared
MLPs on (B, C, k, S) tensors. Its classification stack (SA 512/0.2/32 [64, 64, 128], SA
128/0.4/64 [128, 128, 256], group-all [256, 512, 1024]) is timed against the same stack built
from our ops (``s2hgrasp.models.pointnet2``) and against our scene encoder.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import dataclasses
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch import nn

from s2hgrasp.cli import fail, main_wrapper
from s2hgrasp.config import load_config
from s2hgrasp.diffusion.solvers import make_sampler
from s2hgrasp.engine.config import TrainConfig
from s2hgrasp.geometry import knn
from s2hgrasp.hand import load_hand
from s2hgrasp.hand.params import HAND_DIM
from s2hgrasp.models.pointnet2 import SetAbstraction, mlp_layers
from s2hgrasp.models.s2hgrasp_net import S2HGraspConfig, S2HGraspNet
from s2hgrasp.models.scene_encoder import SceneEncoder, SceneEncoderConfig
from s2hgrasp.models.synthetic import make_synthetic_batch

# -- the reference (yanx27-style) ops --------------------------------------------------------


def _ref_square_distance(src: torch.Tensor, dst: torch.Tensor) -> torch.Tensor:
    d = -2 * torch.matmul(src, dst.permute(0, 2, 1))
    d += torch.sum(src**2, -1).unsqueeze(-1)
    d += torch.sum(dst**2, -1).unsqueeze(1)
    return d


def _ref_index_points(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    B = points.shape[0]
    shape = [B] + [1] * (idx.dim() - 1)
    repeat = [1] + list(idx.shape[1:])
    batch = torch.arange(B, device=points.device).view(shape).repeat(repeat)
    return points[batch, idx, :]


def _ref_fps(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    B, N, _ = xyz.shape
    centroids = torch.zeros(B, npoint, dtype=torch.long, device=xyz.device)
    distance = torch.ones(B, N, device=xyz.device) * 1e10
    farthest = torch.zeros(B, dtype=torch.long, device=xyz.device)
    batch = torch.arange(B, dtype=torch.long, device=xyz.device)
    for i in range(npoint):
        centroids[:, i] = farthest
        centroid = xyz[batch, farthest, :].view(B, 1, 3)
        dist = torch.sum((xyz - centroid) ** 2, -1)
        mask = dist < distance
        distance[mask] = dist[mask]
        farthest = torch.max(distance, -1)[1]
    return centroids


def _ref_ball_query(
    radius: float, nsample: int, xyz: torch.Tensor, new_xyz: torch.Tensor
) -> torch.Tensor:
    B, N, _ = xyz.shape
    S = new_xyz.shape[1]
    group_idx = torch.arange(N, dtype=torch.long, device=xyz.device).view(1, 1, N).repeat([B, S, 1])
    sqrdists = _ref_square_distance(new_xyz, xyz)
    group_idx[sqrdists > radius**2] = N
    group_idx = group_idx.sort(dim=-1)[0][:, :, :nsample]
    group_first = group_idx[:, :, 0].view(B, S, 1).repeat([1, 1, nsample])
    mask = group_idx == N
    group_idx[mask] = group_first[mask]
    return group_idx


class _RefSetAbstraction(nn.Module):
    def __init__(
        self, npoint: int | None, radius: float, nsample: int, in_channel: int, mlp: list[int]
    ) -> None:
        super().__init__()
        self.npoint, self.radius, self.nsample = npoint, radius, nsample
        self.convs = nn.ModuleList()
        self.bns = nn.ModuleList()
        last = in_channel
        for out in mlp:
            self.convs.append(nn.Conv2d(last, out, 1))
            self.bns.append(nn.BatchNorm2d(out))
            last = out

    def forward(
        self, xyz: torch.Tensor, points: torch.Tensor | None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """xyz: (B, N, 3); points: (B, N, C) or None -> new_xyz (B, S, 3), feats (B, S, C')."""
        if self.npoint is None:  # group all
            new_xyz = xyz.mean(1, keepdim=True)
            grouped = xyz.unsqueeze(1) - new_xyz.unsqueeze(2)
            if points is not None:
                grouped = torch.cat([grouped, points.unsqueeze(1)], dim=-1)
        else:
            new_xyz = _ref_index_points(xyz, _ref_fps(xyz, self.npoint))
            idx = _ref_ball_query(self.radius, self.nsample, xyz, new_xyz)
            grouped = _ref_index_points(xyz, idx) - new_xyz.unsqueeze(2)
            if points is not None:
                grouped = torch.cat([grouped, _ref_index_points(points, idx)], dim=-1)
        x = grouped.permute(0, 3, 2, 1)  # (B, C, k, S)
        for conv, bn in zip(self.convs, self.bns, strict=True):
            x = torch.relu(bn(conv(x)))
        return new_xyz, torch.max(x, 2)[0].transpose(1, 2)


class ReferenceSSG(nn.Module):
    """yanx27-style PointNet++ SSG classification stack (benchmark reference only)."""

    def __init__(self, radii: tuple[float, float] = (0.04, 0.08)) -> None:
        super().__init__()
        self.sa1 = _RefSetAbstraction(512, radii[0], 32, 3, [64, 64, 128])
        self.sa2 = _RefSetAbstraction(128, radii[1], 64, 128 + 3, [128, 128, 256])
        self.sa3 = _RefSetAbstraction(None, 0.0, 0, 256 + 3, [256, 512, 1024])

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        l1_xyz, l1 = self.sa1(xyz, None)
        l2_xyz, l2 = self.sa2(l1_xyz, l1)
        return self.sa3(l2_xyz, l2)[1][:, 0]  # (B, 1024)


class FastSSG(nn.Module):
    """The same SSG stack (widths, samples, neighbours) from our ops."""

    def __init__(self, radii: tuple[float, float] = (0.04, 0.08)) -> None:
        super().__init__()
        self.sa1 = SetAbstraction(
            num_samples=512, radius=radii[0], num_neighbors=32, in_channels=0, mlp=(64, 64, 128)
        )
        self.sa2 = SetAbstraction(
            num_samples=128, radius=radii[1], num_neighbors=64, in_channels=128, mlp=(128, 128, 256)
        )
        self.sa3 = mlp_layers((256 + 3, 256, 512, 1024))

    def forward(self, xyz: torch.Tensor) -> torch.Tensor:
        l1 = self.sa1(xyz, None)
        l2 = self.sa2(l1.xyz, l1.features)
        B, S, C = l2.features.shape
        x = torch.cat([l2.xyz - l2.xyz.mean(1, keepdim=True), l2.features], dim=-1)
        return self.sa3(x.reshape(B * S, C + 3)).view(B, S, -1).max(dim=1).values


# -- timing --------------------------------------------------------------------------------


@dataclasses.dataclass
class BenchRow:
    """One line of the table: what, on which device, seconds per call, and a rate."""

    name: str
    device: str
    seconds: float
    rate: float
    unit: str
    cpu_seconds: float | None = None  # process CPU time of the best call (all threads)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _time(fn: Callable[[], object], device: torch.device, repeats: int, warmup: int = 1) -> float:
    """Best (minimum) seconds of ``fn`` over ``repeats`` calls after ``warmup`` calls: on a
    shared machine the minimum is the least disturbed estimate (as ``timeit`` recommends)."""
    for _ in range(warmup):
        fn()
    _sync(device)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        _sync(device)
        times.append(time.perf_counter() - t0)
    return min(times)


def _time_with_cpu(
    fn: Callable[[], object], device: torch.device, repeats: int
) -> tuple[float, float]:
    """Best wall seconds and best process CPU seconds of ``fn`` (see ``_time``). On a loaded
    machine the CPU time of one thread estimates the wall time on an idle core."""
    fn()
    _sync(device)
    walls, cpus = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        _sync(device)
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
    return min(walls), min(cpus)


def _fwd_bwd(net: nn.Module, x: torch.Tensor) -> Callable[[], None]:
    def step() -> None:
        out = net(x)
        feat = out.global_feature if hasattr(out, "global_feature") else out
        loss = feat.square().mean()
        if hasattr(out, "tokens"):
            loss = loss + out.tokens.square().mean()
        loss.backward()
        net.zero_grad(set_to_none=True)

    return step


def run_benchmark(
    *,
    device: torch.device,
    hand: nn.Module,
    batch_size: int = 32,
    num_points: int = 2000,
    repeats: int = 3,
    include_reference: bool = True,
    sample_steps: tuple[int, ...] = (10, 50, 100),
    sample_grasps: tuple[int, ...] = (1, 16),
    parts: tuple[str, ...] = ("encoders", "train", "sample", "solvers"),
    report: Callable[[BenchRow], None] | None = None,
    train_model: S2HGraspConfig | None = None,
    train_batch_size: int = 16,
    ema_decay: float = 0.999,
) -> list[BenchRow]:
    """Time the encoders (fwd+bwd), full training steps and DDIM sampling on ``device``.

    parts: which of "encoders", "train" (``training_rows`` of ``train_model``, default
    ``S2HGraspConfig()``, at ``train_batch_size``), "sample", "solvers" (``sampling_rows``: the
    denoiser step before / after the shared scene memory, DDIM 50 vs DPM-Solver++ 10 for 16
    grasps) to run; report: called with each row as soon as it is measured (progress on slow
    machines).
    """
    torch.manual_seed(0)
    dev = str(device)
    rows: list[BenchRow] = []

    def add(row: BenchRow) -> None:
        rows.append(row)
        if report is not None:
            report(row)

    batch = make_synthetic_batch(batch_size=batch_size, num_points=num_points, device=device)
    pts = batch["points"] - batch["points"].mean(1, keepdim=True)
    encoders: list[tuple[str, nn.Module]] = []
    if "encoders" in parts:
        if include_reference:
            encoders.append(("encoder fwd+bwd: yanx27-style SSG (reference)", ReferenceSSG()))
        encoders.append(("encoder fwd+bwd: same SSG stack, our ops", FastSSG()))
        encoders.append(
            ("encoder fwd+bwd: S2HGrasp scene encoder", SceneEncoder(SceneEncoderConfig()))
        )
    unit = f"samples/s (B={batch_size}, N={num_points})"
    for name, net in encoders:
        net.to(device).train()
        s = _time(_fwd_bwd(net, pts), device, repeats)
        add(BenchRow(name, dev, s, batch_size / s, unit))

    if "train" in parts:
        for row in training_rows(
            model_cfg=train_model if train_model is not None else S2HGraspConfig(),
            hand=hand,
            device=device,
            batch_size=train_batch_size,
            num_points=num_points,
            repeats=repeats,
            ema_decay=ema_decay,
        ):
            add(row)

    model = S2HGraspNet(S2HGraspConfig(), hand.to(device)).to(device)
    model.eval()
    one = batch["points"][:1]
    for k in sample_grasps if "sample" in parts else ():
        for steps in sample_steps:
            s = _time(
                lambda k=k, steps=steps: model.sample(one, num_grasps=k, steps=steps),
                device,
                repeats,
            )
            name = f"sample {k} grasp(s) of 1 scene, {steps} DDIM steps"
            add(BenchRow(name, dev, s, k / s, "grasps/s"))
    if "solvers" in parts:
        for row in sampling_rows(model=model, points=one, repeats=repeats):
            add(row)
    return rows


def _train_step_fn(
    model: S2HGraspNet,
    batch: dict[str, torch.Tensor],
    *,
    before: bool,
    ema_decay: float,
) -> Callable[[], None]:
    """One optimizer step as ``engine.train.fit`` takes it (forward, backward, Adam, and in
    the "after" path the weight-average update); "before" under the former search code."""
    from s2hgrasp.engine.train import build_ema

    opt = torch.optim.Adam(model.parameters(), lr=1e-4)
    ema = build_ema(model, ema_decay) if ema_decay > 0 and not before else None

    def step() -> None:
        with knn.reference_search() if before else contextlib.nullcontext():
            losses = model(batch)
            opt.zero_grad(set_to_none=True)
            losses.total.backward()
            opt.step()
            if ema is not None:
                ema.update_parameters(model)

    return step


def _train_setup(
    model_cfg: S2HGraspConfig,
    hand: nn.Module,
    batch_size: int,
    num_points: int,
    num_full: int,
    device: torch.device,
) -> tuple[S2HGraspNet, S2HGraspNet, dict[str, torch.Tensor]]:
    torch.manual_seed(0)
    model = S2HGraspNet(model_cfg, hand.to(device)).to(device).train()
    batch = make_synthetic_batch(
        batch_size=batch_size,
        num_points=num_points,
        num_full=num_full,
        num_categories=model_cfg.num_categories,
        device=device,
    )
    return model, copy.deepcopy(model), batch


def training_rows(
    *,
    model_cfg: S2HGraspConfig,
    hand: nn.Module,
    device: torch.device,
    batch_size: int = 16,
    num_points: int = 2000,
    num_full: int = 2048,
    repeats: int = 3,
    ema_decay: float = 0.999,
) -> list[BenchRow]:
    """Full optimizer steps of ``model_cfg`` before / after (module docstring), on synthetic
    batches of ``batch_size`` clouds of ``num_points`` points and ``num_full`` complete-object
    points (the built datasets store 2048). Both paths start from the same weights; their
    steps alternate (one warm-up each, then ``repeats`` rounds) and each row reports the best
    wall and process CPU seconds. Rate: samples per second (wall)."""
    model_b, model_a, batch = _train_setup(
        model_cfg, hand, batch_size, num_points, num_full, device
    )
    paths = {
        "before": _train_step_fn(model_b, batch, before=True, ema_decay=ema_decay),
        "after": _train_step_fn(model_a, batch, before=False, ema_decay=ema_decay),
    }
    walls: dict[str, list[float]] = {k: [] for k in paths}
    cpus: dict[str, list[float]] = {k: [] for k in paths}
    for fn in paths.values():
        fn()
    _sync(device)
    for _ in range(repeats):
        for name, fn in paths.items():
            t0, c0 = time.perf_counter(), time.process_time()
            fn()
            _sync(device)
            walls[name].append(time.perf_counter() - t0)
            cpus[name].append(time.process_time() - c0)
    ema = f", EMA {ema_decay:g}" if ema_decay > 0 else ""
    label = {
        "before": "whole-matrix searches, former FPS, no EMA",
        "after": f"blocked searches, new FPS{ema}",
    }
    return [
        BenchRow(
            f"train step (fwd+bwd+Adam), {name}: {label[name]}",
            str(device),
            min(walls[name]),
            batch_size / min(walls[name]),
            f"samples/s (B={batch_size})",
            min(cpus[name]),
        )
        for name in paths
    ]


def profile_training_step(
    *,
    model_cfg: S2HGraspConfig,
    hand: nn.Module,
    device: torch.device,
    batch_size: int = 16,
    num_points: int = 2000,
    num_full: int = 2048,
    ema_decay: float = 0.999,
    top: int = 12,
) -> str:
    """The ``top`` operators by self CPU time of one training step, before and after
    (``torch.profiler``; one warm-up step each), as text."""
    from torch.profiler import ProfilerActivity, profile

    model_b, model_a, batch = _train_setup(
        model_cfg, hand, batch_size, num_points, num_full, device
    )
    out = []
    for name, model in (("before", model_b), ("after", model_a)):
        fn = _train_step_fn(model, batch, before=name == "before", ema_decay=ema_decay)
        fn()
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            fn()
        table = prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=top)
        out.append(f"-- profile of one training step, {name} --\n{table}")
    return "\n".join(out)


def sampling_rows(
    *,
    model: S2HGraspNet,
    points: torch.Tensor,
    num_grasps: int = 16,
    repeats: int = 3,
    solvers: tuple[tuple[str, int], ...] = (("ddim", 50), ("dpmsolver++", 10)),
) -> list[BenchRow]:
    """The denoiser's cost per step for K grasps of one scene, with the scene memory projected
    once per scene (now) and repeated per grasp through ``nn.TransformerDecoder`` (before),
    and K grasps end to end (encode + solver loop) for each (solver, steps) of ``solvers``.

    points: (1, N, 3) one scene cloud, camera frame, metres.
    """
    device = points.device
    dev = str(device)
    den = model.denoiser
    model.eval()
    K = num_grasps
    rows = []
    with torch.no_grad():
        scene, _ = model.encode(points)
        tokens = den.memory_tokens(scene)
        memory = den.memory(scene)
        x = torch.randn(K, HAND_DIM, device=device)
        t = torch.full((K,), 500, dtype=torch.long, device=device)
        steps = [
            ("memory per scene (SceneMemory)", lambda: den(x, t, memory=memory)),
            ("memory repeated per grasp (before)", lambda: den.forward_reference(x, t, tokens)),
        ]
        for what, fn in steps:
            s, cpu = _time_with_cpu(fn, device, repeats)
            rows.append(BenchRow(f"denoiser step, K={K}: {what}", dev, s, 1 / s, "steps/s", cpu))

        def run(kind: str, n: int) -> None:
            scene, _ = model.encode(points)
            mem = den.memory(scene)
            sampler = make_sampler(kind, model.schedule, clip_sample=model.cfg.diffusion.clip_x0)
            sampler.set_timesteps(n)
            h = torch.randn(K, HAND_DIM, device=device)
            for step_t in sampler.timesteps.tolist():
                tb = torch.full((K,), step_t, dtype=torch.long, device=device)
                h = sampler.step(den(h, tb, memory=mem), step_t, h).prev_sample

        for kind, n in solvers:
            s, cpu = _time_with_cpu(lambda kind=kind, n=n: run(kind, n), device, repeats)
            rows.append(
                BenchRow(
                    f"sample {K} grasps of 1 scene, {kind} {n} steps",
                    dev,
                    s,
                    K / s,
                    "grasps/s",
                    cpu,
                )
            )
    return rows


def format_table(rows: list[BenchRow]) -> str:
    """Plain-text table of the rows ("cpu s": process CPU time, where measured)."""
    w = max(len(r.name) for r in rows)
    lines = [f"{'benchmark':<{w}}  {'device':<6}  {'s/call':>8}  {'cpu s':>7}  {'rate':>8}  unit"]
    lines.append("-" * len(lines[0]) + "-" * 24)
    for r in rows:
        cpu = f"{r.cpu_seconds:>7.3f}" if r.cpu_seconds is not None else " " * 7
        lines.append(
            f"{r.name:<{w}}  {r.device:<6}  {r.seconds:>8.3f}  {cpu}  {r.rate:>8.2f}  {r.unit}"
        )
    return "\n".join(lines)


def guidance_rows(*, device: torch.device, repeats: int, num_grasps: int = 16) -> list:
    """Seconds per call of ``generate_grasps`` for ``num_grasps`` grasps of the example capture
    with the shipped model, per guidance mode (the other settings: ``SamplingConfig()``) and with
    ``configs/sample/diverse.yaml``, alternating ``repeats`` times after one warm-up round; the
    median is reported."""
    from s2hgrasp.capture.io import read_capture
    from s2hgrasp.capture.pipeline import SampleConfig, load_sampling_model
    from s2hgrasp.capture.preprocess import PreprocessConfig, prepare_scene
    from s2hgrasp.inference import generate_grasps
    from s2hgrasp.pretrained import SHIPPED_CHECKPOINT
    from s2hgrasp.sampling import SamplingConfig

    root = Path(__file__).resolve().parents[1]
    capture = read_capture(root / "data" / "examples" / "duck_on_table.ply")
    scene = prepare_scene(capture.points, units="m", config=PreprocessConfig())
    model = load_sampling_model(SHIPPED_CHECKPOINT, device=str(device))
    base = SamplingConfig()
    configs = {
        mode: dataclasses.replace(base, guidance=dataclasses.replace(base.guidance, mode=mode))
        for mode in ("none", "guided", "refined")
    }
    diverse = root / "configs" / "sample" / "diverse.yaml"
    configs["refined, configs/sample/diverse.yaml"] = load_config(
        SampleConfig, diverse, ()
    ).sampling
    times: dict[str, list[float]] = {m: [] for m in configs}
    for round_ in range(repeats + 1):
        for mode, config in configs.items():
            if device.type == "cuda":
                torch.cuda.synchronize()
            start = time.perf_counter()
            generate_grasps(
                scene.points,
                model,
                num=num_grasps,
                config=config,
                seed=round_,
                point_labels=scene.labels,
                table_plane=scene.table_plane,
                view_rotation=scene.view_rotation,
            )
            if device.type == "cuda":
                torch.cuda.synchronize()
            if round_ > 0:
                times[mode].append(time.perf_counter() - start)
    steps = base.steps if base.steps is not None else "model's"
    return [
        BenchRow(
            f"guidance, {num_grasps} grasps, {base.sampler} {steps} steps, shipped model: {mode}",
            str(device),
            statistics.median(ts),
            num_grasps / statistics.median(ts),
            "grasps/s",
            None,
        )
        for mode, ts in times.items()
    ]


def _ref_grid_rank(grid: knn.PointGrid, rows: torch.Tensor, query: torch.Tensor) -> torch.Tensor:
    """The former ranking of ``knn.grid_nearest`` (for comparison only): each query's c
    candidates stored as (c, 4) rows [x, y, z, |p|²] and ranked by one batched matrix product
    with [−2q, 1]. rows: (B·G³, c, 4), ``grid.candidate_points`` in that former layout."""
    B, S, _ = query.shape
    G = grid.size
    ijk = ((query - grid.lo[:, None]) / grid.cell[:, None, None]).floor().clamp_(0, G - 1).long()
    flat = (ijk[..., 0] * G + ijk[..., 1]) * G + ijk[..., 2]
    flat = (flat + torch.arange(B, device=query.device).unsqueeze(1) * G**3).view(-1)
    cand = rows.index_select(0, flat)  # (B·S, c, 4)
    qh = torch.cat([-2 * query, torch.ones_like(query[..., :1])], dim=-1).view(B * S, 4, 1)
    best = torch.bmm(cand, qh).argmin(dim=1)
    table = grid.candidates.view(B * G**3, -1)
    return table.index_select(0, flat).gather(1, best.int()).view(B, S).long()


def grid_rows(*, device: torch.device, repeats: int, hands: int = 64) -> list:
    """The guidance energy's nearest-point query (``knn.grid_nearest``) against its former
    ranking (:func:`_ref_grid_rank`), on the example capture's object points (the energy's
    default surface subset and grid: ``GuidanceConfig()``, 32 candidates) and as many queries as one
    refinement step of ``hands`` hands scores (the energy's vertex subset each), alternating;
    also the share of queries whose answer differs from the brute-force nearest point."""
    from s2hgrasp.capture.io import read_capture
    from s2hgrasp.capture.preprocess import PreprocessConfig, prepare_scene
    from s2hgrasp.guidance.config import GuidanceConfig
    from s2hgrasp.guidance.guided import energy_vertex_ids

    root = Path(__file__).resolve().parents[1]
    capture = read_capture(root / "data" / "examples" / "duck_on_table.ply")
    scene = prepare_scene(capture.points, units="m", config=PreprocessConfig())
    cfg = GuidanceConfig()
    obj = torch.as_tensor(scene.points[scene.labels == 1], dtype=torch.float32)
    gen = torch.Generator().manual_seed(0)
    pick = torch.randperm(len(obj), generator=gen)[: cfg.surface_points]
    pts = obj[pick][None].to(device)
    w = cfg.weights  # the padding and size of the energy's grid (guidance_problem)
    padding = max(w.max_depth, w.pull_radius) + 0.01
    grid = knn.build_point_grid(pts, padding=padding, size=cfg.grid_size)
    rows4 = grid.candidate_points.transpose(1, 2).contiguous()  # (B·G³, c, 4)
    n_vertices = len(energy_vertex_ids(load_hand("open"), num_samples=cfg.vertex_samples))
    S = hands * n_vertices
    base = pts[0, torch.randint(0, pts.shape[1], (S,), generator=gen)]
    query = (base + 0.01 * torch.randn(S, 3, generator=gen)).to(device)[None]
    exact = knn.knn_points(query, pts, 1).idx[..., 0]

    def differ(idx: torch.Tensor) -> float:
        d = (knn.gather_points(pts, idx) - query).norm(dim=-1)
        d0 = (knn.gather_points(pts, exact) - query).norm(dim=-1)
        return float((d > d0 + 1e-6).float().mean())

    funcs = {
        "former: (c, 4) rows, bmm": lambda: _ref_grid_rank(grid, rows4, query),
        "current: (4, c) rows, 3 addcmul": lambda: knn.grid_nearest(grid, query, pts),
    }
    times: dict[str, list[float]] = {k: [] for k in funcs}
    for _ in range(repeats):
        for name, fn in funcs.items():
            times[name].append(_time(fn, device, 1))
    return [
        BenchRow(
            f"grid nearest point, {S} queries ({hands} hands), {name}; "
            f"{100 * differ(fn()):.2f}% not the nearest",
            str(device),
            min(times[name]),
            S / min(times[name]),
            "queries/s",
            None,
        )
        for name, fn in funcs.items()
    ]


# -- command line --------------------------------------------------------------------------


@main_wrapper("bench_model.py")
def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", choices=["cpu", "cuda", "auto"], default="auto")
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--num-points", type=int, default=2000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--no-reference", action="store_true", help="skip the slow yanx27-style stack")
    ap.add_argument("--threads", type=int, default=None, help="torch CPU threads")
    ap.add_argument("--hand", default="open", help='"open" or a MANO-format file')
    ap.add_argument(
        "--parts",
        default="encoders,train,sample,solvers",
        help="comma list of encoders,train,sample,solvers,guidance (train: optimizer steps of "
        "--train-config before/after; solvers: the denoiser step with the scene memory shared "
        "vs repeated per grasp, and DDIM 50 vs DPM-Solver++ 10 for 16 grasps; guidance: 16 "
        "grasps of the example capture, unguided / guided / refined / diverse.yaml; grid: the "
        "guidance energy's nearest-point query against its former ranking)",
    )
    ap.add_argument(
        "--train-config",
        default=str(Path(__file__).resolve().parents[1] / "configs" / "small_cpu.yaml"),
        help="training config whose network, batch size and run.ema_decay the train part uses "
        "(default: the repository's configs/small_cpu.yaml, from any folder)",
    )
    ap.add_argument(
        "--profile", type=int, default=0, help="print the N top operators of one train step"
    )
    args = ap.parse_args(argv)
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    if args.device == "cuda" and not torch.cuda.is_available():
        fail("--device cuda but CUDA is not available")
    devices = ["cpu", "cuda"] if args.device == "auto" else [args.device]
    devices = [d for d in devices if d == "cpu" or torch.cuda.is_available()]
    parts = tuple(p.strip() for p in args.parts.split(","))
    # HandModelError and ConfigError are ValueErrors: one line, status 2 (main_wrapper)
    hand = load_hand(args.hand)
    train_cfg = load_config(TrainConfig, args.train_config, ()) if "train" in parts else None
    rows = []
    if "guidance" in parts:
        for d in devices:
            rows += guidance_rows(device=torch.device(d), repeats=args.repeats)
        parts = tuple(p for p in parts if p != "guidance")
    if "grid" in parts:
        for d in devices:
            rows += grid_rows(device=torch.device(d), repeats=max(args.repeats, 5))
        parts = tuple(p for p in parts if p != "grid")
    for d in devices if parts else ():
        rows += run_benchmark(
            device=torch.device(d),
            hand=hand,
            batch_size=args.batch_size,
            num_points=args.num_points,
            repeats=args.repeats,
            include_reference=not args.no_reference,
            parts=parts,
            report=lambda r: print(
                f"  measured: {r.name} [{r.device}] {r.seconds:.3f} s", flush=True
            ),
            **(
                {}
                if train_cfg is None
                else {
                    "train_model": train_cfg.model,
                    "train_batch_size": train_cfg.data.batch_size,
                    "ema_decay": train_cfg.run.ema_decay,
                }
            ),
        )
    print(f"torch {torch.__version__}, CPU threads {torch.get_num_threads()}")
    print(format_table(rows))
    for d in devices:
        by_mode = {r.name.rsplit(" ", 1)[-1]: r for r in rows if r.name.startswith("guidance,")}
        if "none" in by_mode and d == by_mode["none"].device:
            base = by_mode["none"].seconds
            extra = ", ".join(
                f"{m} +{by_mode[m].seconds - base:.2f} s"
                for m in ("guided", "refined", "configs/sample/diverse.yaml")
                if m in by_mode
            )
            print(f"guidance [{d}], 16 grasps: unguided {base:.2f} s; {extra}")
    for d in devices if train_cfg is not None else ():
        before, after = (r for r in rows if r.name.startswith("train step") and r.device == d)
        cpu = ""
        if before.cpu_seconds and after.cpu_seconds:
            cpu = f", process CPU time {before.cpu_seconds / after.cpu_seconds:.2f}x"
        print(
            f"train [{d}] {args.train_config}: {before.rate:.2f} -> {after.rate:.2f} samples/s, "
            f"{after.rate / before.rate:.2f}x (wall){cpu}"
        )
        if args.profile > 0:
            print(
                profile_training_step(
                    model_cfg=train_cfg.model,
                    hand=hand,
                    device=torch.device(d),
                    batch_size=train_cfg.data.batch_size,
                    num_points=args.num_points,
                    ema_decay=train_cfg.run.ema_decay,
                    top=args.profile,
                )
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
