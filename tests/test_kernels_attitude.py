"""The compiled attitude step equals its numpy reference (1e-12, seeded states)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control.attitude import AttitudeWork, attitude_params, attitude_step
from hrsm.control.gains import AttitudeGains
from hrsm.control.paper_config import AttitudeConfig
from hrsm.control.terms import BaseAttitudeTerm
from hrsm.errors import InvalidStateError
from hrsm.jit import as_struct
from hrsm.sim import Measurement
from tests.reference import attitude as reference

TOLERANCE = 1e-12
GAINS = AttitudeGains(kp=(3000.0, 2000.0, 1000.0), kd=(300.0, 200.0, 100.0))


def _pin(quaternion: np.ndarray) -> pin.Quaternion:
    x, y, z, w = quaternion.tolist()
    return pin.Quaternion(w, x, y, z)


def _quaternion(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    return np.append(math.sin(0.5 * angle) * axis, math.cos(0.5 * angle))


def _states(target: np.ndarray, angles, seed: int):
    rng = np.random.default_rng(seed)
    for angle in angles:
        for _ in range(4):
            relative = _quaternion(rng.standard_normal(3), angle)
            product = _pin(target) * _pin(relative).conjugate()  # error rotation of ``angle``
            quaternion = np.array([product.x, product.y, product.z, product.w])
            quaternion *= 1.0 + 1e-8 * rng.standard_normal()  # renormalised by both
            yield angle, quaternion, 0.1 * rng.standard_normal(3)


def _both(params, quaternion, rate):
    works = AttitudeWork(np.zeros(3), np.zeros(3)), AttitudeWork(np.zeros(3), np.zeros(3))
    status = attitude_step(as_struct(params), as_struct(works[0]), quaternion, rate)
    assert status == reference.attitude_step(params, works[1], quaternion, rate)
    return status, works


@pytest.mark.parametrize("error", ["rotation_vector", "quaternion"])
@pytest.mark.parametrize("target_angle", [0.0, 0.3])
def test_attitude_step_equals_the_reference(error: str, target_angle: float) -> None:
    target = _quaternion(np.array([0.2, -0.5, 1.0]), target_angle)
    params = attitude_params(GAINS, target, error)
    angles = [0.0, 1e-9, 1e-6, 1e-4 * 0.99, 1e-4 * 1.01, 1e-3, 0.05, 0.5, 2.0, 2.49]
    for angle, quaternion, rate in _states(target, angles, seed=21):
        status, (work, expected) = _both(params, quaternion, rate)
        assert status == 0
        assert np.max(np.abs(work.error - expected.error)) <= TOLERANCE
        assert np.max(np.abs(work.torque - expected.torque)) <= TOLERANCE * 3000.0
        if error == "rotation_vector":
            assert abs(np.linalg.norm(work.error) - angle) < 1e-6


def test_rotation_vector_towards_pi_is_pinocchios_log3() -> None:
    """Past 2.5 rad both lose digits (θ / sin θ); the branch at π is Pinocchio's."""
    params = attitude_params(GAINS)
    target = np.array([0.0, 0.0, 0.0, 1.0])
    for angle, quaternion, rate in _states(target, [2.8, math.pi - 1e-3, math.pi - 1e-7], 5):
        status, (work, expected) = _both(params, quaternion, rate)
        assert status == 0
        assert np.max(np.abs(work.error - expected.error)) <= 1e-7
        assert abs(np.linalg.norm(work.error) - angle) < 1e-6


def test_bad_input_gives_its_status_and_the_term_raises() -> None:
    params = attitude_params()
    for quaternion, rate, status in [
        (np.array([0.0, 0.0, 0.0, 1.1]), np.zeros(3), 1),
        (np.array([0.0, 0.0, np.nan, 1.0]), np.zeros(3), 1),
        (np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, np.inf, 0.0]), 2),
    ]:
        assert _both(params, quaternion, rate)[0] == status
        term = BaseAttitudeTerm(AttitudeConfig(), attitude_base=True)
        measurement = Measurement(
            time=0.0,
            arm_q=np.zeros(1),
            arm_v=np.zeros(1),
            joint_angles=np.zeros(1),
            joint_rates=np.zeros(1),
            base_quaternion=quaternion,
            base_rate=rate,
            object_pose=None,
            object_twist=None,
            sensor_links=np.zeros(0, dtype=int),
            sensor_forces=np.zeros(0),
        )
        with pytest.raises(InvalidStateError, match="quaternion" if status == 1 else "rate"):
            term.torque(None, measurement)
