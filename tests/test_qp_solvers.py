"""The cascade's level back-ends (ProxSuite, DAQP) and its two-sided rows."""

from __future__ import annotations

import sys

import numpy as np
import proxsuite
import pytest

from hrsm.control.qp import (
    AccelerationLimit,
    BaseAttitudeTask,
    Constraint,
    ControlState,
    Interval,
    JointTrajectoryTask,
    PostureTask,
    QPController,
    QPInputError,
    Residual,
    SolverSettings,
    TaskCascade,
    TorqueLimit,
    build_level,
    status_name,
)
from hrsm.control.trajectory import JointTrajectory
from hrsm.errors import InvalidParameterError, ScenarioError
from hrsm.model import Robot
from hrsm.scenarios import build_scenario, load_scenario
from tests.test_qp_cascade import _measurement

SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED.value
TIGHT = {"eps_abs": 1e-10, "eps_rel": 0.0, "max_iter": 5000}


def _problem(seed: int, n: int = 9) -> tuple[list[Residual], Interval, Constraint]:
    """Three levels (the last conflicts), a two-sided box on some coordinates, a one-sided row.

    2 + 3 rows leave the last level 4 free directions, so its optimum is unique (a level
    with no freedom left, the locks and active limits linearly dependent, is the degenerate
    case where ProxSuite runs out of iterations and relaxes).
    """
    rng = np.random.default_rng(seed)
    levels = [Residual(rng.normal(size=(m, n)), rng.normal(size=m)) for m in (2, 3, 5)]
    box = Interval(np.eye(n)[:4], -rng.uniform(0.05, 0.3, 4), rng.uniform(0.05, 0.3, 4))
    row = Constraint(rng.normal(size=(1, n)), np.array([0.1]))
    return levels, box, row


@pytest.mark.parametrize("seed", range(3))
def test_daqp_and_proxsuite_cascades_agree(seed: int) -> None:
    levels, box, row = _problem(seed)
    results = {}
    for solver in ("proxsuite", "daqp"):
        cascade = TaskCascade(
            9, [2, 3, 5], n_in_hard=5, epsilon=1e-6, settings=SolverSettings(solver=solver, **TIGHT)
        )
        result = cascade.solve(levels, inequalities=[box, row])
        assert cascade.failures == 0 and cascade.events == [], solver
        assert not result.held and np.all(result.status == SOLVED), [
            status_name(s) for s in result.status
        ]
        assert np.all(box.C @ result.x <= box.upper + 1e-9)
        assert np.all(box.C @ result.x >= box.lower - 1e-9), "the two-sided lower bound"
        assert float((row.G @ result.x)[0]) <= 0.1 + 1e-9
        results[solver] = result
    np.testing.assert_allclose(results["daqp"].x, results["proxsuite"].x, atol=1e-6)
    np.testing.assert_allclose(results["daqp"].residuals, results["proxsuite"].residuals, atol=1e-7)


def test_two_sided_rows_are_one_row_each_and_equal_the_pairs() -> None:
    levels, box, _ = _problem(5)
    pairs = Constraint(np.vstack([box.C, -box.C]), np.concatenate([box.upper, -box.lower]))
    one = build_level(9, levels[0], inequalities=[box])
    two = build_level(9, levels[0], inequalities=[pairs])
    assert one.C.shape[0] == 4 and two.C.shape[0] == 8
    assert np.all(one.l > -1.0) and np.all(two.l < -1e19), "one-sided rows have no lower bound"
    x = {}
    for name, inequality in (("interval", box), ("pairs", pairs)):
        cascade = TaskCascade(9, [2], n_in_hard=inequality[0].shape[0], settings=SolverSettings())
        x[name] = cascade.solve([levels[0]], inequalities=[inequality]).x
    np.testing.assert_allclose(x["interval"], x["pairs"], atol=1e-6)


@pytest.mark.parametrize("base", ["fixed", "attitude"])
def test_torque_and_acceleration_intervals_match_their_one_sided_rows(base: str) -> None:
    robot = Robot.paper(2 if base == "attitude" else 1, base)
    rng = np.random.default_rng(4)
    q = robot.random_configuration(rng, angle_range=1.0)
    state = ControlState(robot)
    state.update(_measurement(robot, 0.0, q, rng.normal(scale=0.1, size=robot.nv)))
    x = rng.normal(size=state.nx)
    for limit in (TorqueLimit(robot, 25.0, 40.0), AccelerationLimit(robot, 3.0)):
        C, lower, upper = limit.two_sided(state)
        G, h = limit.compute(state)
        assert C.shape == (limit.interval_rows, state.nx) and 2 * C.shape[0] == G.shape[0]
        one_sided = G @ x - h  # [C x − u; l − C x]
        m = C.shape[0]
        n = robot.n_links
        if isinstance(limit, TorqueLimit) and state.n_base:
            upper_rows = np.r_[0:n, 2 * n : 2 * n + 3]
            lower_rows = np.r_[n : 2 * n, 2 * n + 3 : 2 * n + 6]
        else:
            upper_rows, lower_rows = np.arange(m), np.arange(m, 2 * m)
        np.testing.assert_allclose(one_sided[upper_rows], C @ x - upper, atol=1e-9)
        np.testing.assert_allclose(one_sided[lower_rows], lower - C @ x, atol=1e-9)


