"""The paper's arm: Pinocchio (through the generated URDF) against the Kane reference (tables)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm import kane
from hrsm.model import Robot

N_STATES = 50


def _relative(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(a - b) / max(np.linalg.norm(b), 1e-300))


@pytest.fixture(scope="module")
def chains() -> dict:
    return {}


def _chain(robot: Robot, cache: dict) -> kane.KaneChain:
    key = (robot.arm.name, robot.base_motion)
    if key not in cache:
        cache[key] = kane.KaneChain.from_arm(robot.arm, robot.base_motion)
    return cache[key]


def test_mass_matrix_and_bias_agree(paper_robot: Robot, chains: dict) -> None:
    chain = _chain(paper_robot, chains)
    rng = np.random.default_rng(42)
    worst_m = worst_h = 0.0
    for _ in range(N_STATES):
        q = paper_robot.random_configuration(rng)
        v = rng.standard_normal(paper_robot.nv)
        worst_m = max(worst_m, _relative(paper_robot.mass_matrix(q), kane.mass_matrix(chain, q)))
        worst_h = max(
            worst_h, _relative(paper_robot.bias_forces(q, v), kane.bias_forces(chain, q, v))
        )
    assert worst_m < 1e-9, f"Wrong mass matrix: worst relative error {worst_m:.3g}"
    assert worst_h < 1e-9, f"Wrong bias forces: worst relative error {worst_h:.3g}"


def test_aba_is_inverse_dynamics(paper_robot: Robot) -> None:
    rng = np.random.default_rng(43)
    for _ in range(N_STATES):
        q = paper_robot.random_configuration(rng)
        v = rng.standard_normal(paper_robot.nv)
        tau = rng.standard_normal(paper_robot.nv)
        expected = np.linalg.solve(paper_robot.mass_matrix(q), tau - paper_robot.bias_forces(q, v))
        error = _relative(paper_robot.forward_dynamics(q, v, tau), expected)
        assert error < 1e-8, f"ABA differs from M⁻¹(τ − h) by {error:.3g}"


def test_generalized_force_of_point_force_is_jacobian_transpose(
    paper_robot: Robot, chains: dict
) -> None:
    chain = _chain(paper_robot, chains)
    rng = np.random.default_rng(44)
    for _ in range(10):
        q = paper_robot.random_configuration(rng)
        link = int(rng.integers(1, 25))
        point_in_link = np.array([0.03, rng.uniform(0.0, 0.2), -0.05])
        force = rng.standard_normal(3) * 10.0
        expected = kane.generalized_active_force(chain, q, forces=[(link, point_in_link, force)])
        paper_robot.update(q)
        frame = paper_robot.link_frame_ids[link - 1]
        placement = paper_robot.data.oMf[frame]
        point_world = placement.act(point_in_link)
        joint = paper_robot.model.frames[frame].parentJoint
        J = pin.getJointJacobian(paper_robot.model, paper_robot.data, joint, pin.WORLD)
        linear_at_point = J[:3] - pin.skew(point_world) @ J[3:]
        np.testing.assert_allclose(linear_at_point.T @ force, expected, rtol=1e-9, atol=1e-9)


def test_link_poses_agree(paper_robot: Robot, chains: dict) -> None:
    chain = _chain(paper_robot, chains)
    rng = np.random.default_rng(45)
    q = paper_robot.random_configuration(rng)
    poses = kane.forward_kinematics(chain, q)
    for j, placement in enumerate(paper_robot.link_transforms_world(q), start=1):
        rotation, position = poses[j]
        np.testing.assert_allclose(placement.rotation, rotation, atol=1e-12)
        np.testing.assert_allclose(placement.translation, position, atol=1e-12)


def test_energy_and_momentum_references_agree() -> None:
    robot = Robot.paper(2, "attitude")
    chain = kane.KaneChain.from_arm(robot.arm, robot.base_motion)
    rng = np.random.default_rng(46)
    q = robot.random_configuration(rng)
    v = rng.standard_normal(robot.nv)
    energy = pin.computeKineticEnergy(robot.model, robot.data, q, v)
    assert kane.kinetic_energy(chain, q, v) == pytest.approx(energy, rel=1e-12)
    pin.computeCentroidalMomentum(robot.model, robot.data, q, v)
    momentum = robot.data.hg.angular + np.cross(robot.data.com[0], robot.data.hg.linear)
    np.testing.assert_allclose(
        kane.angular_momentum_about_origin(chain, q, v), momentum, rtol=1e-10
    )
