"""Resting poses of an object dropped onto a table, simulated with pybullet (S2HGD, paper §4).

The paper drops each object from 20 cm above the table and lets it fall freely, ten times, to
get ten resting poses. Here each drop starts from a random orientation (uniform on SO(3), drawn
from a seeded generator) with the object's lowest point ``drop_height`` above the table top,
and the simulation runs until the object is at rest: linear speed below ``linear_tol`` and
angular speed below ``angular_tol`` for ``rest_steps`` consecutive steps (settle detection), or
until ``max_steps`` (then ``settled`` is False and the last pose is kept, counted in the card).

The object collides through its convex hull. On a flat table this is exact, not an
approximation: a rigid body resting on a plane touches it only at points of its convex hull.

The returned pose is tidied so that scenes are comparable: the object's bounding-box centre is
moved back above the world origin (objects may roll or slide) and its lowest vertex is placed
exactly on the table top z = 0 (removing the solver's contact margin of about a millimetre).
The rotation is the simulated one.
"""

from __future__ import annotations

import dataclasses
import os
import sys
from types import ModuleType

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

__all__ = ["RestingPose", "SettleSettings", "settle_object"]


def _pybullet() -> ModuleType:
    """Import pybullet without its build-time banner (printed from C on first import)."""
    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        os.dup2(devnull, 2)
        import pybullet
    finally:
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, devnull):
            os.close(fd)
    return pybullet


@dataclasses.dataclass(frozen=True)
class SettleSettings:
    """Physics of one drop; the defaults follow the paper's 20 cm drop."""

    drop_height: float = 0.20  # lowest point of the object above the table at release, metres
    time_step: float = 1.0 / 240.0  # seconds
    max_steps: int = 2400  # 10 s of simulated time
    rest_steps: int = 30  # consecutive quiet steps that count as "at rest"
    linear_tol: float = 2e-3  # m/s
    angular_tol: float = 2e-2  # rad/s
    lateral_friction: float = 0.6
    rolling_friction: float = 1e-3  # metres; stops round objects from rolling for ever
    spinning_friction: float = 1e-3
    restitution: float = 0.1
    mass: float = 0.2  # kg; resting poses do not depend on it, time to settle barely does


@dataclasses.dataclass(frozen=True)
class RestingPose:
    """Object frame → world frame, ``x_world = rotation @ x_object + translation``.

    rotation: (3, 3) float64. translation: (3,) float64, metres.
    initial_rotation: (3, 3) the random orientation the object was dropped in.
    steps: simulation steps until rest (or ``max_steps``). settled: whether rest was detected.
    """

    rotation: np.ndarray
    translation: np.ndarray
    initial_rotation: np.ndarray
    steps: int
    settled: bool

    @property
    def matrix(self) -> np.ndarray:
        """(4, 4) float64 homogeneous object → world transform."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.translation
        return out


def settle_object(
    *,
    vertices: np.ndarray,
    faces: np.ndarray,
    rng: np.random.Generator,
    settings: SettleSettings | None = None,
) -> RestingPose:
    """Drop the mesh from a random orientation onto the table plane z = 0 and return its rest.

    vertices: (V, 3) float, object-frame metres. faces: (F, 3) int (used for the mass centre).
    rng: the generator that draws the initial orientation (seed it per object and pose).
    """
    settings = settings or SettleSettings()
    vertices = np.asarray(vertices, dtype=np.float64)
    mesh = trimesh.Trimesh(vertices=vertices, faces=np.asarray(faces), process=False)
    com = mesh.center_mass if mesh.is_volume else vertices.mean(axis=0)
    hull = trimesh.convex.convex_hull(vertices)
    local = np.asarray(hull.vertices) - com  # body frame: centred on the mass centre

    initial = Rotation.random(random_state=rng)
    rot0 = initial.as_matrix()
    lowest = (local @ rot0.T)[:, 2].min()
    start = np.array([0.0, 0.0, settings.drop_height - lowest])

    pb = _pybullet()
    client = pb.connect(pb.DIRECT)
    try:
        pb.setGravity(0, 0, -9.81, physicsClientId=client)
        pb.setTimeStep(settings.time_step, physicsClientId=client)
        plane = pb.createCollisionShape(pb.GEOM_PLANE, physicsClientId=client)
        table = pb.createMultiBody(0, plane, physicsClientId=client)
        shape = pb.createCollisionShape(
            pb.GEOM_MESH, vertices=local.tolist(), physicsClientId=client
        )
        body = pb.createMultiBody(
            baseMass=settings.mass,
            baseCollisionShapeIndex=shape,
            basePosition=start.tolist(),
            baseOrientation=initial.as_quat().tolist(),  # scipy and pybullet: (x, y, z, w)
            physicsClientId=client,
        )
        for b in (table, body):
            pb.changeDynamics(
                b,
                -1,
                lateralFriction=settings.lateral_friction,
                rollingFriction=settings.rolling_friction,
                spinningFriction=settings.spinning_friction,
                restitution=settings.restitution,
                physicsClientId=client,
            )
        quiet, steps, settled = 0, 0, False
        while steps < settings.max_steps:
            pb.stepSimulation(physicsClientId=client)
            steps += 1
            lin, ang = pb.getBaseVelocity(body, physicsClientId=client)
            if (
                np.linalg.norm(lin) < settings.linear_tol
                and np.linalg.norm(ang) < settings.angular_tol
            ):
                quiet += 1
                if quiet >= settings.rest_steps:
                    settled = True
                    break
            else:
                quiet = 0
        pos, quat = pb.getBasePositionAndOrientation(body, physicsClientId=client)
    finally:
        pb.disconnect(physicsClientId=client)

    rot = Rotation.from_quat(quat).as_matrix()
    # Body frame = object frame shifted by the mass centre: x_w = R (x_o - com) + pos.
    trans = np.asarray(pos) - rot @ com
    world = vertices @ rot.T + trans
    lo, hi = world.min(axis=0), world.max(axis=0)
    centre = 0.5 * (lo + hi)
    trans = trans - np.array([centre[0], centre[1], lo[2]])
    return RestingPose(
        rotation=rot, translation=trans, initial_rotation=rot0, steps=steps, settled=settled
    )
