"""QP tasks and limits: Jacobians and drifts against finite differences and Pinocchio."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control.qp import (
    BASE_TORQUE_UNIT,
    AccelerationLimit,
    BaseAttitudeTask,
    BaseDynamics,
    ControlState,
    DistanceBarrier,
    JointTrajectoryTask,
    PointTask,
    PostureTask,
    QPController,
    QPDimensionError,
    Task,
    TorqueLimit,
    WitnessPair,
)
from hrsm.control.trajectory import CartesianLine, JointTrajectory
from hrsm.errors import InvalidParameterError
from hrsm.model import Robot
from tests.reference.qp_barrier import distance_barrier

ROBOTS = [(1, "fixed"), (2, "attitude")]


@pytest.fixture(scope="module", params=ROBOTS, ids=["s1-fixed", "s2-attitude"])
def robot(request: pytest.FixtureRequest) -> Robot:
    return Robot.paper(*request.param)


def _tasks(robot: Robot, q: np.ndarray) -> list[Task]:
    """One of each task, with static targets (the generic checks below need ẏ_d = 0)."""
    angles = q[robot.joint_q_indices]
    target = angles + 0.1
    tasks: list[Task] = [
        JointTrajectoryTask(robot, JointTrajectory(target, target, 0.0, 1.0)),
        JointTrajectoryTask(
            robot, JointTrajectory(target[[2, 5]], target[[2, 5]], 0.0, 1.0), joints=[3, 6]
        ),
        PostureTask(robot, target),
        PointTask(robot, "tip", [3.0, 1.0, 0.5]),
        PointTask(robot, "link_12", [1.0, 2.0, 0.0], point_local=[0.1, 0.02, -0.03], axes=(0, 2)),
    ]
    if robot.nq != robot.nv:
        tasks.append(BaseAttitudeTask(robot, target=q[:4]))  # e = 0: ė = −ω exactly
    return tasks


def _state_at(robot: Robot, q: np.ndarray, v: np.ndarray) -> ControlState:
    state = ControlState(robot)
    state.update_state(q, v, 0.0)
    return state


def _random_state(robot: Robot, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return robot.random_configuration(rng, angle_range=1.0), rng.normal(scale=0.3, size=robot.nv)


@pytest.mark.parametrize("seed", [0, 1])
def test_task_jacobians_match_finite_differences(robot: Robot, seed: int) -> None:
    q, v = _random_state(robot, seed)
    dt = 1e-6
    plus = _state_at(robot, pin.integrate(robot.model, q, v * dt), v)
    minus = _state_at(robot, pin.integrate(robot.model, q, -v * dt), v)
    state = _state_at(robot, q, v)
    for task in _tasks(robot, q):
        J = task.compute_jacobian(state)
        assert J.shape == (task.n_rows, state.nx), f"Wrong Jacobian shape ({task!r})."
        rate = (task.compute_error(plus) - task.compute_error(minus)) / (2 * dt)
        np.testing.assert_allclose(
            rate, -J[:, : state.nv] @ v, atol=1e-6, err_msg=f"Wrong Jacobian ({task!r})."
        )
        np.testing.assert_allclose(
            task.compute_error_rate(state),
            -J[:, : state.nv] @ v,
            atol=1e-10,
            err_msg=f"Wrong error rate ({task!r}).",
        )
        if state.n_base:
            assert not J[:, state.nv :].any(), "no task reads U_b directly"


@pytest.mark.parametrize("seed", [0, 1])
def test_task_drifts_match_finite_differences(robot: Robot, seed: int) -> None:
    q, v = _random_state(robot, seed)
    dt = 1e-5
    plus = _state_at(robot, pin.integrate(robot.model, q, v * dt), v)
    minus = _state_at(robot, pin.integrate(robot.model, q, -v * dt), v)
    state = _state_at(robot, q, v)
    for task in _tasks(robot, q):
        # J̇ v = d/dt (J v) along the motion with v̇ = 0
        expected = (
            task.compute_jacobian(plus)[:, : state.nv] @ v
            - task.compute_jacobian(minus)[:, : state.nv] @ v
        ) / (2 * dt)
        np.testing.assert_allclose(
            task.compute_drift(state), expected, atol=1e-6, err_msg=f"Wrong drift ({task!r})."
        )


def test_point_acceleration_matches_pinocchio_classical_acceleration(robot: Robot) -> None:
    rng = np.random.default_rng(4)
    q, v = _random_state(robot, 4)
    a = rng.normal(size=robot.nv)
    offset = np.array([0.1, 0.02, -0.03])
    model = pin.Model(robot.model)  # a copy: the robot's model is never modified
    parent = model.frames[model.getFrameId("link_12")]
    placement = parent.placement * pin.SE3(np.eye(3), offset)
    frame = model.addFrame(
        pin.Frame("probe", parent.parentJoint, placement, pin.FrameType.OP_FRAME)
    )
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, a)
    pin.updateFramePlacements(model, data)
    expected = pin.getFrameClassicalAcceleration(model, data, frame, pin.LOCAL_WORLD_ALIGNED)
    task = PointTask(robot, "link_12", np.zeros(3), point_local=offset)
    state = _state_at(robot, q, v)
    predicted = task.compute_jacobian(state)[:, : state.nv] @ a + task.compute_drift(state)
    np.testing.assert_allclose(predicted, expected.linear, atol=1e-10)
    np.testing.assert_allclose(task.point(state)[1], data.oMf[frame].translation, atol=1e-12)


def test_satisfied_tasks_ask_for_nothing(robot: Robot) -> None:
    q = robot.random_configuration(np.random.default_rng(8), angle_range=1.0)
    state = _state_at(robot, q, np.zeros(robot.nv))
    angles = q[robot.joint_q_indices]
    tip = state.data.oMf[robot.tip_frame_id].translation.copy()
    tasks: list[Task] = [
        JointTrajectoryTask(robot, JointTrajectory(angles, angles, 0.0, 1.0)),
        PostureTask(robot, angles),
        PointTask(robot, "tip", tip),
    ]
    if state.n_base:
        tasks.append(BaseAttitudeTask(robot, target=q[:4]))
    for task in tasks:
        _, b = task.compute_residual(state)
        np.testing.assert_allclose(b, 0.0, atol=1e-9, err_msg=f"{task!r} asks for motion")


def test_point_task_follows_a_moving_reference() -> None:
    robot = Robot.paper(1)
    state = _state_at(robot, robot.neutral(), np.zeros(robot.nv))
    line = CartesianLine([1.0, 0.0, 0.0], [2.0, 0.0, 0.0], 0.0, 1.0)
    task = PointTask(robot, "tip", line, kp=0.0, kd=0.0)
    state.update_state(robot.neutral(), np.zeros(robot.nv), 0.25)
    np.testing.assert_allclose(task.compute_feedforward(state), line.evaluate(0.25).acceleration)


def test_joint_task_picks_its_joints_from_a_whole_arm_reference() -> None:
    robot = Robot.paper(1)
    reference = JointTrajectory(np.zeros(24), np.arange(24.0), 0.0, 1.0)
    task = JointTrajectoryTask(robot, reference, joints=[3, 10])
    state = _state_at(robot, robot.neutral(), np.zeros(robot.nv))
    state.update_state(robot.neutral(), np.zeros(robot.nv), 2.0)
    np.testing.assert_allclose(task.compute_error(state), [2.0, 9.0])
    assert task.compute_jacobian(state)[1, robot.joint_v_indices[9]] == 1.0


# --------------------------------------------------------------------------------------------
# limits
# --------------------------------------------------------------------------------------------
def test_dynamics_rows_match_forward_dynamics(robot: Robot) -> None:
    rng = np.random.default_rng(12)
    q, v = _random_state(robot, 12)
    tau = rng.normal(scale=30.0, size=robot.nv)
    a = pin.aba(robot.model, robot.model.createData(), q, v, tau)
    state = _state_at(robot, q, v)
    x = np.concatenate([a, tau[:3] / BASE_TORQUE_UNIT]) if state.n_base else a
    equality = BaseDynamics(robot).compute(state)
    if state.n_base:
        assert equality is not None
        np.testing.assert_allclose(equality.A @ x, equality.b, atol=1e-8)
    else:
        assert equality is None
    limit = TorqueLimit(robot, 25.0, base_limit=40.0)
    G, h = limit.compute(state)
    assert G.shape == (limit.max_rows, state.nx)
    joint_tau = tau[robot.joint_v_indices]
    expected = np.concatenate([joint_tau - 25.0, -joint_tau - 25.0])
    if state.n_base:
        unit = BASE_TORQUE_UNIT  # the base rows are in kN m
        expected = np.concatenate([expected, (tau[:3] - 40.0) / unit, (-tau[:3] - 40.0) / unit])
    np.testing.assert_allclose(G @ x - h, expected, atol=1e-8, err_msg="Wrong torque rows.")
    box = AccelerationLimit(robot, 3.0).compute(state)
    np.testing.assert_allclose(
        box.G @ x - box.h,
        np.concatenate([a[robot.joint_v_indices], -a[robot.joint_v_indices]]) - 3.0,
    )


def _distance(
    robot: Robot, q: np.ndarray, local: list[tuple[int, np.ndarray]], normal: np.ndarray
) -> float:
    """nᵀ (p_a − p_b) of two body-fixed points given in their joint frames (0: world)."""
    data = robot.model.createData()
    pin.forwardKinematics(robot.model, data, q)
    points = [point if joint == 0 else data.oMi[joint].act(point) for joint, point in local]
    return float(normal @ (points[0] - points[1]))


def test_barrier_rows_match_finite_differences(robot: Robot) -> None:
    rng = np.random.default_rng(2)
    q, v = _random_state(robot, 2)
    a = rng.normal(size=robot.nv)
    state = _state_at(robot, q, v)
    joint_a = int(robot.model.frames[robot.link_frame_ids[19]].parentJoint)
    joint_b = int(robot.model.frames[robot.link_frame_ids[4]].parentJoint)
    normal = rng.normal(size=3)
    normal /= np.linalg.norm(normal)
    for b_joint in (joint_b, 0):
        p_a = state.data.oMi[joint_a].act(np.array([0.1, 0.0, 0.02]))
        p_b = state.data.oMi[b_joint].act(np.array([0.05, 0.01, 0.0])) if b_joint else np.ones(3)
        local = [
            (joint_a, state.data.oMi[joint_a].actInv(p_a)),
            (b_joint, state.data.oMi[b_joint].actInv(p_b) if b_joint else p_b),
        ]
        pair = WitnessPair(joint_a, p_a, b_joint, p_b, normal, offset=0.1)
        rows = distance_barrier(state, [pair], k1=0.0, k2=0.0, d_safe=0.0)
        assert rows is not None
        J_rel, drift = -rows.G[0, : state.nv], rows.h[0]  # k1 = k2 = 0: h = nᵀ(J̇_a − J̇_b) v
        step = 1e-4

        def d(t: float, q: np.ndarray = q, local: list = local) -> float:
            return _distance(
                robot, pin.integrate(robot.model, q, v * t + 0.5 * a * t * t), local, normal
            )

        rate = (d(step) - d(-step)) / (2 * step)
        acceleration = (d(step) - 2 * d(0.0) + d(-step)) / step**2
        assert d(0.0) == pytest.approx(float(normal @ (p_a - p_b)))
        np.testing.assert_allclose(J_rel @ v, rate, atol=1e-6, err_msg="Wrong ḋ.")
        np.testing.assert_allclose(J_rel @ a + drift, acceleration, atol=1e-4, err_msg="Wrong d̈.")
        gains = distance_barrier(state, [pair], k1=3.0, k2=7.0, d_safe=0.02)
        assert gains is not None
        expected = drift + 3.0 * rate + 7.0 * (float(normal @ (p_a - p_b)) - 0.1 - 0.02)
        assert gains.h[0] == pytest.approx(expected, abs=1e-5)


def test_barrier_keeps_the_closest_pairs() -> None:
    robot = Robot.paper(1)
    state = _state_at(robot, robot.neutral(), np.zeros(robot.nv))
    joint = int(robot.model.frames[robot.tip_frame_id].parentJoint)
    normal = np.array([0.0, 0.0, 1.0])
    pairs = [
        WitnessPair(joint, np.array([0.0, 0.0, gap]), 0, np.zeros(3), normal) for gap in (3, 1, 2)
    ]
    barrier = DistanceBarrier(max_pairs=2, k1=0.0, k2=1.0, d_safe=0.0, pairs=lambda s: pairs)
    rows = barrier.compute(state)
    assert rows is not None
    np.testing.assert_allclose(np.sort(rows.h), [1.0, 2.0])


# --------------------------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda r: PointTask(r, "no_such_frame", np.zeros(3)), "frame"),
        (lambda r: BaseAttitudeTask(r), "base_motion"),
        (lambda r: PostureTask(r, kp=-1.0), "kp"),
        (lambda r: PostureTask(r, np.zeros(3)), "posture"),
        (lambda r: JointTrajectoryTask(r, JointTrajectory([0.0], [1.0], 0, 1)), "n_joints"),
        (lambda r: JointTrajectoryTask(r, object()), "reference"),
        (lambda r: TorqueLimit(r, -1.0), "torque_limit"),
        (lambda r: DistanceBarrier(max_pairs=0), "max_pairs"),
    ],
)
def test_bad_parameters_raise_named_errors(make: Callable[[Robot], object], match: str) -> None:
    with pytest.raises(InvalidParameterError, match=match):
        make(Robot.paper(1, "fixed"))


class _WrongShapeTask(PostureTask):
    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        return np.zeros((self.n_rows, 2))


def test_controller_checks_task_shapes_at_construction() -> None:
    robot = Robot.paper(1)
    with pytest.raises(QPDimensionError, match="_WrongShapeTask"):
        QPController(robot, [[_WrongShapeTask(robot)]])
    with pytest.raises(InvalidParameterError, match="levels"):
        QPController(robot, [])
