"""The compiled object transport equals its numpy reference (1e-12, seeded scenario-2 states).

:func:`~hrsm.control.object_control.object_queries`, ``object_contacts`` and ``object_step``
against :mod:`tests.reference.object_transport`, for both mappings and subspace choices, on
the scenario's transport term latched at t0; J of the contact point also equals Pinocchio's
frame Jacobian shifted to it.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrsm.control import object_control
from hrsm.control.object_control import object_params
from hrsm.control.state import ControlState
from hrsm.control.terms import ClosestPointBatch, ObjectTransportTerm
from hrsm.geometry import closest_points_of_segment_stack
from hrsm.jit import as_struct
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement
from tests.reference import object_transport as reference
from tests.reference.state import frame_point_jacobian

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


def _copy(work):
    return type(work)(*(np.array(field, copy=True) for field in work))


@pytest.fixture(scope="module")
def scenario2():
    return build_scenario(load_scenario("scenario2"), "scenario2")


@pytest.mark.parametrize("mass_weighted", [True, False])
@pytest.mark.parametrize("subspaces", [("motion", "motion", "constraint"), ("constraint",) * 3])
def test_object_step_equals_the_reference(scenario2, mass_weighted, subspaces) -> None:
    robot = scenario2.world.robot
    config = scenario2.controller.config
    term = ObjectTransportTerm(
        robot, config.object_transport, config.damping_threshold, ClosestPointBatch()
    )
    state = ControlState(robot)
    for measurement in _measurements(scenario2, 8, seed=4):
        state.update(measurement)
        state.link_axes()
        term.torque(state, measurement)  # latches C_j at the first tick
        link = term.summary()["object_grip_link"]
        params = object_params(
            config.object_transport.gains,
            mass_weighted,
            subspaces,
            config.damping_threshold,
            candidates=term.params.candidates,
            joint_v=term.params.joint_v,
            target_radius=term.params.target_radius,
            link_radius=term.params.link_radius,
            contact_gap=term.params.contact_gap,
        )
        starts, ends = state.link_axes()
        axis = state.target_axis(config.object_transport.target, True)
        stack, expected_stack = np.zeros((2, 4, params.candidates.size, 3))
        object_control.object_queries(as_struct(params), starts, ends, *axis, stack)
        reference.object_queries(params, starts, ends, *axis, expected_stack)
        assert np.array_equal(stack, expected_stack)
        closest = closest_points_of_segment_stack(stack)
        work, expected = _copy(term.work), _copy(term.work)
        object_control.object_contacts(as_struct(params), as_struct(work), closest)
        reference.object_contacts(params, expected, closest)
        placement = state.data.oMf[robot.link_frame_ids[link - 1]].homogeneous
        args = (placement, (0.3, 0.02), state.joint_jacobians, state.v, state.M_joints)
        args += (state.mass.lower_inverse,)
        assert object_control.object_step(as_struct(params), as_struct(work), *args)
        assert reference.object_step(params, expected, *args)
        assert float(np.max(np.abs(expected.torque))) > 0.0, "no torque to compare"
        for name, got, want in zip(work._fields, work, expected, strict=True):
            if name in ("rate", "axis_torques", "weighted", "projected"):
                continue
            if got.dtype == bool:
                assert np.array_equal(got, want), name
                continue
            scale = max(1.0, float(np.max(np.abs(want), initial=0.0)))
            assert np.max(np.abs(got - want), initial=0) <= TOLERANCE * scale, name
        shifted = frame_point_jacobian(state, robot.link_frame_ids[link - 1], work.point)
        J = shifted[:3, robot.joint_v_indices]
        assert np.max(np.abs(work.J_linear - J)) <= TOLERANCE * max(1.0, np.max(np.abs(J)))
