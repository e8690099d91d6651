"""The QP's scenario tasks: force task (eq. 23), object task, barrier pairs, contact dynamics.

Jacobians against finite differences, pairs against coal, torques against ABA.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from hrsm.control.force_schedule import ForceSchedule
from hrsm.control.qp import (
    CapsulePairs,
    ContactForceTask,
    ControlState,
    DistanceBarrier,
    JointTrajectoryTask,
    ObjectTrajectoryTask,
    QPController,
)
from hrsm.control.trajectory import JointTrajectory
from hrsm.errors import InvalidParameterError
from hrsm.model import Robot
from hrsm.model.world import Cylinder
from hrsm.sim import Measurement


def _measurement(
    robot: Robot,
    q: np.ndarray,
    v: np.ndarray,
    t: float = 0.0,
    force: float = 0.0,
    link: int = 14,
    object_pose: np.ndarray | None = None,
    object_twist: np.ndarray | None = None,
) -> Measurement:
    attitude = robot.nq != robot.nv
    return Measurement(
        time=t,
        arm_q=q,
        arm_v=v,
        joint_angles=q[robot.joint_q_indices],
        joint_rates=v[robot.joint_v_indices],
        base_quaternion=q[:4] if attitude else None,
        base_rate=v[:3] if attitude else None,
        object_pose=object_pose,
        object_twist=object_twist,
        sensor_links=np.array([link]),
        sensor_forces=np.array([force]),
    )


def _state(robot: Robot, q: np.ndarray, v: np.ndarray, measurement: Measurement) -> ControlState:
    state = ControlState(robot)
    state.update(measurement)
    assert np.array_equal(state.q, q) and np.array_equal(state.v, v)
    return state


@pytest.fixture(scope="module", params=[(1, "fixed"), (2, "attitude")], ids=["s1", "s2"])
def robot(request: pytest.FixtureRequest) -> Robot:
    return Robot.paper(*request.param)


def _random(robot: Robot, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return robot.random_configuration(rng, angle_range=0.6), rng.normal(scale=0.3, size=robot.nv)


def _truss() -> Cylinder:
    return Cylinder("truss", 0.25, 3.0, (-0.3, 1.7, 0.0), (0.0, 0.0, 1.0))


# --------------------------------------------------------------------------------------------
# force task
# --------------------------------------------------------------------------------------------
def test_force_task_is_off_until_the_first_contact_then_latched(robot: Robot) -> None:
    q, v = _random(robot, 0)
    task = ContactForceTask(
        robot, 14, _truss(), ForceSchedule(initial=10.0), 100.0, 2000.0, contact_threshold=3.0
    )
    A, b = task.compute_residual(_state(robot, q, v, _measurement(robot, q, v, force=2.9)))
    assert not task.active and not A.any() and not b.any()
    assert task.contact_torque(_state(robot, q, v, _measurement(robot, q, v))) is None
    A, _ = task.compute_residual(_state(robot, q, v, _measurement(robot, q, v, force=3.1)))
    assert task.active and np.abs(A).max() > 0.0
    A, _ = task.compute_residual(_state(robot, q, v, _measurement(robot, q, v, force=0.0)))
    assert task.active and np.abs(A).max() > 0.0, "the first contact is latched"
    task.reset()
    assert not task.active


def test_force_task_row_is_the_normal_admittance_of_eq_23(robot: Robot) -> None:
    q, v = _random(robot, 1)
    M_d, B_d, f_d, f = 100.0, 2000.0, 10.0, 6.0
    task = ContactForceTask(robot, 14, _truss(), ForceSchedule(initial=f_d), M_d, B_d)
    state = _state(robot, q, v, _measurement(robot, q, v, force=f))
    A, b = task.compute_residual(state)
    joint, point, n = task.contact(state)
    # n̂ from the link's axis towards the truss axis, p_c on the link's surface
    starts, ends = state.link_axes()
    assert abs(np.linalg.norm(n) - 1.0) < 1e-12 and abs(n[2]) < 1e-12  # truss along z
    # ṗ_c by finite differences of the body-fixed point
    dt = 1e-6
    placement = state.data.oMi[joint]
    local = placement.actInv(point)
    moved = ControlState(robot)
    moved.update_state(pin.integrate(robot.model, q, v * dt), v)
    velocity = (moved.data.oMi[joint].act(local) - point) / dt
    np.testing.assert_allclose(A[0, : state.nv] @ v, n @ velocity, atol=1e-5)
    # b = (f_d − f − B_d ẋ_n) / M_d − n̂ᵀ J̇ v
    x_rate = n @ state.point_velocity(joint, point)
    drift = n @ state.point_drift(joint, point)
    np.testing.assert_allclose(b[0], (f_d - f - B_d * x_rate) / M_d - drift, rtol=1e-12)
    # the measured force in the inverse dynamics: −f Jᵀ n̂ (the target pushes the link back)
    np.testing.assert_allclose(
        task.contact_torque(state), -f * n @ state.point_jacobian(joint, point), atol=1e-12
    )
    assert np.linalg.norm(point - starts[13]) <= np.linalg.norm(ends[13] - starts[13]) + 0.06


def test_controller_inverse_dynamics_includes_the_measured_contact_force(robot: Robot) -> None:
    """ABA with τ + (the true contact force, = the measured one) realises the QP's v̇*."""
    q, v = _random(robot, 2)
    reference = JointTrajectory(q[robot.joint_q_indices], q[robot.joint_q_indices], 0.0, 1.0)
    force = ContactForceTask(robot, 14, _truss(), ForceSchedule(initial=10.0), 100.0, 2000.0)
    controller = QPController(
        robot,
        [[force], [JointTrajectoryTask(robot, reference)]],
        torque_limit=np.inf,
        base_torque_limit=None,
        epsilon=1e-9,  # the damping's O(ε/σ²) bias of the force row out of the way
    )
    measured = 25.0
    command = controller.compute(_measurement(robot, q, v, force=measured))
    assert force.active and controller.last_result is not None
    state = controller.state
    x = controller.last_result.x
    joint, point, n = force.contact(state)
    tau = np.zeros(robot.nv)
    tau[robot.joint_v_indices] = command.joint_torques
    if robot.nq != robot.nv:
        tau[:3] = command.base_torque
    contact = -measured * n @ state.point_jacobian(joint, point)
    acceleration = pin.aba(robot.model, robot.model.createData(), q, v, tau + contact)
    np.testing.assert_allclose(acceleration, x[: robot.nv], atol=1e-7)
    # and the force row of level 0 holds: n̂ᵀ p̈_c = (F_d − F_ext − B_d ẋ_n) / M_d
    A, b = force.compute_residual(state)
    np.testing.assert_allclose(A @ x, b, atol=1e-5)


