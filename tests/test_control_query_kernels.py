"""The in-place query builders of the closest-point batch equal the array forms (exactly)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrsm.control.state import ControlState
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement
from tests.reference import avoidance as reference_avoidance
from tests.reference import object_transport as reference_object


@pytest.fixture(scope="module")
def scenario2():
    setup = build_scenario(load_scenario("scenario2"), "scenario2")
    world = setup.world
    robot = world.robot
    rng = np.random.default_rng(5)
    angles = np.zeros(robot.n_links)
    angles[15:] = math.radians(30.0)
    angles += 0.1 * rng.standard_normal(robot.n_links)
    q = world.initial_configuration(robot.configuration(angles))
    v = 0.05 * rng.standard_normal(world.nv)
    links = [s.link for s in setup.config.sensors]
    measurement = Measurement(
        time=15.0,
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
    return setup.controller, measurement


def test_every_builder_writes_what_its_array_form_returns(scenario2) -> None:
    controller, measurement = scenario2
    _, transport, obstacles, own = controller.terms
    state = ControlState(controller.robot)
    state.update(measurement)
    starts, ends = state.link_axes()
    axis = state.target_axis(transport.config.target, True)
    sizes = [
        transport.params.candidates.size,
        24 * obstacles.params.fractions.size * obstacles.params.radii.size,
        own.params.first.size,
    ]
    builders = [
        lambda out: reference_object.object_queries(transport.params, starts, ends, *axis, out),
        lambda out: reference_avoidance.obstacle_queries(obstacles.params, starts, ends, out),
        lambda out: reference_avoidance.self_collision_queries(own.params, starts, ends, out),
    ]
    cases = []
    for term, size, build in zip((transport, obstacles, own), sizes, builders, strict=True):
        expected = np.zeros((4, size, 3))
        build(expected)
        out = np.full(expected.shape, np.nan)
        term._queries_into(state, out)
        np.testing.assert_array_equal(out, expected)
        cases.append((term, expected))
    # and the batch answers each slot from its part of the one stack
    batch = transport._batch
    for term, expected in cases:
        p_a, p_b = batch.points(term._slot, state)
        assert p_a.shape == (expected.shape[1], 3) and np.all(np.isfinite(p_b))
        np.testing.assert_array_equal(batch._parts[term._slot], expected)
