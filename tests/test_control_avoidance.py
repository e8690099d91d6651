"""Obstacle and self-collision avoidance (eqs. 56-61)."""

from __future__ import annotations

import functools

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control import AvoidanceGains, SelfCollisionGains
from hrsm.control.avoidance import obstacle_params, self_collision_params
from hrsm.control.state import ControlState
from hrsm.errors import InvalidParameterError
from hrsm.geometry import closest_points_of_segment_stack
from hrsm.model import Robot
from hrsm.model.world import Cylinder
from tests.reference.avoidance import (
    ObstacleAvoidance,
    SelfCollisionAvoidance,
    link_wrench_torque,
    obstacle_magnitude,
    self_collision_magnitude,
)
from tests.reference.hybrid import contact_jacobian_world
from tests.reference.state import point_forces_torque


def _link_geometry(robot: Robot, data: pin.Data, q: np.ndarray):
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)
    step = np.asarray(robot.arm.link.next_joint_position)
    starts = np.array([data.oMf[f].translation for f in robot.link_frame_ids])
    ends = np.array([data.oMf[f].act(step) for f in robot.link_frame_ids])
    jacobians = np.stack(
        [
            pin.getFrameJacobian(robot.model, data, f, pin.LOCAL_WORLD_ALIGNED)[
                :, robot.joint_v_indices
            ]
            for f in robot.link_frame_ids
        ]
    )
    return starts, ends, jacobians


def test_obstacle_force_is_zero_beyond_activation_and_monotone() -> None:
    gains = AvoidanceGains()
    limit = gains.activation_distance
    distances = np.linspace(-0.05, 0.3, 701)
    h = obstacle_magnitude(distances, gains)
    assert np.all(h[distances >= limit] == 0.0), "force active beyond d_safety + d_0"
    inside = distances < limit
    assert np.all(np.diff(h[inside]) < 0.0), "force does not grow as the distance shrinks"
    assert obstacle_magnitude(limit - 1e-12, gains) < 1e-9, "force not continuous at activation"


