"""Simulation displacement: free fall, a hand that holds, the V-HACD disk cache."""

from __future__ import annotations

import manifold3d as mf
import numpy as np
import pytest
import trimesh
from metric_shapes import box, sphere

from s2hgrasp.metrics import score_grasp
from s2hgrasp.metrics.simulation import SimulationParams, convex_decomposition, read_obj_pieces

G = 9.8
PRM = SimulationParams()
T = PRM.steps * PRM.time_step_s
FREE_FALL_CM = 0.5 * G * T**2 * 100
# pybullet integrates semi-implicitly: v_k = k g dt, x_n = g dt² n(n+1)/2
EULER_CM = G * PRM.time_step_s**2 * PRM.steps * (PRM.steps + 1) / 2 * 100


def hollow_box(outer: float, inner: float) -> trimesh.Trimesh:
    """A closed box with a closed cubic cavity: a "hand" that encloses an object."""
    solid = mf.Manifold.cube((outer,) * 3, center=True) - mf.Manifold.cube(
        (inner,) * 3, center=True
    )
    mesh = solid.to_mesh()
    return trimesh.Trimesh(vertices=mesh.vert_properties[:, :3], faces=mesh.tri_verts)


@pytest.mark.parametrize("gravity", [(0.0, 0.0, -G), (G, 0.0, 0.0)])
def test_far_hand_lets_the_object_fall_freely(gravity):
    obj = sphere(0.03, subdivisions=3)
    hand = box((0.08, 0.02, 0.09), centre=(0.0, 0.5, 0.0))
    m = score_grasp(
        hand_vertices=hand.vertices,
        hand_faces=hand.faces,
        obj=obj,
        gravity=gravity,
        metrics="displacement",
    )
    assert abs(EULER_CM - FREE_FALL_CM) < 0.1 * FREE_FALL_CM
    assert m.displacement_cm == pytest.approx(FREE_FALL_CM, rel=0.1)
    assert m.displacement_cm == pytest.approx(EULER_CM, rel=0.01)


def test_default_gravity_follows_the_table_normal():
    obj = sphere(0.03, subdivisions=3)
    hand = box((0.08, 0.02, 0.09), centre=(0.0, 0.5, 0.0))
    m = score_grasp(
        hand_vertices=hand.vertices,
        hand_faces=hand.faces,
        obj=obj,
        plane=[0.0, 1.0, 0.0, 0.3],  # normal +y: the object falls away from the hand
        metrics="displacement",
    )
    assert m.displacement_cm == pytest.approx(EULER_CM, rel=0.01)


def test_enclosing_grip_holds_the_object():
    obj = box((0.04, 0.04, 0.04))
    hand = hollow_box(outer=0.07, inner=0.044)
    m = score_grasp(hand_vertices=hand.vertices, hand_faces=hand.faces, obj=obj)
    assert m.displacement_cm < 0.5  # it can only drop into the 2 mm gap below it
    assert m.penetration_depth_cm == 0.0
    assert m.contact is True


def test_decomposition_is_cached_on_disk_and_silent(isolated_cache, capfd):
    tube = trimesh.creation.annulus(r_min=0.03, r_max=0.04, height=0.1, sections=48)
    first = convex_decomposition(vertices=tube.vertices, faces=tube.faces)
    out, err = capfd.readouterr()
    assert out == "" and err == ""  # V-HACD's C-level prints did not reach the terminal
    assert first.is_file() and first.parent.parent == isolated_cache
    mtime = first.stat().st_mtime_ns
    again = convex_decomposition(vertices=tube.vertices, faces=tube.faces)
    assert again == first and again.stat().st_mtime_ns == mtime
    pieces = read_obj_pieces(first)
    assert len(pieces) > 1  # a tube is not convex
    hull_volume = sum(trimesh.convex.convex_hull(p).volume for p in pieces)
    assert tube.volume * 0.98 < hull_volume < tube.volume * 1.7
    # the pieces leave most of the hole free: the tube's axis is outside every piece
    axis = np.array([[0.0, 0.0, z] for z in np.linspace(-0.04, 0.04, 5)])
    for p in pieces:
        assert not trimesh.convex.convex_hull(p).contains(axis).any()


@pytest.mark.parametrize("iterations", [SimulationParams().solver_iterations, 50])
def test_solver_iterations_reach_pybullet(isolated_cache, iterations):
    import pybullet as pb

    from s2hgrasp.metrics.simulation import Simulator

    assert SimulationParams().solver_iterations == 150  # GraspTTA's metric/simulate.py
    obj = sphere(0.03, subdivisions=2)
    hand = box((0.08, 0.02, 0.09), centre=(0.0, 0.5, 0.0))
    sim = Simulator(SimulationParams(solver_iterations=iterations))
    try:
        moved = sim.displacement(
            hand_vertices=hand.vertices,
            hand_faces=hand.faces,
            pieces_obj=convex_decomposition(vertices=obj.vertices, faces=obj.faces),
            center_of_mass=np.zeros(3),
            gravity=np.array([0.0, 0.0, -G]),
        )
        used = pb.getPhysicsEngineParameters(physicsClientId=sim.client)["numSolverIterations"]
    finally:
        sim.close()
    assert used == iterations
    assert moved * 100 == pytest.approx(EULER_CM, rel=0.01)  # free fall: no contact to solve