def test_daqp_controller_keeps_the_limits() -> None:
    robot = Robot.paper(2, "attitude")
    rng = np.random.default_rng(23)
    q = robot.random_configuration(rng, angle_range=1.0)
    far = robot.random_configuration(rng)[robot.joint_q_indices]
    levels: list[list] = [
        [BaseAttitudeTask(robot, kp=100.0, kd=20.0)],
        [JointTrajectoryTask(robot, JointTrajectory(far, far, 0.0, 1.0), kp=400.0, kd=40.0)],
        [PostureTask(robot)],
    ]
    commands = {}
    for solver in ("proxsuite", "daqp"):
        controller = QPController(
            robot,
            levels,
            [AccelerationLimit(robot, 200.0)],
            20.0,
            5.0,
            settings=SolverSettings(solver=solver),
        )
        for tick in range(3):
            command = controller.compute(_measurement(robot, 1e-3 * tick, q, np.zeros(robot.nv)))
            signals = controller.signals()
            assert not signals["qp_held"] and np.all(signals["qp_status"] == SOLVED), solver
        assert np.max(np.abs(command.joint_torques)) <= 20.0 + 1e-5
        assert np.max(np.abs(command.joint_torques)) > 0.99 * 20.0, "the limit binds"
        assert np.max(np.abs(command.base_torque)) <= 5.0 + 1e-5
        commands[solver] = command
    np.testing.assert_allclose(
        commands["daqp"].joint_torques, commands["proxsuite"].joint_torques, atol=1e-3
    )


def test_unknown_solver_and_missing_daqp_are_named(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(InvalidParameterError, match=r"settings\.solver"):
        SolverSettings(solver="osqp")
    with pytest.raises(InvalidParameterError, match=r"settings\.dense_backend"):
        SolverSettings(dense_backend="sparse")
    monkeypatch.setitem(sys.modules, "daqp", None)  # import daqp raises ImportError
    with pytest.raises(InvalidParameterError, match=r"hrsm\[qp-daqp\]"):
        TaskCascade(3, [1], settings=SolverSettings(solver="daqp"))


def test_scenario_file_selects_the_solver(monkeypatch: pytest.MonkeyPatch) -> None:
    config = load_scenario("scenario1")
    assert config.controller.qp is not None and config.controller.qp.solver == "proxsuite"
    qp = config.controller.qp.model_copy(update={"solver": "daqp"})
    daqp_config = config.model_copy(
        update={"controller": config.controller.model_copy(update={"qp": qp})}
    )
    controller = build_scenario(daqp_config, "scenario1", controller="qp").controller
    assert isinstance(controller, QPController)
    assert controller.cascade.settings.solver == "daqp"
    assert type(controller.cascade.qps[0]).__name__ == "Model"
    monkeypatch.setitem(sys.modules, "daqp", None)
    with pytest.raises(ScenarioError, match=r"controller\.qp.*qp-daqp"):
        build_scenario(daqp_config, "scenario1", controller="qp")


class _NaNLimit(AccelerationLimit):
    """An acceleration box whose upper bounds turn NaN (a broken limit)."""

    def two_sided(self, state: ControlState) -> Interval:
        C, lower, upper = super().two_sided(state)
        return Interval(C, lower, np.full(upper.shape, np.nan))


def test_non_finite_rows_in_the_preallocated_blocks_name_their_source() -> None:
    robot = Robot.paper(1, "fixed")
    q = robot.neutral()
    reference = JointTrajectory(np.zeros(24), np.zeros(24), 0.0, 1.0)
    task = JointTrajectoryTask(robot, reference)
    controller = QPController(robot, [[task], [PostureTask(robot)]])
    good = controller.compute(_measurement(robot, 0.0, q, np.zeros(robot.nv)))
    task.kp = np.full(24, np.nan)  # the task's b turns NaN
    held = controller.compute(_measurement(robot, 0.001, q, np.zeros(robot.nv)))
    assert held is good and controller.signals()["qp_held"]
    event = controller.cascade.events[-1]
    assert "JointTrajectoryTask" in event.message and ".b" in event.message, event.message
    with pytest.raises(QPInputError, match=r"hard constraints: _NaNLimit\(\)\.h is invalid"):
        QPController(robot, [[PostureTask(robot)]], [_NaNLimit(robot, 5.0)])  # checked at init