# --------------------------------------------------------------------------------------------
# object task
# --------------------------------------------------------------------------------------------
def test_object_task_latches_its_line_at_the_measured_object() -> None:
    robot = Robot.paper(2, "attitude")
    q, v = _random(robot, 3)
    pose = np.array([-0.35, 3.5, 0.01, 0.0, 0.0, 0.0, 1.0])
    twist = np.array([0.01, -0.02, 0.0, 0.0, 0.0, 0.1])
    task = ObjectTrajectoryTask(robot, range(15, 25), [-0.7, 3.4, 0.0], 12.0, 28.0, kp=4, kd=4)
    early = _state(robot, q, v, _measurement(robot, q, v, 11.0, 0.0, 24, pose, twist))
    A, b = task.compute_residual(early)
    assert task.line is None and not A.any() and not b.any()
    state = _state(robot, q, v, _measurement(robot, q, v, 12.0, 0.0, 24, pose, twist))
    A, b = task.compute_residual(state)
    np.testing.assert_allclose(task.line.start, pose[:3])
    np.testing.assert_allclose(task.signals()["object_reference"], pose[:3])
    # at the start: e = 0, ṗ_d = p̈_d = 0, so b = −K_d ṗ_obj − J̇_c v on x, y
    starts, ends = state.link_axes()
    midpoints = 0.5 * (starts[14:] + ends[14:])
    joints = state.link_joints[14:]
    drift = np.mean(
        [state.point_drift(int(j), p) for j, p in zip(joints, midpoints, strict=True)], axis=0
    )
    np.testing.assert_allclose(b, -4.0 * twist[:2] - drift[:2], atol=1e-12)
    # J_c v is the velocity of the mean midpoint (finite differences)
    dt = 1e-6
    moved = ControlState(robot)
    moved.update_state(pin.integrate(robot.model, q, v * dt), v)
    s2, e2 = moved.link_axes()
    velocity = (0.5 * (s2[14:] + e2[14:]).mean(axis=0) - midpoints.mean(axis=0)) / dt
    np.testing.assert_allclose(A[:, : robot.nv] @ v, velocity[:2], atol=1e-5)


def test_object_task_without_an_observed_object_is_a_named_error() -> None:
    robot = Robot.paper(2, "attitude")
    q, v = _random(robot, 4)
    task = ObjectTrajectoryTask(robot, [20, 21], [0.0, 3.0, 0.0], 0.0, 1.0)
    with pytest.raises(Exception, match="object_pose"):
        task.compute_residual(_state(robot, q, v, _measurement(robot, q, v, 0.5)))
    with pytest.raises(InvalidParameterError, match="links"):
        ObjectTrajectoryTask(robot, [0, 3], [0.0, 3.0, 0.0], 0.0, 1.0)


