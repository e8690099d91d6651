"""The compiled QP pieces (barriers, tasks, rows, block copies) against their array forms, seeded.

:func:`~hrsm.control.qp.barrier_kernel.capsule_distances_kernel` and
:func:`~hrsm.control.qp.barrier_kernel.select_pairs_kernel` (inside ``CapsulePairs``) against
:func:`hrsm.geometry.closest_points_of_segment_stack` and the array selection below (the one
``CapsulePairs.rows`` used before); :func:`~hrsm.control.qp.barrier_kernel.barrier_rows_kernel`
(inside ``DistanceBarrier.compute``) against :func:`~hrsm.control.qp.distance_barrier`
through ``tests.reference.qp_barrier.normal_rows`` (Pinocchio's ``getJointJacobian`` per point).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from hrsm.control.force_schedule import ForceSchedule
from hrsm.control.qp import (
    CapsulePairs,
    ContactForceTask,
    ControlState,
    DistanceBarrier,
    ObjectTrajectoryTask,
)
from hrsm.control.qp.block_kernel import NO_SCALE, copy_interval_kernel, copy_rows_kernel
from hrsm.control.qp.constraints import Interval
from hrsm.control.qp.errors import QPInputError
from hrsm.control.qp.level_kernel import (
    level_fill_kernel,
    level_residual_kernel,
    unit_rows_kernel,
)
from hrsm.control.qp.point_kernel import body_motion, jacobian_rates
from hrsm.control.qp.problem import LevelBuffer, LevelRows, unit_rows
from hrsm.control.qp.tasks import JointTrajectoryTask, Task
from hrsm.control.state import joint_column_support
from hrsm.control.trajectory import JointVelocityProfile, VelocityBump
from hrsm.geometry import closest_points_of_segment_stack
from hrsm.model import Robot
from hrsm.model.world import Cylinder
from hrsm.sim import Measurement
from tests.reference.qp_barrier import distance_barrier
from tests.reference.qp_block import copy_interval_reference, copy_rows_reference
from tests.reference.qp_level import (
    level_fill_reference,
    level_residual_reference,
    unit_rows_reference,
)
from tests.reference.qp_tasks import (
    force_contact_reference,
    force_kinematics_reference,
    force_residual_reference,
    object_kinematics_reference,
    object_residual_reference,
)

TOLERANCE = 1e-12


def _state(robot: Robot, seed: int) -> ControlState:
    rng = np.random.default_rng(seed)
    state = ControlState(robot)
    q = robot.random_configuration(rng, angle_range=0.6)
    state.update_state(q, rng.normal(scale=0.3, size=robot.nv), time=0.1 * seed)
    return state


def _pairs(robot: Robot, chain_minima: bool, influence: float) -> CapsulePairs:
    post = Cylinder("post", 0.1, 6.0, (0.4, 2.5, 0.0), (0.0, 0.0, 1.0))
    truss = Cylinder("truss", 0.25, 3.0, (-0.3, 1.7, 0.0), (0.0, 0.0, 1.0))
    return CapsulePairs(
        robot,
        influence,
        obstacle_links=range(1, 25),
        obstacles=[post, truss],
        group_a=range(1, 25),
        group_b=range(1, 25),
        chain_minima=chain_minima,
    )


def _reference_rows(pairs: CapsulePairs, state: ControlState) -> tuple:
    """The array form: every query in one numpy call, the same selection rules."""
    starts, ends = state.link_axes()
    m = pairs._link_o.size
    Q = np.empty((4, pairs.n_pairs, 3))
    Q[0] = starts[pairs._first]
    Q[1] = ends[pairs._first]
    Q[2, :m], Q[3, :m] = pairs._obstacle_ends[:, 0], pairs._obstacle_ends[:, 1]
    Q[2, m:], Q[3, m:] = starts[pairs._link_b], ends[pairs._link_b]
    points = closest_points_of_segment_stack(Q)
    gap = points[0] - points[1]
    distance = np.sqrt(np.einsum("ij,ij->i", gap, gap)) - pairs._offsets
    keep = distance < pairs.influence
    if pairs.chain_minima and keep.any():
        padded = np.append(distance, np.inf)
        keep &= np.all(distance[:, None] <= padded[pairs.params.neighbours], axis=1)
    close = np.flatnonzero(keep)
    norm = np.linalg.norm(gap[close], axis=1)
    return points, distance, close[norm >= 1e-12]


@pytest.mark.parametrize("base", ["fixed", "attitude"])
@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("chain_minima", [False, True])
def test_capsule_pairs_kernel_matches_the_array_form(
    base: str, seed: int, chain_minima: bool
) -> None:
    robot = Robot.paper(1, base)
    pairs = _pairs(robot, chain_minima, influence=0.6)
    state = _state(robot, seed)
    points, distance, close = _reference_rows(pairs, state)
    compiled_points, compiled_distance = pairs.distances(state)
    np.testing.assert_allclose(compiled_points, points, rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(compiled_distance, distance, rtol=0.0, atol=TOLERANCE)
    rows = pairs.rows(state)
    assert rows.offsets.size == close.size > 0
    np.testing.assert_allclose(rows.points_a, points[0, close], rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(rows.points_b, points[1, close], rtol=0.0, atol=TOLERANCE)
    np.testing.assert_array_equal(rows.offsets, pairs._offsets[close])


@pytest.mark.parametrize("base", ["fixed", "attitude"])
@pytest.mark.parametrize("seed", range(3))
def test_barrier_rows_kernel_matches_distance_barrier(base: str, seed: int) -> None:
    robot = Robot.paper(1, base)
    pairs = _pairs(robot, chain_minima=False, influence=3.0)
    barrier = DistanceBarrier(400, k1=7.0, k2=30.0, d_safe=0.04, pairs=pairs)
    state = _state(robot, seed)
    witness = pairs.rows(state)
    joints = set(witness.joints_b.tolist())
    assert 0 in joints and len(joints) > 1  # obstacle (world) and link pairs both checked
    reference = distance_barrier(state, witness, 7.0, 30.0, 0.04)
    compiled = barrier.compute(state)
    assert reference is not None and compiled is not None
    assert compiled.G.shape == reference.G.shape == (witness.offsets.size, state.nx)
    np.testing.assert_allclose(compiled.G, reference.G, rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(compiled.h, reference.h, rtol=0.0, atol=TOLERANCE)


def test_joint_column_support_gives_pinocchio_joint_jacobians() -> None:
    robot = Robot.paper(2, "attitude")
    state = _state(robot, 5)
    support = joint_column_support(robot.model)
    assert not support[0].any()
    for joint in range(1, robot.model.njoints):
        np.testing.assert_array_equal(state.data.J * support[joint], state.joint_jacobian(joint))


@pytest.mark.parametrize("base", ["fixed", "attitude"])
@pytest.mark.parametrize("seed", range(3))
def test_object_task_kernel_matches_the_per_joint_array_form(base: str, seed: int) -> None:
    """mean_point_kinematics_kernel (data.J, data.dJ) against joint_jacobian / joint_motion."""
    robot = Robot.paper(2, base)
    state = _state(robot, seed)
    task = ObjectTrajectoryTask(robot, range(15, 25), [-0.7, 3.4, 0.0], 0.0, 1.0, axes=(0, 1, 2))
    mean_jacobian, mean_drift = task._mean_kinematics(state)
    reference_jacobian, reference_drift = object_kinematics_reference(task, state)
    assert np.abs(reference_drift).max() > 1e-3  # a moving state: the drift is checked
    np.testing.assert_allclose(mean_jacobian, reference_jacobian, rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(mean_drift, reference_drift, rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(
        task.compute_jacobian(state)[:, : robot.nv], reference_jacobian, atol=TOLERANCE
    )
    np.testing.assert_allclose(task.compute_drift(state), reference_drift, atol=TOLERANCE)


@pytest.mark.parametrize("seed", range(3))
def test_unit_rows_kernel_matches_the_array_form(seed: int) -> None:
    rng = np.random.default_rng(seed)
    M = rng.normal(scale=10.0 ** rng.uniform(-3, 3, size=(40, 1)), size=(40, 27))
    M[5] = 0.0  # a padded row stays zero
    outputs = [(np.empty(M.shape), np.empty(40)) for _ in range(2)]
    unit_rows_kernel(M, *outputs[0])
    unit_rows_reference(M, *outputs[1])
    for ours, theirs in zip(*outputs, strict=True):
        np.testing.assert_allclose(ours, theirs, rtol=0.0, atol=TOLERANCE)
    C, up = unit_rows(M, np.full(40, np.inf))
    assert not C[5].any() and np.isinf(up).all()
    np.testing.assert_allclose(np.linalg.norm(np.delete(C, 5, axis=0), axis=1), 1.0, atol=1e-14)


def _unit(rng: np.random.Generator, m: int, n: int) -> np.ndarray:
    M = rng.normal(scale=10.0 ** rng.uniform(-2, 2, size=(m, 1)), size=(m, n))
    return unit_rows(M)[0]


def _level_rows(rng: np.random.Generator, n_x: int, m_soft: int, through: bool) -> LevelRows:
    """Seeded row blocks of a level (one-sided hard rows, an inactive soft row)."""
    lower, upper = rng.normal(size=30) - 1.0, rng.normal(size=30) + 1.0
    lower[2], upper[4] = -np.inf, np.inf
    soft_h = rng.normal(size=m_soft)
    soft_h[1] = np.inf
    empty, none = np.zeros((0, n_x)), np.zeros(0)
    return LevelRows(
        rng.normal(size=(6, n_x)),
        rng.normal(size=6),
        _unit(rng, 3, n_x),
        rng.normal(size=3),
        _unit(rng, 30, n_x),
        lower,
        upper,
        rng.normal(size=30),
        _unit(rng, 6, n_x) if through else empty,
        rng.normal(size=6) if through else none,
        _unit(rng, 2, n_x) if through else empty,
        rng.normal(size=2) if through else none,
        rng.normal(size=2) if through else none,
        rng.normal(size=(m_soft, n_x)),
        soft_h,
    )


@pytest.mark.parametrize("through", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_level_fill_kernel_matches_the_array_fill(through: bool, seed: int) -> None:
    """level_fill_kernel against its numpy blocks (tests/reference/qp_level.py)."""
    rng = np.random.default_rng(seed)
    n_x, m_soft = 27, 4
    rows = _level_rows(rng, n_x, m_soft, through)
    epsilon = 10.0 ** rng.uniform(-5, -3, size=n_x)
    n_eq, n_in = 3 + 6 + 2, 30 + 2 + m_soft + 3  # a few padded rows of each kind
    buffers = [LevelBuffer(n_x, n_eq, n_in, m_soft + 1, 1) for _ in range(2)]
    stale = rng.normal(size=buffers[0].flat.size)  # stale values are overwritten
    for buffer in buffers:
        buffer.flat[:] = stale
    finite = level_fill_kernel(buffers[0].problem, rows, epsilon, 2.5, through)
    assert finite == level_fill_reference(buffers[1].problem, rows, epsilon, 2.5, through)
    pairs = zip("HgAbClu", buffers[0].problem[:7], buffers[1].problem[:7], strict=True)
    for name, ours, theirs in pairs:
        np.testing.assert_allclose(ours, theirs, rtol=TOLERANCE, atol=TOLERANCE, err_msg=name)


def test_level_fill_keeps_a_nan_for_the_finiteness_check() -> None:
    n_x = 5
    buffer = LevelBuffer(n_x, 2, 3, 1, 0)
    rows = np.eye(n_x)[:3]
    lower = np.array([0.0, np.nan, -1.0])
    with pytest.raises(QPInputError, match="lower"):
        buffer.fill(
            LevelRows(np.eye(n_x), np.zeros(n_x), C=rows, lower=lower, upper=np.ones(3)),
            np.full(n_x, 1e-4),
            1.0,
            lambda: [("inequalities[0]", (rows, lower, np.ones(3)), "rows")],
            x=np.ones(n_x),
        )


@pytest.mark.parametrize("base", ["fixed", "attitude"])
@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("relative_links", [None, range(15, 25)])
def test_force_task_kernel_matches_the_per_joint_array_form(
    base: str, seed: int, relative_links: range | None
) -> None:
    """contact_kinematics_kernel against the array contact and point_jacobian / _drift.

    The contact geometry and the projected kinematics come from one compiled call.
    """
    robot = Robot.paper(2, base)
    state = _state(robot, seed)
    truss = Cylinder("truss", 0.25, 3.0, (-0.3, 1.7, 0.0), (0.0, 0.0, 1.0))
    task = ContactForceTask(
        robot, 24, truss, ForceSchedule(initial=10.0), 400.0, 5000.0, relative_links=relative_links
    )
    row, rate, drift = task._normal_kinematics(state)
    joint, point, direction = task.contact(state)
    reference_joint, reference_point, reference_direction = force_contact_reference(task, state)
    assert joint == reference_joint
    np.testing.assert_allclose(point, reference_point, rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(direction, reference_direction, rtol=0.0, atol=TOLERANCE)
    reference_row, reference_rate, reference_drift = force_kinematics_reference(task, state)
    assert abs(reference_drift) > 1e-4 and abs(reference_rate) > 1e-4  # a moving state
    np.testing.assert_allclose(row, reference_row, rtol=0.0, atol=TOLERANCE)
    assert rate == pytest.approx(reference_rate, rel=0.0, abs=TOLERANCE)
    assert drift == pytest.approx(reference_drift, rel=0.0, abs=TOLERANCE)


def test_force_task_on_the_target_axis_takes_the_array_fallback() -> None:
    """No direction on the target's axis: the task takes a normal of the axis."""
    robot = Robot.paper(2, "fixed")
    state = _state(robot, 4)
    starts, ends = state.link_axes()
    middle = 0.5 * (starts[23] + ends[23])  # a target whose axis crosses link 24's axis
    crossing = Cylinder("crossing", 0.05, 1.0, tuple(middle), (0.0, 0.0, 1.0))
    task = ContactForceTask(robot, 24, crossing, ForceSchedule(initial=10.0), 400.0, 5000.0)
    joint, point, direction = task.contact(state)
    reference_joint, reference_point, reference_direction = force_contact_reference(task, state)
    assert joint == reference_joint
    np.testing.assert_array_equal(direction, reference_direction)
    np.testing.assert_array_equal(point, reference_point)
    assert np.linalg.norm(direction) == pytest.approx(1.0)
    row, rate, drift = task._normal_kinematics(state)
    reference_row, reference_rate, reference_drift = force_kinematics_reference(task, state)
    np.testing.assert_allclose(row, reference_row, rtol=0.0, atol=TOLERANCE)
    assert rate == pytest.approx(reference_rate, rel=0.0, abs=TOLERANCE)
    assert drift == pytest.approx(reference_drift, rel=0.0, abs=TOLERANCE)


