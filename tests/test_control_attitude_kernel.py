"""The compiled attitude PD equals :meth:`AttitudePD.torque_and_error` (1e-12, seeded)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control.attitude import AttitudePD
from hrsm.control.attitude_kernel import attitude_pd_kernel
from hrsm.control.gains import AttitudeGains
from hrsm.control.paper_config import AttitudeConfig
from hrsm.control.terms import BaseAttitudeTerm

TOLERANCE = 1e-12


def _pin(quaternion: np.ndarray) -> pin.Quaternion:
    x, y, z, w = quaternion.tolist()
    return pin.Quaternion(w, x, y, z)


def _quaternion(axis: np.ndarray, angle: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    return np.append(math.sin(0.5 * angle) * axis, math.cos(0.5 * angle))


@pytest.mark.parametrize("target_angle", [0.0, 0.3])
def test_compiled_attitude_pd_equals_the_array_form(target_angle: float) -> None:
    rng = np.random.default_rng(21)
    target = _quaternion(np.array([0.2, -0.5, 1.0]), target_angle)
    pd = AttitudePD(AttitudeGains(kp=(3000.0, 2000.0, 1000.0), kd=(300.0, 200.0, 100.0)), target)
    kp, kd = np.asarray(pd.kp, dtype=float), np.asarray(pd.kd, dtype=float)
    angles = [0.0, 1e-9, 1e-6, 1e-4 * 0.99, 1e-4 * 1.01, 1e-3, 0.05, 0.5, 2.0, 2.49]
    checked = 0
    for angle in angles:
        for _ in range(4):
            relative = _quaternion(rng.standard_normal(3), angle)
            # q_B = q_d ⊗ relative⁻¹: the error rotation has the chosen angle
            product = _pin(target) * _pin(relative).conjugate()
            quaternion = np.array([product.x, product.y, product.z, product.w])
            quaternion *= 1.0 + 1e-8 * rng.standard_normal()  # renormalised by both
            rate = 0.1 * rng.standard_normal(3)
            error, torque = np.empty(3), np.empty(3)
            assert attitude_pd_kernel(quaternion, pd._target_matrix, kp, kd, rate, error, torque)
            expected_torque, expected_error = pd.torque_and_error(quaternion, rate)
            assert np.max(np.abs(error - expected_error)) <= TOLERANCE
            assert np.max(np.abs(torque - expected_torque)) <= TOLERANCE * 3000.0
            assert abs(np.linalg.norm(expected_error) - angle) < 1e-6
            checked += 1
    assert checked == 4 * len(angles)


def test_the_kernel_declines_towards_pi_and_on_bad_input() -> None:
    pd = AttitudePD()
    kp, kd = np.asarray(pd.kp, dtype=float), np.asarray(pd.kd, dtype=float)
    out = np.empty(3), np.empty(3)
    for quaternion, rate in [
        (_quaternion(np.array([0.0, 0.0, 1.0]), 2.51), np.zeros(3)),
        (_quaternion(np.array([0.0, 0.0, 1.0]), math.pi - 1e-3), np.zeros(3)),
        (np.array([0.0, 0.0, 0.0, 1.1]), np.zeros(3)),
        (np.array([0.0, 0.0, np.nan, 1.0]), np.zeros(3)),
        (np.array([0.0, 0.0, 0.0, 1.0]), np.array([0.0, np.inf, 0.0])),
    ]:
        assert not attitude_pd_kernel(quaternion, pd._target_matrix, kp, kd, rate, *out)


def test_the_term_falls_back_to_the_array_form_near_pi() -> None:
    from hrsm.sim import Measurement

    config = AttitudeConfig()
    term = BaseAttitudeTerm(config, attitude_base=True)
    assert term.compiled
    for angle in (0.2, math.pi - 1e-3):
        quaternion = _quaternion(np.array([1.0, 1.0, 0.0]), angle)
        measurement = Measurement(
            time=0.0,
            arm_q=np.zeros(1),
            arm_v=np.zeros(1),
            joint_angles=np.zeros(1),
            joint_rates=np.zeros(1),
            base_quaternion=quaternion,
            base_rate=np.array([0.1, 0.0, -0.2]),
            object_pose=None,
            object_twist=None,
            sensor_links=np.zeros(0, dtype=int),
            sensor_forces=np.zeros(0),
        )
        torque = term.torque(None, measurement)
        expected, error = AttitudePD(config.gains, config.target, config.error).torque_and_error(
            quaternion, measurement.base_rate
        )
        assert np.max(np.abs(torque - expected)) <= TOLERANCE * 3000.0
        np.testing.assert_allclose(term.signals()["attitude_error"], error, rtol=0, atol=1e-12)