# --------------------------------------------------------------------------------------------
# barrier pairs
# --------------------------------------------------------------------------------------------
def _coal_distance(shape_a, T_a, shape_b, T_b) -> tuple[float, np.ndarray, np.ndarray]:
    request = coal.DistanceRequest()
    request.gjk_tolerance = 1e-9
    request.epa_tolerance = 1e-9
    result = coal.DistanceResult()
    distance = coal.distance(shape_a, T_a, shape_b, T_b, request, result)
    return float(distance), np.array(result.getNearestPoint1()), np.array(result.getNearestPoint2())


def _along_z_to(start: np.ndarray, end: np.ndarray) -> coal.Transform3s:
    axis = (end - start) / np.linalg.norm(end - start)
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).matrix()
    return coal.Transform3s(rotation, 0.5 * (start + end))


@pytest.mark.parametrize("seed", range(4))
def test_capsule_pairs_match_coal(seed: int) -> None:
    robot = Robot.paper(1, "fixed")
    post = Cylinder("post", 0.1, 6.0, (0.4, 2.5, 0.0), (0.0, 0.0, 1.0))
    pairs = CapsulePairs(
        robot,
        10.0,
        obstacle_links=range(1, 25),
        obstacles=[post],
        group_a=range(13, 25),
        group_b=range(1, 13),
        chain_minima=False,
    )
    q, v = _random(robot, 10 + seed)
    state = ControlState(robot)
    state.update_state(q, v)
    points, distances = pairs.distances(state)
    starts, ends = state.link_axes()
    r = robot.arm.link.capsule_radius
    capsule = coal.Capsule(r, 0.2)
    cylinder = coal.Cylinder(post.radius, post.length)
    T_post = coal.Transform3s(np.eye(3), np.asarray(post.center))
    witnesses = pairs(state)
    assert len(witnesses) == pairs.n_pairs - int(np.sum(distances < -1.0))
    # link–obstacle pairs first (24), then the link–link pairs (12 × 12 minus the adjacent one)
    assert pairs.n_pairs == 24 + 12 * 12 - 1
    checked = 0
    for index in range(pairs.n_pairs):
        if index < 24:
            link_a, shape_b, T_b = index, cylinder, T_post
        else:
            k = index - 24
            link_a = int(pairs._link_a[k])
            link_b = int(pairs._link_b[k])
            shape_b, T_b = capsule, _along_z_to(starts[link_b], ends[link_b])
        distance, p_a, p_b = _coal_distance(
            capsule, _along_z_to(starts[link_a], ends[link_a]), shape_b, T_b
        )
        if distance <= 0.0:
            continue  # overlapping: coal reports a penetration depth, not a distance
        if index < 24 and abs(p_b[2]) > 0.5 * post.length - 1e-6:
            continue  # closest point on the cylinder's cap: the axis model does not apply
        checked += 1
        assert abs(distances[index] - distance) < 1e-6, (index, distances[index], distance)
        # the points on the axes, pushed out by the radii, are coal's surface points
        n = points[0, index] - points[1, index]
        n /= np.linalg.norm(n)
        offset_b = post.radius if index < 24 else r
        # (coal's capsule–cylinder witness points are ill-conditioned along the tangent: 1e-4 m)
        tolerance = 1e-4 if index < 24 else 1e-5
        np.testing.assert_allclose(points[0, index] - r * n, p_a, atol=tolerance)
        np.testing.assert_allclose(points[1, index] + offset_b * n, p_b, atol=tolerance)
    assert checked > 100


def test_capsule_pairs_keep_only_pairs_within_the_influence_distance() -> None:
    robot = Robot.paper(2, "fixed")
    post = Cylinder("post", 0.1, 1.5, (-0.35, 1.9, 0.0), (0.0, 0.0, 1.0))
    pairs = CapsulePairs(
        robot,
        0.15,
        obstacle_links=range(1, 25),
        obstacles=[post],
        group_a=range(15, 25),
        group_b=range(1, 15),
        chain_minima=False,
    )
    state = ControlState(robot)
    state.update_state(robot.neutral(), np.zeros(robot.nv))
    _, distances = pairs.distances(state)
    chosen = pairs(state)
    assert len(chosen) == int(np.sum(distances < 0.15))
    for pair in chosen:
        gap = pair.normal @ (pair.point_a - pair.point_b) - pair.offset
        assert gap < 0.15
    # the barrier keeps the closest max_pairs of them
    barrier = DistanceBarrier(2, pairs=pairs)
    rows = barrier.compute(state)
    assert rows is None or rows.G.shape[0] <= 2
    with pytest.raises(InvalidParameterError, match="obstacle_links"):
        CapsulePairs(robot, 0.1, obstacles=[post])
    with pytest.raises(InvalidParameterError, match="group_a"):
        CapsulePairs(robot, 0.1, group_a=[1, 2])


