"""Benchmark the metric protocol: seconds per grasp for each metric and all together.

    python scripts/bench_metrics.py [--grasps 100] [--objects 10] [--workers 2] [--reference 5]
        [--solver-iterations 50 150]

Prints a table (wall clock amortized over the grasps). G grasps on N objects are scored with
``score_grasps`` (worker processes, per-object caches), once per metric and once with all
metrics, and the wall clock (pool start-up included) is divided by G. A cold run starts from an
empty V-HACD disk cache; the warm runs reuse it. A straightforward per-sample reference (fresh
voxelization + trimesh ``contains``, V-HACD and a new pybullet client for every grasp) is
timed on a few grasps for comparison. --solver-iterations also runs the displacement metric on
every grasp once per pybullet ``numSolverIterations`` setting and prints the displacements.

Hands: the shipped open hand (``s2hgrasp.hand.load_hand("open")``) when it is importable,
else a hand-sized watertight proxy (palm box + five capsule fingers, manifold3d union).
Objects: ``s2hgrasp.objects.make_object`` when importable, else trimesh primitives. Each
hand is placed in a random orientation on a random side of its object, pushed in until its
deepest vertex is 3 mm inside (a touching grasp with slight penetration).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

import manifold3d as mf
import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from s2hgrasp.cli import fail, main_wrapper
from s2hgrasp.geometry import MeshQuery
from s2hgrasp.metrics.scorer import METRIC_NAMES, Scorer, score_grasps
from s2hgrasp.metrics.simulation import SimulationParams, Simulator, convex_decomposition
from s2hgrasp.metrics.volume import GRASPTTA_PITCH_M


@dataclasses.dataclass(frozen=True)
class BenchmarkCase:
    hand_vertices: np.ndarray  # (G, V, 3)
    hand_faces: np.ndarray  # (F, 3)
    objects: list[trimesh.Trimesh]  # G entries, N distinct
    hand_source: str
    object_source: str


@dataclasses.dataclass(frozen=True)
class BenchmarkRow:
    """Wall seconds per grasp with the workers, total wall seconds, and CPU seconds per grasp
    of the same run in one process (``time.process_time``: what an idle core would take, so
    comparable across loads of a shared machine; V-HACD's threads are all counted)."""

    name: str
    seconds_per_grasp: float
    total_seconds: float
    cpu_seconds_per_grasp: float


def proxy_hand() -> trimesh.Trimesh:
    """A hand-sized watertight proxy: a 9×2.5×8 cm palm and five capsule fingers (metres)."""
    palm = mf.Manifold.cube((0.08, 0.025, 0.09), center=True)
    parts = [palm]
    finger_x = (-0.03, -0.01, 0.01, 0.03)
    lengths = (0.075, 0.085, 0.08, 0.065)
    for x, length in zip(finger_x, lengths, strict=True):
        finger = mf.Manifold.cylinder(length, 0.009, 0.009, 40).translate((x, 0.0, 0.04))
        tip = mf.Manifold.sphere(0.009, 40).translate((x, 0.0, 0.04 + length))
        parts += [finger, tip]
    thumb = mf.Manifold.cylinder(0.06, 0.011, 0.011, 40).rotate((0.0, -60.0, 0.0))
    parts.append(thumb.translate((-0.04, 0.0, -0.01)))
    solid = mf.Manifold.batch_boolean(parts, mf.OpType.Add)
    mesh = solid.to_mesh()
    return trimesh.Trimesh(vertices=mesh.vert_properties[:, :3], faces=mesh.tri_verts)


def _hand_template() -> tuple[np.ndarray, np.ndarray, str]:
    try:
        import torch

        from s2hgrasp.hand import load_hand

        hand = load_hand("open")
        with torch.no_grad():
            out = hand(
                betas=torch.zeros(1, 10),
                hand_pose=torch.zeros(1, 45),
                global_orient=torch.zeros(1, 3),
                transl=torch.zeros(1, 3),
            )
        vertices = out.vertices[0].numpy().astype(np.float64)
        return vertices - vertices.mean(axis=0), hand.faces.numpy(), 'load_hand("open"), flat'
    except (ImportError, ValueError, OSError):  # e.g. the asset missing from a partial checkout
        mesh = proxy_hand()
        return mesh.vertices - mesh.vertices.mean(axis=0), mesh.faces, "capsule proxy hand"


def _objects(count: int) -> tuple[list[trimesh.Trimesh], str]:
    try:
        from s2hgrasp.objects import CATEGORIES, make_object

        cats = list(CATEGORIES)
        objs = [make_object(cats[i % len(cats)], seed=i).to_trimesh() for i in range(count)]
        return objs, "make_object over the categories"
    except (ImportError, ValueError, OSError):
        makers = [
            lambda: trimesh.creation.box(extents=(0.06, 0.06, 0.12)),
            lambda: trimesh.creation.cylinder(radius=0.035, height=0.12, sections=48),
            lambda: trimesh.creation.icosphere(subdivisions=3, radius=0.04),
            lambda: trimesh.creation.capsule(height=0.1, radius=0.025),
            lambda: trimesh.creation.annulus(r_min=0.03, r_max=0.04, height=0.1, sections=48),
            lambda: trimesh.creation.cone(radius=0.045, height=0.1, sections=48),
            lambda: trimesh.creation.torus(major_radius=0.04, minor_radius=0.012),
            lambda: trimesh.creation.box(extents=(0.15, 0.05, 0.02)),
            lambda: trimesh.creation.cylinder(radius=0.02, height=0.18, sections=32),
            lambda: trimesh.creation.icosphere(subdivisions=3, radius=0.025),
        ]
        objs = [makers[i % len(makers)]() for i in range(count)]
        return objs, "trimesh primitives (box, cylinder, sphere, capsule, tube, cone, torus...)"


def _place(
    template: np.ndarray, *, obj_query: MeshQuery, rng: np.random.Generator, depth: float
) -> np.ndarray:
    """Rotate the hand randomly and slide it toward the object's centre along a random
    direction until its deepest vertex is ``depth`` inside the object (bisection)."""
    rot = Rotation.random(random_state=rng).as_matrix()
    hand = template @ rot.T
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    centre = obj_query.bounds.mean(axis=0)
    near, far = 0.0, 0.5  # distance of the hand centroid from the object centre
    for _ in range(30):
        mid = 0.5 * (near + far)
        if obj_query.signed_distance(hand + centre + mid * direction).min() < -depth:
            near = mid
        else:
            far = mid
    return hand + centre + far * direction


def make_case(*, num_grasps: int, num_objects: int, seed: int = 0) -> BenchmarkCase:
    """Build the benchmark grasps: num_grasps hands spread evenly over num_objects objects."""
    rng = np.random.default_rng(seed)
    template, faces, hand_source = _hand_template()
    distinct, object_source = _objects(num_objects)
    queries = [MeshQuery(o.vertices, o.faces) for o in distinct]
    hands, objs = [], []
    for g in range(num_grasps):
        k = g % num_objects
        hands.append(_place(template, obj_query=queries[k], rng=rng, depth=0.003))
        objs.append(distinct[k])
    return BenchmarkCase(
        hand_vertices=np.stack(hands),
        hand_faces=np.asarray(faces),
        objects=objs,
        hand_source=hand_source,
        object_source=object_source,
    )


def reference_scores(case: BenchmarkCase, *, num_grasps: int) -> None:
    """Per-sample reference: everything recomputed for each grasp, one process."""
    with tempfile.TemporaryDirectory() as tmp:
        for g in range(num_grasps):
            obj = case.objects[g]
            hand = trimesh.Trimesh(case.hand_vertices[g], case.hand_faces, process=False)
            points = obj.voxelized(GRASPTTA_PITCH_M).points
            hand.contains(points).sum()
            trimesh.proximity.signed_distance(obj, hand.vertices)
            pieces = convex_decomposition(
                vertices=obj.vertices, faces=obj.faces, root=Path(tmp) / str(g)
            )
            sim = Simulator(SimulationParams())
            sim.displacement(
                hand_vertices=hand.vertices,
                hand_faces=hand.faces,
                pieces_obj=pieces,
                center_of_mass=obj.center_mass,
                gravity=np.array([0.0, 0.0, -9.8]),
            )
            sim.close()


def run_benchmark(
    case: BenchmarkCase, *, workers: int, reference_grasps: int
) -> list[BenchmarkRow]:
    """Time each metric alone, then all (cold and warm disk cache); seconds per grasp."""
    count = len(case.hand_vertices)
    rows: list[BenchmarkRow] = []
    saved = os.environ.get("S2HGRASP_CACHE")

    def run(metrics: tuple[str, ...], n_workers: int, scorer: Scorer | None) -> None:
        score_grasps(
            hand_vertices=case.hand_vertices,
            hand_faces=case.hand_faces,
            objects=case.objects,
            metrics=metrics,
            workers=n_workers,
            progress=False,
            scorer=scorer,
        )

    def timed(name: str, metrics: tuple[str, ...], scorer: Scorer) -> None:
        start = time.perf_counter()
        run(metrics, workers, None)
        total = time.perf_counter() - start
        cpu = time.process_time()
        run(metrics, 0, scorer)
        cpu = time.process_time() - cpu
        rows.append(
            BenchmarkRow(
                name=name,
                seconds_per_grasp=total / count,
                total_seconds=total,
                cpu_seconds_per_grasp=cpu / count,
            )
        )

    try:
        with tempfile.TemporaryDirectory() as tmp, tempfile.TemporaryDirectory() as tmp_cpu:
            os.environ["S2HGRASP_CACHE"] = tmp  # an empty V-HACD cache for the cold runs
            start = time.perf_counter()
            run(("all",), workers, None)
            total = time.perf_counter() - start
            os.environ["S2HGRASP_CACHE"] = tmp_cpu
            cpu = time.process_time()
            run(("all",), 0, Scorer())
            cpu = time.process_time() - cpu
            rows.append(BenchmarkRow("all, cold V-HACD cache", total / count, total, cpu / count))
            os.environ["S2HGRASP_CACHE"] = tmp
            scorer = Scorer()  # warm: one in-process scorer whose caches persist across rows
            run(("all",), 0, scorer)
            for name in METRIC_NAMES:
                timed(name, (name,), scorer)
            timed("all, warm cache", ("all",), scorer)
    finally:
        if saved is None:
            os.environ.pop("S2HGRASP_CACHE", None)
        else:
            os.environ["S2HGRASP_CACHE"] = saved
    if reference_grasps > 0:
        start, cpu = time.perf_counter(), time.process_time()
        reference_scores(case, num_grasps=reference_grasps)
        total, cpu = time.perf_counter() - start, time.process_time() - cpu
        rows.append(
            BenchmarkRow(
                name=f"per-sample reference ({reference_grasps} grasps, 1 process)",
                seconds_per_grasp=total / reference_grasps,
                total_seconds=total,
                cpu_seconds_per_grasp=cpu / reference_grasps,
            )
        )
    return rows


def format_table(rows: list[BenchmarkRow], *, workers: int) -> str:
    width = max(len(r.name) for r in rows)
    head = f"{'metric':<{width}}  wall s/grasp ({workers} workers)  total s  cpu s/grasp (1 proc)"
    lines = [head, "-" * len(head)]
    lines += [
        f"{r.name:<{width}}  {r.seconds_per_grasp:25.4f}  {r.total_seconds:7.2f}"
        f"  {r.cpu_seconds_per_grasp:20.4f}"
        for r in rows
    ]
    return "\n".join(lines)


@dataclasses.dataclass(frozen=True)
class SolverRow:
    """Displacement (cm) over the case's grasps at one ``numSolverIterations`` setting, and
    the CPU seconds per grasp of the simulation alone (decompositions computed beforehand)."""

    solver_iterations: int
    mean_cm: float
    std_cm: float
    median_cm: float
    cpu_seconds_per_grasp: float
    displacements_cm: np.ndarray  # (G,)


def compare_solver_iterations(
    case: BenchmarkCase, *, iterations: tuple[int, ...] = (50, 150)
) -> list[SolverRow]:
    """Run the displacement metric on every grasp of ``case`` once per solver setting."""
    keys: dict[int, tuple[Path, np.ndarray]] = {}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for obj in case.objects:
            if id(obj) not in keys:
                pieces = convex_decomposition(
                    vertices=obj.vertices, faces=obj.faces, root=Path(tmp)
                )
                keys[id(obj)] = (pieces, np.asarray(obj.center_mass, dtype=np.float64))
        for n in iterations:
            sim = Simulator(SimulationParams(solver_iterations=n))
            start = time.process_time()
            disp = np.array(
                [
                    sim.displacement(
                        hand_vertices=case.hand_vertices[g],
                        hand_faces=case.hand_faces,
                        pieces_obj=keys[id(obj)][0],
                        center_of_mass=keys[id(obj)][1],
                        gravity=np.array([0.0, 0.0, -9.8]),
                    )
                    for g, obj in enumerate(case.objects)
                ]
            )
            cpu = (time.process_time() - start) / len(disp)
            sim.close()
            cm = disp * 100.0
            rows.append(
                SolverRow(n, float(cm.mean()), float(cm.std()), float(np.median(cm)), cpu, cm)
            )
    return rows


@main_wrapper("bench_metrics.py")
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--grasps", type=int, default=100)
    parser.add_argument("--objects", type=int, default=10)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--reference", type=int, default=5, help="grasps for the per-sample run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--solver-iterations",
        type=int,
        nargs="+",
        default=None,
        help="also compare the displacement at these numSolverIterations (e.g. 50 150)",
    )
    args = parser.parse_args(argv)
    if args.grasps < 1 or args.objects < 1:
        fail(f"--grasps and --objects must be >= 1, got {args.grasps} and {args.objects}")
    case = make_case(num_grasps=args.grasps, num_objects=args.objects, seed=args.seed)
    print(f"{args.grasps} grasps on {args.objects} objects, {args.workers} workers")
    print(f"hand: {case.hand_source} ({len(case.hand_faces)} triangles)")
    print(f"objects: {case.object_source}")
    rows = run_benchmark(case, workers=args.workers, reference_grasps=args.reference)
    print(format_table(rows, workers=args.workers))
    if args.solver_iterations:
        print("solver iterations  mean cm  std cm  median cm  cpu s/grasp")
        for r in compare_solver_iterations(case, iterations=tuple(args.solver_iterations)):
            print(
                f"{r.solver_iterations:17d}  {r.mean_cm:7.3f}  {r.std_cm:6.3f}  "
                f"{r.median_cm:9.3f}  {r.cpu_seconds_per_grasp:11.4f}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
