"""Simulation displacement: does the object stay in the hand under gravity? (GraspTTA protocol)

Metric 3 of the protocol, as in GraspTTA / ObMan evaluation:

- pybullet in DIRECT mode, no table;
- the hand is static (mass 0), one concave triangle mesh
  (``GEOM_MESH`` with ``GEOM_FORCE_CONCAVE_TRIMESH``), lateral friction 3, restitution 0;
- the object is dynamic (mass 1), a compound of convex pieces from a V-HACD convex
  decomposition, lateral friction 3, restitution 0.5;
- time step 1/240 s, 35 steps, gravity 9.8 m/s² (by default along −z; callers with a table
  pass −9.8 × the table normal);
- 150 constraint-solver iterations per step (``numSolverIterations``), as GraspTTA's
  ``metric/simulate.py`` sets, instead of pybullet's default 50; on 30 synthesized
  table-aware grasps the mean displacement is 0.63 cm at 150 against 0.67 cm at 50 (7 of
  30 grasps change by over 1 mm, at most 6 mm), for the same ~50 ms of CPU per grasp;
- displacement = |p_after − p_before| of the object body's base position. The base frame is
  put at the object's centre of mass (the volume centroid of the watertight mesh, from
  trimesh's ``center_mass``), so the number is the displacement of the centre of mass.

The convex decomposition is computed once per object and cached on disk under
``$S2HGRASP_CACHE`` (default ``~/.cache/s2hgrasp``) in ``vhacd/<key>.obj``, where the key
hashes the mesh content and the V-HACD parameters. V-HACD and pybullet print from C to
stdout; ``suppress_c_output`` silences them at the file-descriptor level.

Each simulation starts from ``resetSimulation`` on a client that is reused across grasps, so
a grasp's result does not depend on which grasps ran before it in the same worker; the same
inputs give bit-identical results. A hand that penetrates deeply makes the contact solve
chaotic: a 1e-16 m change of the vertices can change the displacement by ~10 %, as in every
peer implementation of this metric; gentle contacts are stable.
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import hashlib
import os
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np

from s2hgrasp.io import atomic_path


@contextlib.contextmanager
def suppress_c_output() -> Iterator[None]:
    """Send file descriptors 1 and 2 to /dev/null for the duration (C-level prints too)."""
    sys.stdout.flush()
    sys.stderr.flush()
    libc = ctypes.CDLL(None)
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        yield
    finally:
        libc.fflush(None)  # flush C stdio buffers while they still point at /dev/null
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)


with suppress_c_output():  # pybullet prints its build time on import
    import pybullet as pb


def cache_dir() -> Path:
    """Root of the on-disk cache: ``$S2HGRASP_CACHE`` or ``~/.cache/s2hgrasp``."""
    root = os.environ.get("S2HGRASP_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "s2hgrasp"


def mesh_content_hash(vertices: np.ndarray, faces: np.ndarray) -> str:
    """sha1 of the mesh as float64 vertices and int64 faces (C order): identity of a mesh."""
    h = hashlib.sha1()
    h.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return h.hexdigest()


@dataclasses.dataclass(frozen=True)
class VhacdParams:
    """V-HACD settings (pybullet's ``vhacd``): pybullet's defaults, except plane and hull
    down-sampling 8 instead of 4, which cut the time by ~25 % on the library's bowl, cup and
    donut with the same pieces (union volume within 1 %). V-HACD is multi-threaded; it takes
    from ~0.1 s (convex shapes) to several seconds (thin-walled bowls) per object, once.
    On thin walls the pieces fill part of the hollow (a 1 cm tube: ≤ 4 mm).
    """

    resolution: int = 100_000
    concavity: float = 0.0025
    max_vertices_per_hull: int = 64
    min_volume_per_hull: float = 0.0001
    depth: int = 20
    plane_downsampling: int = 8
    hull_downsampling: int = 8


@dataclasses.dataclass(frozen=True)
class SimulationParams:
    """The protocol's constants (metric 3). solver_iterations: pybullet's
    ``numSolverIterations`` per step, GraspTTA's 150 (pybullet's default is 50)."""

    time_step_s: float = 1.0 / 240.0
    steps: int = 35
    solver_iterations: int = 150
    object_mass_kg: float = 1.0
    hand_friction: float = 3.0
    object_friction: float = 3.0
    hand_restitution: float = 0.0
    object_restitution: float = 0.5


def convex_decomposition(
    *,
    vertices: np.ndarray,
    faces: np.ndarray,
    params: VhacdParams = VhacdParams(),
    root: Path | None = None,
) -> Path:
    """Path of a cached .obj holding the V-HACD convex pieces of the mesh; computes on a miss.

    vertices: (V, 3) float, metres, the object's own frame; faces: (F, 3) int.
    The pieces are in the same frame as ``vertices``. The cache file is written atomically,
    so concurrent workers at worst compute the same decomposition twice.
    """
    root = cache_dir() if root is None else Path(root)
    key = hashlib.sha1(
        (mesh_content_hash(vertices, faces) + repr(dataclasses.astuple(params))).encode()
    ).hexdigest()
    out = root / "vhacd" / f"{key}.obj"
    if out.exists():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent) as tmp:
        src = Path(tmp) / "mesh.obj"
        _write_obj(src, vertices=vertices, faces=faces)
        with atomic_path(out) as dst:
            with suppress_c_output():
                pb.vhacd(
                    str(src),
                    str(dst),
                    str(Path(tmp) / "vhacd.log"),
                    resolution=params.resolution,
                    concavity=params.concavity,
                    maxNumVerticesPerCH=params.max_vertices_per_hull,
                    minVolumePerCH=params.min_volume_per_hull,
                    depth=params.depth,
                    planeDownsampling=params.plane_downsampling,
                    convexhullDownsampling=params.hull_downsampling,
                )
            if not dst.exists() or dst.stat().st_size == 0:
                raise RuntimeError("V-HACD produced no convex pieces for the object mesh")
    return out


def _write_obj(path: Path, *, vertices: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.9f} {y:.9f} {z:.9f}" for x, y, z in np.asarray(vertices, dtype=np.float64)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(faces, dtype=np.int64)]
    path.write_text("\n".join(lines) + "\n")


def read_obj_pieces(path: Path) -> list[np.ndarray]:
    """The vertex sets of the ``o``/``g`` groups of a V-HACD .obj: list of (k, 3) float64."""
    pieces: list[list[list[float]]] = []
    current: list[list[float]] | None = None
    for line in Path(path).read_text().splitlines():
        if line.startswith(("o ", "g ")) or current is None and line.startswith("v "):
            current = []
            pieces.append(current)
        if line.startswith("v "):
            current.append([float(t) for t in line.split()[1:4]])
    return [np.asarray(p, dtype=np.float64) for p in pieces if p]


class Simulator:
    """One pybullet DIRECT client, reused for many grasps (one per worker process)."""

    def __init__(self, params: SimulationParams = SimulationParams()) -> None:
        self.params = params
        with suppress_c_output():
            self.client = pb.connect(pb.DIRECT)
        if self.client < 0:
            raise RuntimeError("could not start a pybullet DIRECT client")

    def close(self) -> None:
        if self.client >= 0:
            pb.disconnect(physicsClientId=self.client)
            self.client = -1

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()

    def displacement(
        self,
        *,
        hand_vertices: np.ndarray,
        hand_faces: np.ndarray,
        pieces_obj: Path,
        center_of_mass: np.ndarray,
        gravity: np.ndarray,
    ) -> float:
        """Object centre-of-mass displacement in metres after the protocol's steps.

        hand_vertices: (V, 3) float, metres, object frame; hand_faces: (F, 3) int.
        pieces_obj: .obj of the object's convex pieces (``convex_decomposition``), object frame.
        center_of_mass: (3,) float, object frame. gravity: (3,) float, m/s², object frame.
        """
        c, prm = self.client, self.params
        pb.resetSimulation(physicsClientId=c)
        pb.setPhysicsEngineParameter(
            fixedTimeStep=prm.time_step_s,
            numSolverIterations=prm.solver_iterations,
            physicsClientId=c,
        )
        pb.setGravity(*np.asarray(gravity, dtype=float).tolist(), physicsClientId=c)

        hand_shape = pb.createCollisionShape(
            pb.GEOM_MESH,
            vertices=np.asarray(hand_vertices, dtype=np.float64).tolist(),
            indices=np.asarray(hand_faces, dtype=np.int64).reshape(-1).tolist(),
            flags=pb.GEOM_FORCE_CONCAVE_TRIMESH,
            physicsClientId=c,
        )
        hand = pb.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=hand_shape, physicsClientId=c
        )
        pb.changeDynamics(
            hand,
            -1,
            lateralFriction=prm.hand_friction,
            restitution=prm.hand_restitution,
            physicsClientId=c,
        )

        com = np.asarray(center_of_mass, dtype=float)
        obj_shape = pb.createCollisionShape(
            pb.GEOM_MESH,
            fileName=str(pieces_obj),
            collisionFramePosition=(-com).tolist(),
            physicsClientId=c,
        )
        if obj_shape < 0:
            raise RuntimeError(f"pybullet could not load the convex pieces in {pieces_obj}")
        obj = pb.createMultiBody(
            baseMass=prm.object_mass_kg,
            baseCollisionShapeIndex=obj_shape,
            basePosition=com.tolist(),
            physicsClientId=c,
        )
        pb.changeDynamics(
            obj,
            -1,
            lateralFriction=prm.object_friction,
            restitution=prm.object_restitution,
            physicsClientId=c,
        )
        start = np.asarray(pb.getBasePositionAndOrientation(obj, physicsClientId=c)[0])
        for _ in range(prm.steps):
            pb.stepSimulation(physicsClientId=c)
        end = np.asarray(pb.getBasePositionAndOrientation(obj, physicsClientId=c)[0])
        return float(np.linalg.norm(end - start))
