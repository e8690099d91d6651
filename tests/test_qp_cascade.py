"""The strict task-priority QP cascade: priority, limits, failures, persistence, closed loop."""

from __future__ import annotations

import time

import numpy as np
import proxsuite
import pytest

from hrsm.control.qp import (
    BASE_TORQUE_UNIT,
    INFINITY,
    STATUS_INPUT_ERROR,
    AccelerationLimit,
    BaseAttitudeTask,
    Constraint,
    DistanceBarrier,
    JointTrajectoryTask,
    PointTask,
    PostureTask,
    QPController,
    QPInputError,
    Residual,
    SoftConstraint,
    SolverSettings,
    TaskCascade,
    WitnessPair,
    build_level,
    status_name,
)
from hrsm.control.trajectory import JointTrajectory
from hrsm.model import Robot, World
from hrsm.sim import Measurement, SimulationConfig, Simulator
from tests.reference.qp_barrier import distance_barrier

SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED.value
TIGHT = SolverSettings(eps_abs=1e-10, eps_rel=0.0, max_iter=5000)


# --------------------------------------------------------------------------------------------
# random problems
# --------------------------------------------------------------------------------------------
def _random_levels(rng: np.random.Generator, n: int, rows: list[int]) -> list[Residual]:
    """Random (A_k, b_k) of full row rank m_k < n (Gaussian: full rank with probability 1)."""
    levels = []
    for m in rows:
        A = rng.normal(size=(m, n))
        assert np.linalg.matrix_rank(A) == m < n
        levels.append(Residual(A, rng.normal(size=m)))
    return levels


def _random_box(rng: np.random.Generator, n: int, count: int) -> Constraint:
    """|x_i| <= bound_i on ``count`` random coordinates, as G x <= h."""
    indices = rng.choice(n, size=count, replace=False)
    G = np.zeros((2 * count, n))
    G[np.arange(count), indices] = 1.0
    G[count + np.arange(count), indices] = -1.0
    bound = rng.uniform(0.05, 0.3, count)
    return Constraint(G, np.concatenate([bound, bound]))