def test_force_law_of_eq_30_enters_the_inverse_dynamics(robot: Robot) -> None:
    """τ_c = −J_nᵀ (F_ext + K_fp F_e + K_fi ∫F_e − K_damp ẋ_n), the integral clamped."""
    from hrsm.control.gains import ForceGains

    q, v = _random(robot, 5)
    gains = ForceGains(15.0, 7.0, (10.0,) * 6, 20.0)
    task = ContactForceTask(
        robot, 14, _truss(), ForceSchedule(initial=10.0), 100.0, 2000.0, force_gains=gains
    )
    f = 6.0
    for tick in range(3):
        state = _state(robot, q, v, _measurement(robot, q, v, t=1e-3 * tick, force=f))
        task.compute_residual(state)
    assert task.integral == pytest.approx(2 * 1e-3 * (10.0 - f))  # two steps after the latch
    joint, point, n = task.contact(state)
    J_n = n @ state.point_jacobian(joint, point)
    rate = n @ state.point_velocity(joint, point)
    commanded = f + 15.0 * (10.0 - f) + 7.0 * task.integral - 10.0 * rate
    assert task.commanded_force(state) == pytest.approx(commanded)
    np.testing.assert_allclose(task.contact_torque(state), -commanded * J_n, atol=1e-12)
    # anti-windup: |K_fi ∫F_e| <= 20 N however long the error lasts
    for tick in range(3, 2000):
        state = _state(robot, q, v, _measurement(robot, q, v, t=1e-2 * tick, force=0.0))
        task.compute_residual(state)
    assert 7.0 * task.integral == pytest.approx(20.0)


def test_chain_minima_keep_one_row_per_approach() -> None:
    """Links bent around a post: only the local minima of the distance along the chain."""
    robot = Robot.paper(1, "fixed")
    state = ControlState(robot)
    angles = np.zeros(24)
    angles[9] = 0.6  # a kink at joint 10: links 9-11 near a post put at the kink
    state.update_state(robot.configuration(angles), np.zeros(robot.nv))
    starts, _ = state.link_axes()
    centre = starts[9] + np.array([0.2, 0.0, 0.0])
    post = Cylinder("post", 0.05, 2.0, tuple(centre), (0.0, 0.0, 1.0))
    common = {"obstacle_links": range(1, 25), "obstacles": [post]}
    every = CapsulePairs(robot, 0.5, chain_minima=False, **common)
    minima = CapsulePairs(robot, 0.5, **common)
    _, distances = every.distances(state)
    near = np.flatnonzero(distances < 0.5)
    kept = minima(state)
    assert 0 < len(kept) < near.size, (len(kept), near.size)
    kept_distances = sorted(p.normal @ (p.point_a - p.point_b) - p.offset for p in kept)
    assert kept_distances[0] == pytest.approx(distances.min(), abs=1e-12)
    for index in near:
        is_minimum = all(
            distances[index] <= distances[j]
            for j in (index - 1, index + 1)
            if 0 <= j < distances.size
        )
        match = any(
            abs((p.normal @ (p.point_a - p.point_b) - p.offset) - distances[index]) < 1e-12
            for p in kept
        )
        assert match == is_minimum, index


def test_force_row_relative_to_the_wrap_moves_with_it() -> None:
    """relative_links: the row is n̂ᵀ (J_p − J_c), blind to the wrap's common motion."""
    robot = Robot.paper(2, "attitude")
    q, v = _random(robot, 6)
    task = ContactForceTask(
        robot, 24, _truss(), ForceSchedule(initial=5.0), 400.0, 5000.0, relative_links=range(15, 25)
    )
    state = _state(robot, q, v, _measurement(robot, q, v, force=5.0, link=24))
    A, _ = task.compute_residual(state)
    joint, point, n = task.contact(state)
    starts, ends = state.link_axes()
    midpoints = 0.5 * (starts[14:] + ends[14:])
    joints = state.link_joints[14:]
    J_c = np.mean(
        [state.point_jacobian(int(j), p) for j, p in zip(joints, midpoints, strict=True)], axis=0
    )
    np.testing.assert_allclose(A[0, : robot.nv], n @ (state.point_jacobian(joint, point) - J_c))
    # turning the base alone (ω_B, base frame) moves every point by ω × r: the relative row
    # sees only n̂ᵀ (ω × (p_c − c))
    turn = np.zeros(robot.nv)
    turn[:3] = [0.0, 0.0, 1.0]
    omega_world = state.data.oMi[1].rotation @ turn[:3]
    expected = n @ np.cross(omega_world, point - midpoints.mean(axis=0))
    assert A[0, : robot.nv] @ turn == pytest.approx(expected, abs=1e-9)
