"""ControlState, the once-per-tick Pinocchio state of both controllers, vs the direct forms."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control.mass import MassSolver
from hrsm.control.state import ControlState
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.model import Robot
from hrsm.sim import Measurement
from tests.reference.avoidance import link_wrench_torque
from tests.reference.state import frame_point_jacobian, point_forces_torque


def _state(robot: Robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    return robot.random_configuration(rng, 0.6), rng.standard_normal(robot.nv) * 0.3


def _measurement(robot: Robot, q: np.ndarray, v: np.ndarray, t: float) -> Measurement:
    return Measurement(
        time=t,
        arm_q=q,
        arm_v=v,
        joint_angles=q[robot.joint_q_indices],
        joint_rates=v[robot.joint_v_indices],
        base_quaternion=None,
        base_rate=None,
        object_pose=None,
        object_twist=None,
        sensor_links=np.array([14]),
        sensor_forces=np.array([3.0]),
    )


def test_mass_matrix_and_bias_are_pinocchios(paper_robot: Robot, rng: np.random.Generator) -> None:
    state = ControlState(paper_robot)
    q, v = _state(paper_robot, rng)
    state.update_state(q, v)
    jv = paper_robot.joint_v_indices
    M_full = paper_robot.mass_matrix(q)
    M = M_full[np.ix_(jv, jv)]
    assert np.array_equal(state.M, state.M.T), "M is not symmetric"
    assert np.allclose(state.M, M_full, rtol=1e-13, atol=1e-12), "M ≠ Pinocchio's CRBA"
    assert np.allclose(state.M_joints, M, rtol=1e-13, atol=1e-12), "M_joints ≠ the block M_θθ"
    h = paper_robot.bias_forces(q, v)
    assert np.allclose(state.h, h, rtol=1e-13, atol=1e-12), "h ≠ the bias forces"
    assert np.allclose(state.h_joints, h[jv], rtol=1e-13, atol=1e-12)
    assert isinstance(state.mass, MassSolver) and state.mass is state.mass
    B = rng.standard_normal((paper_robot.n_links, 3))
    assert np.allclose(state.mass.solve(B), np.linalg.solve(M, B), rtol=1e-9, atol=1e-12)


def test_state_is_read_only_and_fresh_after_each_update(
    paper_robot: Robot, rng: np.random.Generator
) -> None:
    state = ControlState(paper_robot)
    q, v = _state(paper_robot, rng)
    measurement = _measurement(paper_robot, q, v, 0.25)
    state.update(measurement)
    assert state.measurement is measurement and state.time == 0.25
    with pytest.raises(ValueError, match="read-only"):
        state.q[0] = 1.0
    with pytest.raises(AttributeError):
        state.M = np.eye(paper_robot.nv)  # type: ignore[misc]
    first_stamp, first_mass = state.stamp, state.mass
    q2, v2 = _state(paper_robot, rng)
    state.update_state(q2, v2, 0.5)
    assert state.stamp == first_stamp + 1 and state.measurement is None
    assert state.mass is not first_mass, "the factorisation of the previous tick was kept"
    assert np.allclose(state.M, paper_robot.mass_matrix(q2), atol=1e-12)
    with pytest.raises(InvalidStateError, match="q, v"):
        state.update_state(q2[:-1], v2)


def test_contact_torque_sums_its_sources(paper_robot: Robot, rng: np.random.Generator) -> None:
    calls = []

    def source(state: ControlState) -> np.ndarray:
        calls.append(state.stamp)
        return np.arange(state.nv, dtype=float)

    state = ControlState(paper_robot, [source, lambda state: None])
    state.update_state(*_state(paper_robot, rng))
    assert np.array_equal(state.contact_torque, np.arange(paper_robot.nv, dtype=float))
    assert np.array_equal(ControlState(paper_robot).contact_torque, np.zeros(paper_robot.nv))
    assert state.contact_torque is state.contact_torque  # computed once per tick
    assert calls == [state.stamp]
    wrong = ControlState(paper_robot, [lambda state: np.zeros(2)])
    with pytest.raises(InvalidStateError, match="contact_torque"):
        _ = wrong.contact_torque
    with pytest.raises(InvalidParameterError, match="contact_torque_sources"):
        ControlState(paper_robot, [3.0])  # type: ignore[list-item]


def test_link_axes_are_the_frame_origins_and_next_joints(
    paper_robot: Robot, rng: np.random.Generator
) -> None:
    state = ControlState(paper_robot)
    state.update_state(*_state(paper_robot, rng))
    data = state.data
    next_joint = np.asarray(paper_robot.arm.link.next_joint_position)
    starts = np.array([data.oMf[f].translation for f in paper_robot.link_frame_ids])
    ends = np.array([data.oMf[f].act(next_joint) for f in paper_robot.link_frame_ids])
    for k in (1, 7, paper_robot.n_links):  # one link, before the batch is taken
        start, end = state.link_axis(k)
        assert np.array_equal(start, starts[k - 1]) and np.array_equal(end, ends[k - 1])
    all_starts, all_ends = state.link_axes()
    assert np.allclose(all_starts, starts, atol=1e-14) and np.allclose(all_ends, ends, atol=1e-14)
    state._chain = False  # the general path: frame placements
    state._axes = None
    general_starts, general_ends = state.link_axes()
    assert np.allclose(general_starts, starts, atol=1e-14)
    assert np.allclose(general_ends, ends, atol=1e-14)


def test_point_jacobians_agree(paper_robot: Robot, rng: np.random.Generator) -> None:
    state = ControlState(paper_robot)
    state.update_state(*_state(paper_robot, rng))
    frame = paper_robot.link_frame_ids[9]
    joint = int(state.link_joints[9])
    point = state.link_axis(10)[0] + np.array([0.01, 0.02, 0.03])
    J_frame = frame_point_jacobian(state, frame, point)
    assert np.allclose(J_frame[:3], state.point_jacobian(joint, point), atol=1e-12)
    assert np.allclose(state.point_velocity(joint, point), J_frame[:3] @ state.v, atol=1e-12)


def test_point_forces_map_like_the_stacked_frame_jacobians(
    paper_robot: Robot, rng: np.random.Generator
) -> None:
    state = ControlState(paper_robot)
    state.update_state(*_state(paper_robot, rng))
    model, data = state.model, state.data
    jv = paper_robot.joint_v_indices
    jacobians = np.stack(
        [
            pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:, jv]
            for f in paper_robot.link_frame_ids
        ]
    )
    starts, _ = state.link_axes()
    links = rng.integers(0, paper_robot.n_links, 40)
    points = starts[links] + rng.standard_normal((40, 3)) * 0.1
    forces = rng.standard_normal((40, 3))
    expected = link_wrench_torque(jacobians, starts, links, points, forces)
    assert np.allclose(point_forces_torque(state, links, points, forces), expected, atol=1e-12)
