"""The compiled object transport equals its array form (1e-12, seeded scenario-2 states)."""

from __future__ import annotations

import math

import numpy as np

from hrsm.control.state import ControlState
from hrsm.control.terms import ClosestPointBatch, ObjectTransportTerm
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement

TOLERANCE = 1e-12


def _measurements(setup, count: int, seed: int) -> list[Measurement]:
    world = setup.world
    robot = world.robot
    rng = np.random.default_rng(seed)
    links = [s.link for s in setup.config.sensors]
    out = []
    for k in range(count):
        angles = np.zeros(robot.n_links)
        angles[15:] = math.radians(32.0)
        angles += 0.05 * rng.standard_normal(robot.n_links)
        q = world.initial_configuration(robot.configuration(angles))
        v = 0.05 * rng.standard_normal(world.nv)
        out.append(
            Measurement(
                time=12.5 + 0.5 * k,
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
        )
    return out


def test_compiled_object_transport_equals_the_array_form() -> None:
    setup = build_scenario(load_scenario("scenario2"), "scenario2")
    robot = setup.world.robot
    config = setup.controller.config
    terms = []
    for compiled in (True, False):
        term = ObjectTransportTerm(
            robot, config.object_transport, config.damping_threshold, ClosestPointBatch()
        )
        term.compiled = compiled
        terms.append(term)
    states = ControlState(robot), ControlState(robot)
    for measurement in _measurements(setup, 8, seed=4):
        torques = []
        for term, state in zip(terms, states, strict=True):
            state.update(measurement)
            state.link_axes()
            torques.append(term.torque(state, measurement))
        scale = max(1e-3, float(np.max(np.abs(torques[1]))))
        assert float(np.max(np.abs(torques[1]))) > 0.0  # transporting: a torque to compare
        assert np.max(np.abs(torques[0] - torques[1])) <= TOLERANCE * max(1.0, scale)
        (row,), (expected,) = terms[0].primary_rows, terms[1].primary_rows
        assert np.max(np.abs(row - expected)) <= TOLERANCE * max(1.0, np.max(np.abs(expected)))
        for key, value in terms[1].signals().items():
            np.testing.assert_allclose(terms[0].signals()[key], value, rtol=0, atol=1e-12)
