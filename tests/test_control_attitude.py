"""Base attitude PD (eqs. 62-63) on a free rigid body governed by Euler's equation."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control import AttitudeGains
from hrsm.control.attitude import attitude_error
from hrsm.errors import InvalidParameterError, InvalidStateError
from tests.reference.attitude import AttitudePD


def _xyzw(rotation: np.ndarray) -> np.ndarray:
    return np.asarray(pin.Quaternion(rotation).coeffs())  # Eigen coeffs are [x, y, z, w]


def test_attitude_error_is_the_rotation_vector_in_the_base_frame(
    rng: np.random.Generator,
) -> None:
    R = pin.exp3(rng.standard_normal(3))
    delta = np.array([0.1, -0.2, 0.3])
    target = R @ pin.exp3(delta)  # the target is `delta` away, expressed in the base frame
    error = attitude_error(_xyzw(R), _xyzw(target))
    assert np.allclose(error, delta, atol=1e-12), f"e_A = {error}, expected {delta}"
    quaternion_error = attitude_error(_xyzw(R), _xyzw(target), kind="quaternion")
    assert np.allclose(quaternion_error, delta, atol=5e-3), "quaternion error ≉ rotation vector"
    flipped = -_xyzw(target)  # the same attitude, the other hemisphere
    assert np.allclose(attitude_error(_xyzw(R), flipped, kind="quaternion"), quaternion_error)


@pytest.mark.parametrize("kind", ["rotation_vector", "quaternion"])
def test_pd_brings_a_free_rigid_body_to_its_target(rng: np.random.Generator, kind: str) -> None:
    inertia = np.diag([100.0, 130.0, 80.0])  # asymmetric, so ω × H matters
    target_rotation = pin.exp3(np.array([0.3, -0.2, 0.5]))
    pd = AttitudePD(AttitudeGains(), target=_xyzw(target_rotation), error=kind)
    R = pin.exp3(rng.standard_normal(3) * 0.8)
    omega = rng.standard_normal(3) * 0.1
    dt = 1e-3
    for _ in range(30000):  # 30 s of dH/dt = U − ω × H (62), in the body frame
        U = pd.compute(_xyzw(R), omega)
        omega = omega + dt * np.linalg.solve(inertia, U - np.cross(omega, inertia @ omega))
        R = R @ pin.exp3(omega * dt)
    angle = np.linalg.norm(pin.log3(R.T @ target_rotation))
    assert angle < 1e-4, f"attitude error {angle:.3g} rad after 30 s"
    assert np.linalg.norm(omega) < 1e-4, "the body still turns"


def test_attitude_pd_rejects_bad_input() -> None:
    with pytest.raises(InvalidParameterError, match=r"attitude\.kd"):
        AttitudeGains(kd=(1.0, 0.0, 1.0))
    with pytest.raises(InvalidParameterError, match="target"):
        AttitudePD(target=(0.0, 0.0, 0.0, 2.0))
    with pytest.raises(InvalidParameterError, match="error"):
        AttitudePD(error="euler")
    with pytest.raises(InvalidStateError, match="rate"):
        AttitudePD().compute((0.0, 0.0, 0.0, 1.0), (0.0, 0.0))


@pytest.mark.parametrize("kind", ["rotation_vector", "quaternion"])
def test_torque_and_error_is_compute_and_its_error(rng: np.random.Generator, kind: str) -> None:
    target = _xyzw(pin.exp3(rng.standard_normal(3) * 0.4))
    pd = AttitudePD(AttitudeGains((200.0, 300.0, 400.0), (50.0, 60.0, 70.0)), target, kind)
    quaternion = _xyzw(pin.exp3(rng.standard_normal(3) * 0.7))
    rate = rng.standard_normal(3)
    torque, error = pd.torque_and_error(quaternion, rate)
    assert np.array_equal(torque, pd.compute(quaternion, rate))
    assert np.allclose(error, attitude_error(quaternion, target, kind), rtol=0.0, atol=1e-15)
    assert np.allclose(torque, pd.kp * error - pd.kd * rate, atol=1e-12)
