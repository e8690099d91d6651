"""Object position control through the virtual end-effector (eqs. 35-55)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control import ObjectStabilisationGains
from hrsm.control.object_control import object_params
from hrsm.errors import InvalidParameterError
from tests.reference.object_transport import (
    ObjectPositionControl,
    estimate_object_position,
    joint_rates_from_twist,
    stabilising_force,
    virtual_end_effector,
)
from tests.reference.projection import constraint_projector


def test_stabilising_force_points_along_the_error() -> None:
    gains = ObjectStabilisationGains(kp1=(0.1,) * 3, kp2=(5.0,) * 3, ks=(2.0,) * 3, cd=(0.0,) * 3)
    error = np.array([0.2, -0.1, 0.0])
    force = stabilising_force(error, np.zeros(3), gains)
    expected = np.sign(error) * (0.1 * np.expm1(5.0 * np.abs(error)) + 2.0 * np.abs(error))
    assert np.allclose(force, expected), f"f = {force}, eq. (43)-(48) gives {expected}"
    assert np.all(force * error >= 0.0), "a force points against its position error"
    damped = stabilising_force(np.zeros(3), np.array([1.0, -2.0, 0.5]), ObjectStabilisationGains())
    assert np.allclose(damped, 0.5 * np.array([1.0, -2.0, 0.5])), "zero error: pure damping"
    larger = stabilising_force(2.0 * error, np.zeros(3), gains)
    assert np.all(np.abs(larger[:2]) > np.abs(force[:2])), "the force must grow with the error"


def test_virtual_end_effector_and_closest_link() -> None:
    mask = np.zeros(24, dtype=bool)
    mask[[14, 16, 20]] = True  # links 15, 17, 21
    distances = np.full(24, 1.0)
    distances[16] = 0.001
    vee = virtual_end_effector(mask, distances)
    assert vee is not None and vee.links == (15, 17, 21) and vee.closest_link == 17
    assert virtual_end_effector(np.zeros(24, dtype=bool), distances) is None


def test_object_pose_estimate_eq35(rng: np.random.Generator) -> None:
    placement = pin.SE3.Random()
    p_offset, d = rng.standard_normal(3), rng.standard_normal(3)
    expected = placement.act(p_offset) + d
    assert np.allclose(estimate_object_position(placement, p_offset, d), expected)
    assert np.allclose(estimate_object_position(placement.homogeneous, p_offset, d), expected)


def test_joint_rates_from_twist_realise_the_twist(rng: np.random.Generator) -> None:
    n = 12
    B = rng.standard_normal((n, n))
    M = B @ B.T + n * np.eye(n)
    J = rng.standard_normal((6, n))
    twist = rng.standard_normal(6)
    rates = joint_rates_from_twist(M, J, twist)
    assert np.allclose(J @ rates, twist, atol=1e-10), "J J^# twist ≠ twist (eq. 37)"


def _problem(rng: np.random.Generator, n: int = 9) -> tuple[np.ndarray, np.ndarray]:
    B = rng.standard_normal((n, n))
    return B @ B.T + n * np.eye(n), rng.standard_normal((3, n))


def test_tau_hybrid_is_eq55(rng: np.random.Generator) -> None:
    M, J = _problem(rng)
    error, rate = np.array([0.05, -0.02, 0.03]), np.array([0.01, 0.0, -0.02])
    out = ObjectPositionControl().compute(M, J, error, rate)
    forces = stabilising_force(error, rate, ObjectStabilisationGains())
    taus = [M @ (J[a] * forces[a]) for a in range(3)]  # τ_a = M Jᵀ f_a
    P = [constraint_projector(M, J[a]) for a in range(3)]
    expected = P[0] @ taus[0] + P[1] @ taus[1] + (np.eye(len(M)) - P[2]) @ taus[2]
    assert np.allclose(out.torque, expected), "τ_Hybrid ≠ P_x τ_x + P_y τ_y + (I − P_z) τ_z"
    plain = ObjectPositionControl(mass_weighted=False).compute(M, J, error, rate)
    assert np.allclose(plain.axis_torques[0], J[0] * forces[0]), "plain mapping ≠ Jᵀ f"


def test_eq55_literal_cancels_the_x_acceleration_of_cj(rng: np.random.Generator) -> None:
    """The documented inconsistency: P_x τ_x gives C_j no x acceleration; (I − P_x) keeps it."""
    M, J = _problem(rng)
    error = np.array([0.1, 0.0, 0.0])
    paper = ObjectPositionControl().compute(M, J, error, np.zeros(3))
    assert abs(J[0] @ np.linalg.solve(M, paper.torque)) < 1e-10
    constraint = ObjectPositionControl(axis_subspaces=("constraint",) * 3)
    out = constraint.compute(M, J, error, np.zeros(3))
    acceleration = J[0] @ np.linalg.solve(M, out.torque)
    unprojected = J[0] @ np.linalg.solve(M, out.axis_torques[0])
    assert acceleration == pytest.approx(unprojected, rel=1e-10)
    assert acceleration > 0.0, "the x force must accelerate C_j towards +x"


def test_object_control_rejects_bad_input() -> None:
    with pytest.raises(InvalidParameterError, match="axis_subspaces"):
        object_params(axis_subspaces=("motion", "motion"))
    with pytest.raises(InvalidParameterError, match=r"object\.kp2"):
        ObjectStabilisationGains(kp2=(1.0, -1.0, 1.0))
    with pytest.raises(InvalidParameterError, match="J_linear"):
        ObjectPositionControl().compute(np.eye(4), np.ones((2, 4)), np.zeros(3), np.zeros(3))