def test_body_motion_matches_joint_motion() -> None:
    robot = Robot.paper(2, "attitude")
    state = _state(robot, 7)
    kinematics = jacobian_rates(state)
    np.testing.assert_array_equal(kinematics.J, state.data.J)
    motion = np.empty((6, 2))
    for joint in range(robot.model.njoints):
        body_motion(kinematics, joint, motion)
        expected = state.joint_motion(joint).reshape(2, 6).T  # [v_o, ω, a_o, α] as columns
        np.testing.assert_allclose(motion, expected, rtol=0.0, atol=TOLERANCE)
    state.update_state(robot.neutral(), np.ones(robot.nv))  # refreshed at the next update
    np.testing.assert_array_equal(jacobian_rates(state).J, state.data.J)


def _rows_with_defects(
    rng: np.random.Generator, m: int, n: int, defect: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Seeded rows M (m, n) and two vectors, one entry spoiled as ``defect`` says."""
    M = rng.normal(scale=10.0 ** rng.uniform(-3, 3, size=(m, 1)), size=(m, n))
    low, up = -np.abs(rng.normal(size=m)) - 1.0, np.abs(rng.normal(size=m)) + 1.0
    i = int(rng.integers(m))
    if defect == "nan_row":
        M[i, int(rng.integers(n))] = np.nan
    elif defect == "inf_row":
        M[i, int(rng.integers(n))] = -np.inf
    elif defect == "open_bounds":  # allowed for bounds: l = −inf, u = +inf
        low[i], up[(i + 1) % m] = -np.inf, np.inf
    elif defect == "nan_bound":
        up[i] = np.nan
    elif defect == "wrong_infinity":  # l = +inf or u = −inf
        low[i] = np.inf
    return M, low, up


DEFECTS = ["none", "nan_row", "inf_row", "open_bounds", "nan_bound", "wrong_infinity"]


@pytest.mark.parametrize("defect", DEFECTS)
@pytest.mark.parametrize("seed", range(3))
def test_block_kernels_match_their_array_forms(defect: str, seed: int) -> None:
    """The controller's row copies (scaled task rows, equalities, soft rows, intervals)."""
    rng = np.random.default_rng(seed)
    m, n = 9, 27
    M, low, up = _rows_with_defects(rng, m, n, defect)
    scale = np.sqrt(rng.uniform(0.0, 4.0, size=m))
    for v, weights, upper_bound in (
        (up, scale, False),
        (low, NO_SCALE, False),
        (up, NO_SCALE, True),
    ):
        outputs = [(np.full((m, n), 7.0), np.full(m, 7.0)) for _ in range(2)]
        valid = copy_rows_kernel(M, v, weights, *outputs[0], upper_bound)
        assert valid == copy_rows_reference(M, v, weights, *outputs[1], upper_bound)
        for ours, theirs in zip(*outputs, strict=True):
            np.testing.assert_allclose(ours, theirs, rtol=TOLERANCE, atol=0.0, equal_nan=True)
    outputs = [Interval(np.full((m, n), 7.0), np.full(m, 7.0), np.full(m, 7.0)) for _ in range(2)]
    valid = copy_interval_kernel(Interval(M, low, up), outputs[0])
    assert valid == copy_interval_reference(Interval(M, low, up), outputs[1])
    for ours, theirs in zip(*outputs, strict=True):
        np.testing.assert_array_equal(ours, theirs)
    assert valid == (defect in ("none", "open_bounds"))


def test_block_kernels_take_strided_and_read_only_rows() -> None:
    """A member's rows may be a view (every other row) or read-only (AccelerationLimit's)."""
    rng = np.random.default_rng(7)
    M = rng.normal(size=(10, 27))[::2]
    M_read_only = M.copy()
    M_read_only.flags.writeable = False
    v = rng.normal(size=5)
    for rows in (M, M_read_only):
        out_M, out_v = np.empty((5, 27)), np.empty(5)
        assert copy_rows_kernel(rows, v, NO_SCALE, out_M, out_v, False)
        np.testing.assert_array_equal(out_M, rows)
        np.testing.assert_array_equal(out_v, v)


@pytest.mark.parametrize("relative_links", [None, range(14, 22)])
@pytest.mark.parametrize("base", ["fixed", "attitude"])
@pytest.mark.parametrize("seed", range(3))
def test_force_task_residual_matches_the_task_assembly(
    base: str, seed: int, relative_links: range | None
) -> None:
    """ContactForceTask.compute_residual (its own arrays) against the Task assembly."""
    robot = Robot.paper(2, base)
    state = _state(robot, seed)
    truss = Cylinder("truss", 0.25, 3.0, (-0.3, 1.7, 0.0), (0.0, 0.0, 1.0))
    task = ContactForceTask(
        robot,
        24,
        truss,
        ForceSchedule(initial=10.0),
        400.0 if seed else None,  # None: the arm's inertia along the normal
        5000.0,
        joints=range(10, 25),
        relative_links=relative_links,
    )
    A0, b0 = task.compute_residual(state)  # before the first contact: the zero row
    assert A0.shape == (1, state.nx) and not A0.any() and not b0.any()
    task.active = True
    A, b = task.compute_residual(state)
    reference_A, reference_b = force_residual_reference(task, state)
    assert abs(reference_b[0]) > 1e-6 and np.abs(reference_A).max() > 1e-3
    np.testing.assert_allclose(A, reference_A, rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(b, reference_b, rtol=TOLERANCE, atol=0.0)


@pytest.mark.parametrize("joints", [None, range(7, 16)])
@pytest.mark.parametrize("seed", range(3))
def test_joint_trajectory_residual_matches_the_task_assembly(
    seed: int, joints: range | None
) -> None:
    """JointTrajectoryTask.compute_residual (its own b) against Task.compute_residual."""
    robot = Robot.paper(2, "attitude")
    state = _state(robot, seed)
    rng = np.random.default_rng(seed)
    start = rng.normal(scale=0.3, size=robot.n_links)
    bumps = (
        VelocityBump(0.0, 2.0, tuple(range(7, 16)), 0.4),
        VelocityBump(0.05, 1.0, (20, 21), -0.2),
    )
    task = JointTrajectoryTask(
        robot, JointVelocityProfile(start, bumps), joints, kp=rng.uniform(1, 100), kd=7.0
    )
    A, b = task.compute_residual(state)
    reference_A, reference_b = Task.compute_residual(task, state)
    np.testing.assert_array_equal(A, reference_A)
    np.testing.assert_allclose(b, reference_b, rtol=TOLERANCE, atol=0.0)
    assert np.abs(reference_b).max() > 1e-3


@pytest.mark.parametrize("spoil", ["none", "objective", "bound", "lock", "soft"])
def test_level_fill_kernel_answers_the_buffers_finiteness(
    spoil: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The kernel's returned check equals one np.isfinite pass over the filled buffer."""
    import hrsm.control.qp.problem as problem_module

    answers: list[bool] = []
    kernel = problem_module.level_fill_kernel

    def recording(*arguments: object) -> bool:
        answers.append(kernel(*arguments))
        return answers[-1]

    monkeypatch.setattr(problem_module, "level_fill_kernel", recording)
    rng = np.random.default_rng(3)
    n_x = 6
    buffer = LevelBuffer(n_x, 3, 5, 2, 1)
    A_k, b_k = rng.normal(size=(2, n_x)), rng.normal(size=2)
    rows, lower, upper = _unit(rng, 2, n_x), -np.ones(2), np.ones(2)
    locks = _unit(rng, 1, n_x)
    soft = (rng.normal(size=(2, n_x)), np.array([0.5, np.inf]))
    if spoil == "objective":
        A_k[1, 2] = np.nan
    elif spoil == "bound":
        lower[0] = np.nan
    elif spoil == "lock":
        locks[0, 1] = np.inf
    elif spoil == "soft":
        soft[0][0, 0] = np.nan
    try:
        buffer.fill(
            LevelRows(
                A_k, b_k, C=rows, lower=lower, upper=upper, L=locks, G_k=soft[0], h_k=soft[1]
            ),
            np.full(n_x, 1e-4),
            1.0,
            lambda: [],
            x=rng.normal(size=n_x),
        )
    except QPInputError:
        assert spoil != "none"
    assert answers == [bool(np.isfinite(buffer.flat).all())]
    assert answers[0] == (spoil == "none")


@pytest.mark.parametrize("axes", [(0, 1, 2), (0, 2)])
@pytest.mark.parametrize("base", ["fixed", "attitude"])
@pytest.mark.parametrize("seed", range(3))
def test_object_task_residual_matches_the_task_assembly(
    base: str, seed: int, axes: tuple[int, ...]
) -> None:
    """ObjectTrajectoryTask.compute_residual (one line evaluation) against the Task assembly."""
    robot = Robot.paper(2, base)
    rng = np.random.default_rng(seed)
    q = robot.random_configuration(rng, angle_range=0.6)
    v = rng.normal(scale=0.3, size=robot.nv)
    pose = np.concatenate([rng.normal(size=3), [0.0, 0.0, np.sin(0.3), np.cos(0.3)]])
    measurement = Measurement(
        time=0.4 + 0.1 * seed,
        arm_q=q,
        arm_v=v,
        joint_angles=q[robot.joint_q_indices],
        joint_rates=v[robot.joint_v_indices],
        base_quaternion=q[:4] if robot.nq != robot.nv else None,
        base_rate=v[:3] if robot.nq != robot.nv else None,
        object_pose=pose,
        object_twist=rng.normal(scale=0.1, size=6),
        sensor_links=np.array([14]),
        sensor_forces=np.array([0.0]),
    )
    state = ControlState(robot)
    state.update(measurement)
    task = ObjectTrajectoryTask(robot, range(15, 25), [-0.7, 3.4, 0.0], 0.2, 1.5, axes=axes)
    A, b = task.compute_residual(state)
    reference_A, reference_b = object_residual_reference(task, state)
    assert np.abs(reference_b).max() > 1e-3
    np.testing.assert_allclose(A, reference_A, rtol=0.0, atol=TOLERANCE)
    np.testing.assert_allclose(b, reference_b, rtol=TOLERANCE, atol=0.0)
    early = ControlState(robot)
    early.update(replace(measurement, time=0.1))
    A0, b0 = task.compute_residual(early)  # before start_time: zero rows
    assert A0.shape == (len(axes), state.nx) and not A0.any() and not b0.any()


@pytest.mark.parametrize("spoil", [False, True])
@pytest.mark.parametrize("seed", range(3))
def test_level_residual_kernel_matches_the_array_form(seed: int, spoil: bool) -> None:
    """The cascade's per-level residual (task rows and soft violations) against numpy."""
    rng = np.random.default_rng(seed)
    A = rng.normal(scale=10.0 ** rng.uniform(-2, 2, size=(25, 1)), size=(25, 27))
    b, x = rng.normal(size=25), rng.normal(size=27)
    G = rng.normal(size=(6, 27))
    h = G @ x + rng.normal(size=6)  # about half the soft rows violated
    h[2] = np.inf  # an inactive row
    if spoil:
        A[3, 4] = np.nan
    for rows in ((A, b, G, h), (A, b, G[:0], h[:0]), (A[:0], b[:0], G, h)):
        value = level_residual_kernel(*rows, x)
        reference = level_residual_reference(*rows, x)
        if spoil and rows[0].shape[0]:
            assert np.isnan(value) and np.isnan(reference)
        else:
            assert value == pytest.approx(reference, rel=TOLERANCE, abs=0.0)
