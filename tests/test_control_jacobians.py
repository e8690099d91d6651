"""Finite-difference checks of every Jacobian the control laws build.

Perturbations use ``pin.integrate`` on the model, so the spherical base of the attitude-free
robot is perturbed on its manifold.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.model import Robot
from tests.reference.hybrid import contact_jacobian_world

EPSILON = 1e-6


@pytest.fixture(
    scope="module",
    params=[(1, "fixed"), (2, "attitude")],
    ids=["s1-fixed", "s2-attitude"],
)
def robot(request: pytest.FixtureRequest) -> Robot:
    return Robot.paper(*request.param)


def _placement(robot: Robot, data: pin.Data, q: np.ndarray, frame: int) -> pin.SE3:
    pin.framesForwardKinematics(robot.model, data, q)
    return data.oMf[frame].copy()


def _fresh(robot: Robot, data: pin.Data, q: np.ndarray) -> None:
    pin.computeJointJacobians(robot.model, data, q)
    pin.updateFramePlacements(robot.model, data)


@pytest.mark.parametrize("seed", [3, 4])
def test_contact_jacobian_matches_finite_differences(robot: Robot, seed: int) -> None:
    rng = np.random.default_rng(seed)
    data = robot.model.createData()
    q = robot.random_configuration(rng, 0.8)
    for link in (5, 14, 24):
        frame = robot.link_frame_ids[link - 1]
        _fresh(robot, data, q)
        offset_local = rng.standard_normal(3) * 0.1  # a material point of the link
        point = data.oMf[frame].act(offset_local)
        J = contact_jacobian_world(robot.model, data, frame, point)
        numeric = np.zeros_like(J)
        for i in range(robot.nv):
            step = np.zeros(robot.nv)
            step[i] = EPSILON
            plus = _placement(robot, data, pin.integrate(robot.model, q, step), frame)
            minus = _placement(robot, data, pin.integrate(robot.model, q, -step), frame)
            numeric[:3, i] = (plus.act(offset_local) - minus.act(offset_local)) / (2 * EPSILON)
            numeric[3:, i] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * EPSILON)
        error = np.abs(J - numeric).max()
        assert error < 1e-6, f"Wrong contact Jacobian of link {link}: max error {error:.3g}"


def test_pfaffian_row_and_contact_velocity(robot: Robot, rng: np.random.Generator) -> None:
    """A = n̂ᵀ J_lin is the gradient of n̂·p(q); ν = J v is the point's velocity."""
    data = robot.model.createData()
    q = robot.random_configuration(rng, 0.8)
    v = rng.standard_normal(robot.nv)
    frame = robot.link_frame_ids[13]
    _fresh(robot, data, q)
    offset_local = np.array([0.05, 0.1, 0.0])
    point = data.oMf[frame].act(offset_local)
    normal = rng.standard_normal(3)
    normal /= np.linalg.norm(normal)
    J = contact_jacobian_world(robot.model, data, frame, point)
    A = normal @ J[:3]
    numeric_A = np.zeros(robot.nv)
    for i in range(robot.nv):
        step = np.zeros(robot.nv)
        step[i] = EPSILON
        plus = _placement(robot, data, pin.integrate(robot.model, q, step), frame)
        minus = _placement(robot, data, pin.integrate(robot.model, q, -step), frame)
        numeric_A[i] = normal @ (plus.act(offset_local) - minus.act(offset_local)) / (2 * EPSILON)
    assert np.abs(A - numeric_A).max() < 1e-6, "Wrong Pfaffian row (A = n̂ᵀ J)"
    plus = _placement(robot, data, pin.integrate(robot.model, q, EPSILON * v), frame)
    minus = _placement(robot, data, pin.integrate(robot.model, q, -EPSILON * v), frame)
    velocity = (plus.act(offset_local) - minus.act(offset_local)) / (2 * EPSILON)
    assert np.allclose(J[:3] @ v, velocity, atol=1e-6), "Wrong contact velocity ν = J v"
    angular = pin.log3(plus.rotation @ minus.rotation.T) / (2 * EPSILON)
    assert np.allclose(J[3:] @ v, angular, atol=1e-6), "Wrong contact angular velocity"