def test_obstacle_avoidance_pushes_the_arm_away() -> None:
    robot = Robot.paper(2, "fixed")
    data = robot.model.createData()
    q = robot.neutral()  # the straight arm along +y, x = 0
    starts, ends, jacobians = _link_geometry(robot, data, q)
    M = pin.crba(robot.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    magnitudes = []
    for gap in (0.5, 0.12, 0.09, 0.06, 0.03, 0.0):
        obstacle = Cylinder("post", 0.2, 0.4, center=(0.25 + gap, 3.5, 0.0))
        avoid = ObstacleAvoidance([obstacle], AvoidanceGains(), link_radius=0.05)
        out = avoid.compute(M, jacobians, starts, ends)
        magnitudes.append(out.magnitudes.max())
        if gap >= AvoidanceGains().activation_distance:
            assert np.all(out.torque == 0.0), f"torque at gap {gap} m beyond activation"
            continue
        active = np.argwhere(out.magnitudes > 0.0)
        for link, _ in active:
            assert out.directions[link, 0, 0] < 0.0, "force does not point away (−x)"
        assert np.any(out.torque != 0.0)
        plain = ObstacleAvoidance([obstacle], AvoidanceGains(), mass_weighted=False)
        assert np.allclose(out.torque, M @ plain.compute(M, jacobians, starts, ends).torque)
    assert np.all(np.diff(magnitudes) >= 0.0), f"h did not grow as the gap shrank: {magnitudes}"
    assert magnitudes[-1] > magnitudes[2] > 0.0


def test_link_wrench_torque_equals_point_jacobian_transpose(rng: np.random.Generator) -> None:
    robot = Robot.paper(1)
    data = robot.model.createData()
    q = robot.random_configuration(rng, 0.6)
    starts, _, jacobians = _link_geometry(robot, data, q)
    links = np.array([3, 10, 10, 20])
    points = starts[links] + rng.standard_normal((4, 3)) * 0.1
    forces = rng.standard_normal((4, 3))
    torque = link_wrench_torque(jacobians, starts, links, points, forces)
    expected = np.zeros(robot.n_links)
    for link, point, force in zip(links, points, forces, strict=True):
        J = contact_jacobian_world(robot.model, data, robot.link_frame_ids[link], point)
        expected += J[:3, robot.joint_v_indices].T @ force
    assert np.allclose(torque, expected, atol=1e-12), "Σ J_pᵀ f through link wrenches is wrong"


def test_self_collision_sigmoid() -> None:
    gains = SelfCollisionGains()
    assert self_collision_magnitude(gains.threshold, gains) == pytest.approx(gains.k1 / 2)
    d = np.linspace(-0.1, 1.0, 500)
    assert np.all(np.diff(self_collision_magnitude(d, gains)) <= 0.0), "h_self not decreasing"
    assert np.isfinite(self_collision_magnitude(1e6, gains)), "overflow far away"


@pytest.mark.parametrize("null_space", ["dynamic", "paper"])
def test_self_collision_torque_spares_the_primary_task(
    rng: np.random.Generator, null_space: str
) -> None:
    robot = Robot.paper(2, "fixed")
    data = robot.model.createData()
    q = robot.configuration(np.full(24, 0.45))  # a curl: links come close to each other
    starts, ends, jacobians = _link_geometry(robot, data, q)
    M = pin.crba(robot.model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    pairs = [(i, j) for i in range(15, 25) for j in range(1, 15) if abs(i - j) >= 2]
    gains = SelfCollisionGains(k1=1.0, k2=5.0)  # strong, so the raw torque is not tiny
    avoid = SelfCollisionAvoidance(pairs, gains, null_space=null_space)
    J_aug = np.vstack([jacobians[23, :3], rng.standard_normal((1, 24))])
    out = avoid.compute(M, jacobians, starts, ends, J_aug)
    raw = np.linalg.norm(J_aug @ np.linalg.solve(M, out.unprojected))
    assert raw > 1e-3, "test setup: the raw self-collision torque is negligible"
    if null_space == "dynamic":
        residual = np.linalg.norm(J_aug @ np.linalg.solve(M, out.torque))  # J_aug M⁻¹ τ_self
    else:
        residual = np.linalg.norm(J_aug @ out.torque)  # J_aug τ_self, eq. (61) literally
    assert residual < 1e-9 * max(raw, 1.0), f"{null_space}: primary task disturbed ({residual})"


def test_avoidance_rejects_bad_input() -> None:
    with pytest.raises(InvalidParameterError, match="pairs"):
        self_collision_params([(3, 4)])
    with pytest.raises(InvalidParameterError, match="null_space"):
        self_collision_params([(3, 9)], null_space="both")
    with pytest.raises(InvalidParameterError, match=r"avoidance\.kp2"):
        AvoidanceGains(kp2=0.0)
    with pytest.raises(InvalidParameterError, match=r"obstacles\[0\]"):
        obstacle_params(["post"])  # type: ignore[list-item]
    with pytest.raises(InvalidParameterError, match="sample_fractions"):
        obstacle_params([], sample_fractions=(0.5, 1.5))


def test_obstacle_distances_are_the_closed_form_point_to_axis(rng: np.random.Generator) -> None:
    obstacles = (
        Cylinder("post", 0.1, 1.5, center=(0.2, 0.3, 0.0)),
        Cylinder("beam", 0.2, 2.0, center=(-0.5, 0.1, 0.4), axis=(1.0, 0.0, 0.0)),
    )
    avoid = ObstacleAvoidance(obstacles, link_radius=0.05)
    starts = rng.standard_normal((6, 3)) * 0.5
    ends = starts + rng.standard_normal((6, 3)) * 0.2
    distances, points, directions = avoid.distances(starts, ends)
    for k in range(6):
        samples = [starts[k] + f * (ends[k] - starts[k]) for f in (0.25, 0.75)]
        for o, obstacle in enumerate(obstacles):
            axis = np.asarray(obstacle.axis)
            low = np.asarray(obstacle.center) - 0.5 * obstacle.length * axis
            gaps, offsets = [], []
            for p in samples:
                t = np.clip((p - low) @ axis / obstacle.length, 0.0, 1.0)
                offsets.append(p - (low + t * obstacle.length * axis))
                gaps.append(np.linalg.norm(offsets[-1]) - obstacle.radius - 0.05)
            best = int(np.argmin(gaps))
            assert distances[k, o] == pytest.approx(gaps[best], abs=1e-13)
            assert np.allclose(points[k, o], samples[best], atol=1e-14)
            unit = offsets[best] / np.linalg.norm(offsets[best])
            assert np.allclose(directions[k, o], unit, atol=1e-12)
    queries = avoid.segment_queries(starts, ends)
    batched = avoid.distances(starts, ends, closest_points_of_segment_stack(queries))
    for got, expected in zip(batched, (distances, points, directions), strict=True):
        assert np.array_equal(got, expected), "precomputed closest points changed the result"


def test_compute_with_world_jacobians_equals_the_stacked_frame_jacobians(
    rng: np.random.Generator,
) -> None:
    """The controller's path (batched queries, world Jacobians) = compute() with link Jacobians."""
    robot = Robot.paper(2)
    base = np.array([0.0, 0.1, 0.0, 0.995])
    q = robot.configuration(np.full(24, 0.45), base / np.linalg.norm(base))
    data = robot.model.createData()
    starts, ends, jacobians = _link_geometry(robot, data, q)
    kinematics = ControlState(robot)
    kinematics.update_state(q, np.zeros(robot.nv))
    k_starts, k_ends = kinematics.link_axes()
    assert np.allclose(k_starts, starts, atol=1e-14) and np.allclose(k_ends, ends, atol=1e-14)
    M = kinematics.M_joints
    obstacle = Cylinder("post", 0.1, 1.5, center=tuple(starts[5] + [0.18, 0.0, 0.0]))
    avoid = ObstacleAvoidance((obstacle,), AvoidanceGains(kp1=0.5))
    pairs = [(i, j) for i in range(15, 25) for j in range(1, 15) if abs(i - j) >= 2]
    own = SelfCollisionAvoidance(pairs, SelfCollisionGains(k1=1.0, k2=5.0))
    queries = (avoid.segment_queries(k_starts, k_ends), own.segment_queries(k_starts, k_ends))
    closest = closest_points_of_segment_stack(np.concatenate(queries, axis=1))
    split = queries[0].shape[1]
    wrench_torque = functools.partial(point_forces_torque, kinematics)
    fast = avoid.compute_with(kinematics.mass, wrench_torque, k_starts, k_ends, closest[:, :split])
    direct = avoid.compute(M, jacobians, starts, ends)
    assert np.any(direct.magnitudes > 0.0), "test setup: no active obstacle pair"
    assert np.allclose(fast.torque, direct.torque, rtol=1e-12, atol=1e-12)
    assert np.allclose(fast.distances, direct.distances, atol=1e-14)
    J_aug = np.vstack([jacobians[23, :3], rng.standard_normal((1, 24))])
    fast_own = own.compute_with(
        kinematics.mass,
        wrench_torque,
        k_starts,
        k_ends,
        J_aug,
        closest[:, split:],
    )
    direct_own = own.compute(M, jacobians, starts, ends, J_aug)
    scale = np.abs(direct_own.unprojected).max()
    assert np.allclose(fast_own.unprojected, direct_own.unprojected, atol=1e-12 * scale)
    assert np.allclose(fast_own.torque, direct_own.torque, atol=1e-12 * scale)
    assert np.allclose(fast_own.distances, direct_own.distances, atol=1e-14)
