"""The compiled avoidance steps equal their numpy references (1e-12, seeded states).

:func:`~hrsm.control.avoidance.obstacle_step` and
:func:`~hrsm.control.avoidance.self_collision_step` (both null spaces, 0 to 4 primary rows)
against :mod:`tests.reference.avoidance`, on seeded scenario-2 states with obstacles placed
inside the activation distance; the query builders equal theirs exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrsm.control import avoidance
from hrsm.control.gains import AvoidanceGains, SelfCollisionGains
from hrsm.control.paper_config import AvoidanceConfig
from hrsm.control.state import ControlState
from hrsm.control.terms import ClosestPointBatch, ObstacleAvoidanceTerm
from hrsm.geometry import closest_points_of_segment_stack
from hrsm.jit import as_struct
from hrsm.model.world import Cylinder
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement
from tests.reference import avoidance as reference

TOLERANCE = 1e-12


@pytest.fixture(scope="module")
def states() -> list[ControlState]:
    setup = build_scenario(load_scenario("scenario2"), "scenario2")
    world = setup.world
    robot = world.robot
    rng = np.random.default_rng(11)
    out = []
    for _ in range(4):
        angles = np.zeros(robot.n_links)
        angles[15:] = math.radians(32.0)
        angles += 0.05 * rng.standard_normal(robot.n_links)
        q = world.initial_configuration(robot.configuration(angles))
        state = ControlState(robot)
        state.update_state(q[: robot.nq], 0.05 * rng.standard_normal(robot.nv))
        out.append(state)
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


def _copy(work):
    return type(work)(*(np.array(field, copy=True) for field in work))


def _closest(params, state: ControlState, queries, size: int) -> np.ndarray:
    starts, ends = state.link_axes()
    stack, expected = np.zeros((4, size, 3)), np.zeros((4, size, 3))
    getattr(avoidance, queries)(as_struct(params), starts, ends, stack)
    getattr(reference, queries)(params, starts, ends, expected)
    assert np.array_equal(stack, expected)
    return closest_points_of_segment_stack(stack)


def _assert_works_equal(work, expected) -> None:
    for name, got, want in zip(work._fields, work, expected, strict=True):
        if name in ("wrench", "scratch", "unit", "column"):
            continue
        scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
        assert np.max(np.abs(got - want), initial=0.0) <= TOLERANCE * scale, name


@pytest.mark.parametrize("fractions", [(0.25, 0.75), (0.1, 0.5, 0.9)])
@pytest.mark.parametrize("mass_weighted", [True, False])
def test_obstacle_step_equals_the_reference(states, fractions, mass_weighted: bool) -> None:
    obstacles = _near_obstacles(states[0], (3, 6, 12, 20))
    gains = AvoidanceGains(kp1=0.5)
    params = avoidance.obstacle_params(obstacles, gains, 0.05, mass_weighted, fractions)
    active = 0
    for state in states:
        work = avoidance.obstacle_work(params, state.n_links)
        expected = _copy(work)
        size = state.n_links * len(fractions) * len(obstacles)
        closest = _closest(params, state, "obstacle_queries", size)
        args = (closest, state.support, state.world_jacobian, state.M_joints)
        smallest = avoidance.obstacle_step(as_struct(params), as_struct(work), *args)
        assert abs(smallest - reference.obstacle_step(params, expected, *args)) <= TOLERANCE
        _assert_works_equal(work, expected)
        active += bool(np.any(expected.torque != 0.0))
    assert active >= 3, "too few states with an active obstacle to compare"


@pytest.mark.parametrize("null_space", ["dynamic", "paper"])
@pytest.mark.parametrize("rows", [0, 1, 3, 4])
def test_self_collision_step_equals_the_reference(states, null_space: str, rows: int) -> None:
    pairs = [(i, j) for i in range(15, 25) for j in range(1, 15) if abs(i - j) >= 2]
    gains = SelfCollisionGains(k1=1.0, k2=5.0)
    params = avoidance.self_collision_params(pairs, gains, 0.05, null_space, 1e-6)
    rng = np.random.default_rng(rows)
    for state in states:
        work = avoidance.self_collision_work(params, state.n_links)
        expected = _copy(work)
        closest = _closest(params, state, "self_collision_queries", len(pairs))
        J_aug = np.vstack([state.world_jacobian[:3], rng.standard_normal((1, state.n_links))])
        args = (
            closest,
            state.support,
            state.world_jacobian,
            state.mass.lower_inverse,
            np.ascontiguousarray(J_aug[:rows]),
        )
        smallest = avoidance.self_collision_step(as_struct(params), as_struct(work), *args)
        assert abs(smallest - reference.self_collision_step(params, expected, *args)) <= TOLERANCE
        assert np.max(np.abs(expected.unprojected)) > 1e-3, "negligible torque to compare"
        _assert_works_equal(work, expected)


def test_obstacle_term_without_obstacles_or_active_pairs(states) -> None:
    state = states[0]
    far = (Cylinder("far", 0.1, 0.5, (50.0, 0.0, 0.0)),)
    for obstacles in ((), far):
        term = ObstacleAvoidanceTerm(state.robot, AvoidanceConfig(obstacles), ClosestPointBatch())
        torque = term.torque(state, None)
        assert torque.shape == (state.n_links,) and np.all(torque == 0.0)
        distance = term.signals()["avoidance_min_distance"]
        assert distance == np.inf if not obstacles else distance > 40.0


def test_the_controllers_self_collision_term_projects_on_the_primary_rows() -> None:
    """Scenario 2's τ_self: J_aug from the force row, then with the transport's J_lin of C_j."""
    setup = build_scenario(load_scenario("scenario2"), "scenario2")
    controller = setup.controller
    own = controller.terms[-1]
    world, robot = setup.world, setup.world.robot
    rng = np.random.default_rng(7)
    links = [s.link for s in setup.config.sensors]
    counts = set()
    for t in (1.0, 6.0, 11.5, 12.5, 15.0, 20.0):
        angles = np.zeros(robot.n_links)
        angles[15:] = math.radians(32.0)
        angles += 0.05 * rng.standard_normal(robot.n_links)
        q = world.initial_configuration(robot.configuration(angles))
        v = 0.05 * rng.standard_normal(world.nv)
        measurement = Measurement(
            time=t,
            arm_q=q[: robot.nq],
            arm_v=v[: robot.nv],
            joint_angles=q[robot.joint_q_indices],
            joint_rates=v[robot.joint_v_indices],
            base_quaternion=q[:4],
            base_rate=v[:3],
            object_pose=q[world.object_q_slice],
            object_twist=v[world.object_v_slice],
            sensor_links=np.array(links, dtype=int),
            sensor_forces=np.full(len(links), 5.0),
        )
        controller.compute(measurement)  # the primary rows of this tick
        state = controller.state
        torque = own.torque(state, measurement)
        count = own._stacked_rows()
        rows = np.vstack([row for term in own._primary for row in term.primary_rows])
        assert rows.shape[0] == count
        expected = _copy(own.work)
        closest = own._batch.points(own._slot, state)
        args = (state.support, state.world_jacobian, state.mass.lower_inverse, rows)
        reference.self_collision_step(own.params, expected, closest, *args)
        scale = max(1.0, float(np.max(np.abs(expected.torque))))
        assert np.max(np.abs(torque - expected.torque)) <= TOLERANCE * scale
        counts.add(count)
    assert counts == {1, 4}, counts  # before t0 the force row, then with J_lin of C_j