def _cascade_solve(
    levels: list[Residual], box: Constraint | None, epsilon: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    n = levels[0].A.shape[1]
    cascade = TaskCascade(
        n,
        [level.A.shape[0] for level in levels],
        n_in_hard=0 if box is None else box.G.shape[0],
        epsilon=epsilon,
        settings=TIGHT,
    )
    result = cascade.solve(levels, inequalities=() if box is None else [box])
    assert not result.held and np.all(result.status == SOLVED), [
        status_name(s) for s in result.status
    ]
    return result.x, result.residuals


def _residual(level: Residual, x: np.ndarray) -> float:
    return float(np.linalg.norm(level.A @ x - level.b))


@pytest.mark.parametrize("seed", range(4))
def test_strict_priority_lower_levels_never_change_higher_residuals(seed: int) -> None:
    rng = np.random.default_rng(seed)
    n = 10
    levels = _random_levels(rng, n, [4, 5, 4, 3])  # 16 rows > n: the lower levels conflict
    box = _random_box(rng, n, 3)
    x_full, residuals_full = _cascade_solve(levels, box)
    assert np.all(box.G @ x_full <= box.h + 1e-9), "the box constraints must hold"
    previous = None
    for k in range(len(levels)):
        x_k, residuals_k = _cascade_solve(levels[: k + 1], box)
        # level k's optimum is the same with or without the levels below it
        assert abs(residuals_full[k] - residuals_k[k]) < 1e-7, (k, residuals_full, residuals_k)
        assert abs(_residual(levels[k], x_full) - _residual(levels[k], x_k)) < 1e-7
        if previous is not None:  # adding level k never degrades a higher level j < k
            for j in range(k):
                assert _residual(levels[j], x_k) <= _residual(levels[j], previous) + 1e-7, (j, k)
        previous = x_k


def _lexicographic_reference(levels: list[Residual]) -> np.ndarray:
    """The slow, obvious reference: successive null-space projections with pseudo-inverses."""
    n = levels[0].A.shape[1]
    x = np.zeros(n)
    N = np.eye(n)
    for A, b in levels:
        AN = A @ N
        pinv = np.linalg.pinv(AN, rcond=1e-10)
        x = x + pinv @ (b - A @ x)
        N = N - pinv @ AN
    return x


@pytest.mark.parametrize("seed", range(3))
def test_cascade_matches_null_space_reference_without_inequalities(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    levels = _random_levels(rng, 8, [3, 3, 4])
    x, residuals = _cascade_solve(levels, None)  # ε = 0: the optimum itself
    reference = _lexicographic_reference(levels)
    expected = [_residual(level, reference) for level in levels]
    assert residuals[:2] == pytest.approx([0.0, 0.0], abs=1e-7), "6 rows in 8 unknowns: exact"
    np.testing.assert_allclose(residuals, expected, atol=1e-6, err_msg="Wrong level residuals.")
    np.testing.assert_allclose(x, reference, atol=1e-5, err_msg="Wrong lexicographic optimum.")


def test_weighted_mode_trades_the_top_level_for_the_lower_one() -> None:
    rng = np.random.default_rng(7)
    n = 6
    levels = _random_levels(rng, n, [4, 4])
    box = _random_box(rng, n, 2)
    _, strict = _cascade_solve(levels, box)
    weighted = TaskCascade(
        n, [4, 4], n_in_hard=4, mode="weighted", level_weights=[1.0, 0.1], settings=TIGHT
    )
    assert len(weighted.qps) == 1
    result = weighted.solve(levels, inequalities=[box])
    assert not result.held
    assert strict[0] <= result.residuals[0] + 1e-8, "strict priority is optimal for level 0"
    assert result.residuals[1] <= strict[1] + 1e-8, "the weighted sum favours level 1"
    assert result.residuals[0] > strict[0] + 1e-4, "with weight 0.1 level 0 does give way"


def test_soft_inequality_level_yields_only_to_higher_levels() -> None:
    # level 0: x0 = 1 (task); level 1: soft x0 + x1 <= 0; level 2: x1 = 0.5 (task)
    A0 = Residual(np.array([[1.0, 0.0, 0.0]]), np.array([1.0]))
    soft = Constraint(np.array([[1.0, 1.0, 0.0]]), np.array([0.0]))
    A2 = Residual(np.array([[0.0, 1.0, 0.0]]), np.array([0.5]))
    cascade = TaskCascade(3, [1, 0, 1], soft_rows=[0, 1, 0], epsilon=1e-10, settings=TIGHT)
    result = cascade.solve([A0, None, A2], soft=[None, soft, None])
    assert np.all(result.status == SOLVED)
    x = result.x
    assert x[0] == pytest.approx(1.0, abs=1e-7), "level 0 wins over the soft inequality"
    assert x[0] + x[1] <= 1e-7, "the soft inequality wins over level 2"
    assert result.residuals[2] == pytest.approx(1.5, abs=1e-6)


# --------------------------------------------------------------------------------------------
# robot states: limits at the solution
# --------------------------------------------------------------------------------------------
def _measurement(robot: Robot, t: float, q: np.ndarray, v: np.ndarray) -> Measurement:
    attitude = robot.nq != robot.nv
    return Measurement(
        time=t,
        arm_q=q,
        arm_v=v,
        joint_angles=q[robot.joint_q_indices],
        joint_rates=v[robot.joint_v_indices],
        base_quaternion=q[:4] if attitude else None,
        base_rate=v[:3] if attitude else None,
        object_pose=None,
        object_twist=None,
        sensor_links=np.zeros(0, dtype=int),
        sensor_forces=np.zeros(0),
    )


def _random_pairs(
    rng: np.random.Generator, robot: Robot, q: np.ndarray, count: int, d_safe: float
) -> list[WitnessPair]:
    """Random witness pairs link-link or link-world, all at distance d_safe + 0.3..0.6 m."""
    data = robot.model.createData()
    import pinocchio as pin

    pin.framesForwardKinematics(robot.model, data, q)
    pairs = []
    for _ in range(count):
        link_a = int(rng.integers(1, robot.n_links + 1))
        frame_a = robot.link_frame_ids[link_a - 1]
        joint_a = int(robot.model.frames[frame_a].parentJoint)
        p_a = data.oMf[frame_a].translation + rng.normal(scale=0.05, size=3)
        normal = rng.normal(size=3)
        normal /= np.linalg.norm(normal)
        if rng.random() < 0.5:
            link_b = int(rng.integers(1, robot.n_links + 1))
            frame_b = robot.link_frame_ids[link_b - 1]
            joint_b = int(robot.model.frames[frame_b].parentJoint)
            p_b = data.oMf[frame_b].translation.copy()
        else:
            joint_b, p_b = 0, p_a - normal
        gap = float(normal @ (p_a - p_b))
        offset = gap - d_safe - rng.uniform(0.3, 0.6)
        pairs.append(WitnessPair(joint_a, p_a, joint_b, p_b, normal, offset))
    return pairs


@pytest.mark.parametrize(("scenario", "base"), [(1, "fixed"), (2, "attitude")])
def test_torque_limits_and_barriers_hold_at_the_solution(scenario: int, base: str) -> None:
    robot = Robot.paper(scenario, base)
    rng = np.random.default_rng(11 + scenario)
    tau_max, base_max = 20.0, 5.0
    barrier = DistanceBarrier(max_pairs=8, k1=10.0, k2=25.0, d_safe=0.05)
    for trial in range(3):
        q = robot.random_configuration(rng, angle_range=1.0)
        v = rng.normal(scale=0.02, size=robot.nv)
        far = robot.random_configuration(rng)[robot.joint_q_indices]
        reference = JointTrajectory(far, far, 0.0, 1.0)  # constant, far away: big demands
        levels: list[list] = [[JointTrajectoryTask(robot, reference, kp=400.0, kd=40.0)]]
        if base == "attitude":
            levels.insert(0, [BaseAttitudeTask(robot, kp=100.0, kd=20.0)])
        levels.append([PostureTask(robot)])
        controller = QPController(
            robot, levels, [barrier, AccelerationLimit(robot, 200.0)], tau_max, base_max
        )
        barrier.pairs_now = _random_pairs(rng, robot, q, 8, barrier.d_safe)
        command = controller.compute(_measurement(robot, 0.0, q, v))
        result = controller.last_result
        assert result is not None and not result.held
        assert np.all(result.status == SOLVED), [status_name(s) for s in result.status]
        state = controller.state
        assert np.max(np.abs(command.joint_torques)) <= tau_max + 1e-5
        # the limits bind: the task alone would ask for far more than τ_max
        assert np.max(np.abs(command.joint_torques)) > 0.99 * tau_max, trial
        if base == "attitude":
            assert np.max(np.abs(command.base_torque)) <= base_max + 1e-5
            np.testing.assert_allclose(
                command.base_torque, BASE_TORQUE_UNIT * result.x[state.nv :], atol=1e-6
            )
        rows = distance_barrier(state, barrier.pairs_now, barrier.k1, barrier.k2, barrier.d_safe)
        assert rows is not None
        assert np.max(rows.G @ result.x - rows.h) <= 1e-6, "a barrier inequality is violated"
        assert np.max(np.abs(result.x[state.joint_v])) <= 200.0 + 1e-6


def test_weighted_controller_uses_one_qp_within_the_limits() -> None:
    robot = Robot.paper(2, "attitude")
    rng = np.random.default_rng(19)
    q = robot.random_configuration(rng, angle_range=1.0)
    far = robot.random_configuration(rng)[robot.joint_q_indices]
    levels: list[list] = [
        [BaseAttitudeTask(robot, kp=100.0, kd=20.0)],
        [JointTrajectoryTask(robot, JointTrajectory(far, far, 0.0, 1.0), kp=400.0, kd=40.0)],
    ]
    controller = QPController(robot, levels, (), 20.0, 5.0, mode="weighted")
    assert len(controller.cascade.qps) == 1
    command = controller.compute(_measurement(robot, 0.0, q, np.zeros(robot.nv)))
    signals = controller.signals()
    assert not signals["qp_held"] and np.all(signals["qp_status"] == SOLVED)
    assert np.max(np.abs(command.joint_torques)) <= 20.0 + 1e-5
    assert np.max(np.abs(command.base_torque)) <= 5.0 + 1e-5


def test_barrier_as_a_soft_top_level_member_holds_when_feasible() -> None:
    robot = Robot.paper(1, "fixed")
    rng = np.random.default_rng(17)
    q = robot.random_configuration(rng, angle_range=1.0)
    v = rng.normal(scale=0.02, size=robot.nv)
    barrier = DistanceBarrier(max_pairs=6, d_safe=0.05)
    barrier.pairs_now = _random_pairs(rng, robot, q, 6, barrier.d_safe)
    far = robot.random_configuration(rng)[robot.joint_q_indices]
    task = JointTrajectoryTask(robot, JointTrajectory(far, far, 0.0, 1.0), kp=400.0, kd=40.0)
    controller = QPController(robot, [[SoftConstraint(barrier)], [task]], torque_limit=20.0)
    assert [qp.model.dim for qp in controller.cascade.qps] == [robot.nv + 6, robot.nv]
    controller.compute(_measurement(robot, 0.0, q, v))
    result = controller.last_result
    assert result is not None and np.all(result.status == SOLVED)
    assert result.residuals[0] < 1e-6, "a feasible soft level is met exactly"
    rows = distance_barrier(controller.state, barrier.pairs_now, barrier.k1, barrier.k2, 0.05)
    assert rows is not None and np.max(rows.G @ result.x - rows.h) <= 1e-6


# --------------------------------------------------------------------------------------------
# failures
# --------------------------------------------------------------------------------------------
def _timed(function, *args, **kwargs):
    start = time.perf_counter()
    value = function(*args, **kwargs)
    return value, time.perf_counter() - start


def test_contradictory_bounds_hold_the_previous_solution_fast() -> None:
    rng = np.random.default_rng(3)
    n = 8
    levels = _random_levels(rng, n, [3, 3])
    box = _random_box(rng, n, 2)
    cascade = TaskCascade(n, [3, 3], n_in_hard=6)
    first = cascade.solve(levels, inequalities=[box], time=0.0)
    assert not first.held
    contradiction = Constraint(
        np.array([[1.0] + [0.0] * (n - 1), [-1.0] + [0.0] * (n - 1)]), [-1.0, -1.0]
    )
    result, elapsed = _timed(cascade.solve, levels, inequalities=[box, contradiction], time=0.001)
    assert elapsed < 1.0, f"an infeasible tick took {elapsed:.3f} s"
    assert result.held and result.levels_solved == 0
    np.testing.assert_array_equal(result.x, first.x)
    assert cascade.failures >= 1 and cascade.holds == 1
    assert result.status[0] != SOLVED
    assert [e.level for e in cascade.events] == [0] * len(cascade.events)
    assert cascade.events[-1].action == "held" and cascade.events[-1].time == 0.001
    recovered = cascade.solve(levels, inequalities=[box], time=0.002)
    assert not recovered.held and np.all(recovered.status == SOLVED)
    np.testing.assert_allclose(recovered.x, first.x, atol=1e-7)


def test_infeasible_robot_limits_hold_the_previous_command_fast() -> None:
    robot = Robot.paper(1, "fixed")
    rng = np.random.default_rng(5)
    q = robot.random_configuration(rng, angle_range=1.0)
    reference = JointTrajectory(np.zeros(24), np.zeros(24), 0.0, 1.0)
    controller = QPController(
        robot,
        [[JointTrajectoryTask(robot, reference)], [PostureTask(robot)]],
        [AccelerationLimit(robot, 0.01)],
        torque_limit=1.0,
    )
    good = controller.compute(_measurement(robot, 0.0, q, np.zeros(robot.nv)))
    assert not controller.signals()["qp_held"]
    fast = rng.normal(scale=3.0, size=robot.nv)  # |h| >> τ_max + |M| θ̈_max: infeasible
    held, elapsed = _timed(controller.compute, _measurement(robot, 0.001, q, fast))
    assert elapsed < 1.0, f"an infeasible tick took {elapsed:.3f} s"
    signals = controller.signals()
    assert signals["qp_held"] and signals["qp_failures"] >= 1
    assert held is good, "the previous command is held"
    assert signals["qp_status"][0] != SOLVED and signals["qp_status"][1] == 5  # not run


def test_degenerate_levels_with_zero_hessian_rows_are_solved_fast() -> None:
    n = 6
    # ε = 0 and tasks that never touch x3..x5: zero rows and columns in H
    levels = [
        Residual(np.array([[1.0, 1.0, 0, 0, 0, 0]]), np.array([1.0])),
        Residual(np.array([[1.0, -1.0, 0, 0, 0, 0], [0, 0, 1.0, 0, 0, 0]]), np.array([0.0, 2.0])),
    ]
    cascade = TaskCascade(n, [1, 2], epsilon=0.0, settings=TIGHT)
    problem = build_level(n, levels[0], epsilon=0.0)
    assert np.count_nonzero(np.abs(problem.H).sum(axis=1) == 0.0) == 4
    result, elapsed = _timed(cascade.solve, levels)
    assert elapsed < 1.0
    assert not result.held and np.all(result.status == SOLVED)
    np.testing.assert_allclose(result.x[:3], [0.5, 0.5, 2.0], atol=1e-7)
    assert np.all(np.isfinite(result.x)) and np.max(np.abs(result.x[3:])) < 1e-7


def test_unbounded_problem_is_reported_not_raised() -> None:
    n = 4
    cascade = TaskCascade(n, [1])
    problem = build_level(n, None, epsilon=0.0)
    unbounded = problem._replace(g=np.ones(n))  # H = 0, g ≠ 0: the cost has no minimum
    (status, _), elapsed = _timed(cascade.solve_problem, 0, unbounded)
    assert elapsed < 1.0
    assert status_name(status) in {"PROXQP_DUAL_INFEASIBLE", "PROXQP_MAX_ITER_REACHED"}


def test_nan_inputs_are_named_and_handled() -> None:
    rng = np.random.default_rng(9)
    n = 6
    levels = _random_levels(rng, n, [2, 2])
    with pytest.raises(QPInputError, match=r"QP level 0: objective vector .* rows \[1\]"):
        build_level(n, Residual(levels[0].A, np.array([0.0, np.nan])))
    with pytest.raises(QPInputError, match=r"inequalities\[0\] vector"):
        build_level(n, levels[0], inequalities=[Constraint(np.eye(n), np.full(n, -np.inf))])
    assert build_level(n, None, inequalities=[Constraint(np.eye(n), np.full(n, np.inf))]).u[
        0
    ] == pytest.approx(INFINITY)
    cascade = TaskCascade(n, [2, 2])
    good = cascade.solve(levels, time=0.0)
    bad_top = [Residual(levels[0].A, np.array([np.nan, 0.0])), levels[1]]
    result, elapsed = _timed(cascade.solve, bad_top, time=0.001)
    assert elapsed < 1.0
    assert result.held and result.status[0] == STATUS_INPUT_ERROR
    np.testing.assert_array_equal(result.x, good.x)
    assert isinstance(cascade.last_error, QPInputError) and cascade.last_error.level == 0
    assert cascade.events[-1].status == "INPUT_ERROR"
    bad_lower = [levels[0], Residual(levels[1].A * np.inf, levels[1].b)]
    result = cascade.solve(bad_lower, time=0.002)
    assert not result.held and result.levels_solved == 1, "level 0 alone is kept"
    assert result.status.tolist() == [SOLVED, STATUS_INPUT_ERROR]
    assert cascade.events[-1].action == "truncated" and cascade.events[-1].level == 1


def test_nan_measurement_holds_the_command_without_raising() -> None:
    robot = Robot.paper(2, "attitude")
    controller = QPController(robot, [[BaseAttitudeTask(robot)], [PostureTask(robot)]])
    q = robot.neutral()
    first = controller.compute(_measurement(robot, 0.0, q, np.zeros(robot.nv)))
    bad = q.copy()
    bad[5] = np.nan
    command, elapsed = _timed(
        controller.compute, _measurement(robot, 0.001, bad, np.zeros(robot.nv))
    )
    assert elapsed < 1.0
    assert command is first
    signals = controller.signals()
    assert signals["qp_held"] and signals["qp_failures"] == 1
    assert np.all(signals["qp_status"] == STATUS_INPUT_ERROR)
    event = controller.cascade.events[-1]
    assert event.status == "INPUT_ERROR" and "expected" in event.message


# --------------------------------------------------------------------------------------------
# persistence and warm start
# --------------------------------------------------------------------------------------------
def test_qp_objects_are_persistent_and_warm_started() -> None:
    rng = np.random.default_rng(21)
    n = 12
    base_levels = _random_levels(rng, n, [4, 4, 6])
    box = _random_box(rng, n, 4)
    drift = [Residual(rng.normal(size=r.A.shape), rng.normal(size=r.b.shape)) for r in base_levels]
    warm = TaskCascade(n, [4, 4, 6], n_in_hard=8)
    identities = [id(qp) for qp in warm.qps]
    warm_iterations, cold_iterations = 0, 0
    ticks = 20
    for tick in range(ticks):
        s = 1e-3 * tick  # a slowly varying problem, as in a control loop
        levels = [
            Residual(r.A + s * d.A, r.b + s * d.b) for r, d in zip(base_levels, drift, strict=True)
        ]
        result = warm.solve(levels, inequalities=[box], time=tick)
        cold = TaskCascade(n, [4, 4, 6], n_in_hard=8).solve(levels, inequalities=[box])
        assert np.all(result.status == SOLVED) and np.all(cold.status == SOLVED)
        np.testing.assert_allclose(result.x, cold.x, atol=1e-4)  # eps_abs / ε = 1e-4
        if tick:
            warm_iterations += int(result.iterations.sum())
            cold_iterations += int(cold.iterations.sum())
    assert [id(qp) for qp in warm.qps] == identities, "the QPs were rebuilt"
    assert warm.n_init == [1, 1, 1] and warm.n_update == [ticks - 1] * 3
    guess = proxsuite.proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    assert all(qp.settings.initial_guess == guess for qp in warm.qps)
    settings = SolverSettings()
    assert all(
        qp.settings.eps_abs == settings.eps_abs and qp.settings.max_iter == settings.max_iter_warm
        for qp in warm.qps
    )
    # warm starts save iterations (less than they could: the penalties μ restart each tick)
    assert warm_iterations < 0.8 * cold_iterations, (warm_iterations, cold_iterations)
    assert warm.failures == 0 and warm.events == []


def test_controller_keeps_its_qps_across_ticks() -> None:
    robot = Robot.paper(1, "fixed")
    reference = JointTrajectory(np.zeros(24), np.full(24, 0.1), 0.0, 1.0)
    controller = QPController(
        robot,
        [
            [JointTrajectoryTask(robot, reference, joints=range(13, 25))],
            [PointTask(robot, "tip", [5.0, 1.0, 0.0])],
            [PostureTask(robot)],
        ],
    )
    qps = controller.cascade.qps
    q = robot.neutral()
    for tick in range(5):
        controller.compute(_measurement(robot, 1e-3 * tick, q, np.zeros(robot.nv)))
    assert controller.cascade.qps is qps and controller.cascade.n_init == [1, 1, 1]
    assert controller.cascade.n_update == [4, 4, 4]
    signals = controller.signals()
    assert set(signals) == {
        "qp_residual",
        "qp_status",
        "qp_iterations",
        "qp_failures",
        "qp_held",
        "qp_solve_time",
    }
    assert signals["qp_residual"].shape == (3,) and signals["qp_failures"] == 0


# --------------------------------------------------------------------------------------------
# closed loop
# --------------------------------------------------------------------------------------------
def test_closed_loop_tracks_a_joint_trajectory() -> None:
    robot = Robot.paper(1, "fixed")
    start = np.zeros(robot.n_links)
    goal = start.copy()
    goal[16:] = 0.2  # the distal joints 17-24 move by 0.2 rad
    reference = JointTrajectory(start, goal, 0.0, 0.3)
    controller = QPController(
        robot,
        [[JointTrajectoryTask(robot, reference, kp=400.0, kd=40.0)], [PostureTask(robot)]],
    )
    q0 = robot.neutral()
    q0[robot.joint_q_indices[16:]] = -0.05  # start off the reference
    simulator = Simulator(World(robot), controller, SimulationConfig())
    result = simulator.run(q0, duration=0.3, progress=False)
    assert result.status == "completed"
    log = result.log
    angles = log["q"][:, robot.joint_q_indices]
    times = log["time"]
    desired = np.array([reference.evaluate(t).position for t in times])
    error = np.max(np.abs(desired - angles), axis=1)
    assert error[0] == pytest.approx(0.05, abs=1e-9)
    assert error[-1] < 0.1 * error[0], f"tracking error {error[0]:.4f} -> {error[-1]:.4f} rad"
    assert np.all(np.diff(error[::50]) < 0.0), "the error decreases all along"
    assert np.all(np.isfinite(log["v"])) and np.max(np.abs(log["v"])) < 5.0
    limit = robot.arm.joint_torque_limit  # the QP keeps τ within it (it binds at the start)
    assert np.max(np.abs(log["tau_commanded"])) <= limit * (1.0 + 1e-6)  # rows to eps_abs ‖M_j‖
    assert int(log["ctrl_qp_failures"][-1]) == 0 and not log["ctrl_qp_held"].any()
