"""The avoidance terms' fused compiled calls equal their laws' array forms (1e-12).

τ_avoid (:func:`~hrsm.control.avoidance_kernel.obstacle_avoidance_kernel`) and τ_self with
its null-space projection (:func:`~hrsm.control.avoidance_kernel.
self_collision_projected_kernel`) against ``reference_torque`` (the laws' ``compute_from``),
on seeded states of both scenarios, with obstacles placed inside the activation distance.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrsm.control.paper_config import AvoidanceConfig, SelfCollisionConfig
from hrsm.control.state import ControlState
from hrsm.control.terms import ClosestPointBatch, ObstacleAvoidanceTerm, SelfCollisionTerm
from hrsm.model.world import Cylinder
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement

TOLERANCE = 1e-12


def _measurements(setup, times, seed: int) -> list[Measurement]:
    world = setup.world
    robot = world.robot
    rng = np.random.default_rng(seed)
    links = [s.link for s in setup.config.sensors]
    attitude = robot.base_v_slice.stop > 0
    out = []
    for t in times:
        angles = np.zeros(robot.n_links)
        angles[15:] = math.radians(32.0)
        angles += 0.05 * rng.standard_normal(robot.n_links)
        q = world.initial_configuration(robot.configuration(angles))
        v = 0.05 * rng.standard_normal(world.nv)
        out.append(
            Measurement(
                time=t,
                arm_q=q[: robot.nq],
                arm_v=v[: robot.nv],
                joint_angles=q[robot.joint_q_indices],
                joint_rates=v[robot.joint_v_indices],
                base_quaternion=q[:4] if attitude else None,
                base_rate=v[:3] if attitude else None,
                object_pose=q[world.object_q_slice] if world.free_object else None,
                object_twist=v[world.object_v_slice] if world.free_object else None,
                sensor_links=np.array(links, dtype=int),
                sensor_forces=np.full(len(links), 5.0),
            )
        )
    return out


def _near_obstacles(state: ControlState, links: tuple[int, ...]) -> tuple[Cylinder, ...]:
    """Cylinders (radius 0.1 m, axis z) 0.03 m off the given links' capsules."""
    starts, ends = state.link_axes()
    obstacles = []
    for k, link in enumerate(links):
        start, end = starts[link - 1], ends[link - 1]
        direction = (end - start) / np.linalg.norm(end - start)
        normal = np.cross(direction, [0.0, 0.0, 1.0])
        normal /= np.linalg.norm(normal)
        center = 0.5 * (start + end) + (0.1 + 0.05 + 0.03) * normal
        obstacles.append(Cylinder(f"near{k}", 0.1, 0.6, tuple(center), (0.0, 0.0, 1.0)))
    return tuple(obstacles)


def _scale(value: np.ndarray) -> float:
    return TOLERANCE * max(1.0, float(np.max(np.abs(value), initial=0.0)))


@pytest.mark.parametrize("name", ["scenario1", "scenario2"])
@pytest.mark.parametrize("mass_weighted", [True, False])
def test_compiled_obstacle_term_equals_the_law(name: str, mass_weighted: bool) -> None:
    setup = build_scenario(load_scenario(name), name)
    robot = setup.world.robot
    state = ControlState(robot)
    measurements = _measurements(setup, [1.0 + 0.5 * k for k in range(6)], seed=11)
    state.update(measurements[0])
    config = AvoidanceConfig(_near_obstacles(state, (3, 6, 12, 20)), mass_weighted=mass_weighted)
    batch = ClosestPointBatch()
    term = ObstacleAvoidanceTerm(robot, config, batch)
    active = 0
    for measurement in measurements:
        state.update(measurement)
        term.compiled = True
        compiled = term.torque(state, measurement)
        distance = term.signals()["avoidance_min_distance"]
        term.compiled = False
        expected = term.torque(state, measurement)
        assert np.max(np.abs(compiled - expected)) <= _scale(expected)
        assert abs(distance - term.signals()["avoidance_min_distance"]) <= TOLERANCE
        active += bool(np.any(expected != 0.0))
    assert active >= 3, "too few states with an active obstacle to compare"


def test_compiled_obstacle_term_without_obstacles_or_active_pairs() -> None:
    setup = build_scenario(load_scenario("scenario2"), "scenario2")
    robot = setup.world.robot
    state = ControlState(robot)
    far = (Cylinder("far", 0.1, 0.5, (50.0, 0.0, 0.0)),)
    for obstacles in ((), far):
        term = ObstacleAvoidanceTerm(robot, AvoidanceConfig(obstacles), ClosestPointBatch())
        for measurement in _measurements(setup, [1.0, 2.0], seed=3):
            state.update(measurement)
            torque = term.torque(state, measurement)
            assert torque.shape == (robot.n_links,) and np.all(torque == 0.0)
            expected = term.reference_torque(state)
            assert np.all(expected == 0.0)
        distance = term.signals()["avoidance_min_distance"]
        assert distance == np.inf if not obstacles else distance > 40.0


def test_compiled_self_collision_term_equals_the_law_in_scenario2() -> None:
    """The controller's own term: J_aug from the force row, then with the transport's rows."""
    setup = build_scenario(load_scenario("scenario2"), "scenario2")
    controller = setup.controller
    own = controller.terms[-1]
    assert isinstance(own, SelfCollisionTerm) and own.compiled
    counts = set()
    for measurement in _measurements(setup, [1.0, 6.0, 11.5, 12.5, 15.0, 20.0], seed=7):
        controller.compute(measurement)  # the primary rows of this tick
        state = controller.state
        compiled = own.torque(state, measurement)
        distance = own.signals()["self_min_distance"]
        expected = own.reference_torque(state)
        assert np.max(np.abs(compiled - expected)) <= _scale(expected)
        assert abs(distance - own.signals()["self_min_distance"]) <= TOLERANCE
        counts.add(own._stacked_rows())
    assert counts == {1, 4}, counts  # before t0 the force row, then with J_lin of C_j


@pytest.mark.parametrize("rows", [0, 1])
def test_compiled_self_collision_term_equals_the_law_in_scenario1(rows: int) -> None:
    setup = build_scenario(load_scenario("scenario1"), "scenario1")
    controller = setup.controller
    robot = controller.robot
    config = SelfCollisionConfig(tuple(range(15, 25)), tuple(range(1, 15)))
    primary = controller.terms[:1] if rows else ()
    own = SelfCollisionTerm(robot, config, 1e-6, ClosestPointBatch(), primary)
    for measurement in _measurements(setup, [2.0, 8.0, 9.0], seed=9):
        controller.compute(measurement)
        state = controller.state
        compiled = own.torque(state, measurement)
        expected = own.reference_torque(state)
        assert np.max(np.abs(compiled - expected)) <= _scale(expected)
        assert np.any(expected != 0.0)
