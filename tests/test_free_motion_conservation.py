"""Free motion of the attitude-free arm: RK4 conserves energy and angular momentum, at 4th order."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.model import Robot
from hrsm.sim import ConfigurationRate, rk4_step


def _angular_momentum_about_pivot(robot: Robot, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """L_O = L_G + c × (m v_G): the pivot is the world origin (the base's fixed centre)."""
    pin.computeCentroidalMomentum(robot.model, robot.data, q, v)
    momentum = robot.data.hg
    return momentum.angular + np.cross(robot.data.com[0], momentum.linear)


def _drifts(robot: Robot, q0: np.ndarray, v0: np.ndarray, dt: float, duration: float):
    rate = ConfigurationRate(robot.model)
    zero = np.zeros(robot.nv)

    def acceleration(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.aba(robot.model, robot.data, q, v, zero).copy()

    energy0 = pin.computeKineticEnergy(robot.model, robot.data, q0, v0)
    momentum0 = _angular_momentum_about_pivot(robot, q0, v0)
    q, v = q0.copy(), v0.copy()
    for _ in range(round(duration / dt)):
        q, v = rk4_step(rate, q, v, acceleration, dt)
    energy = pin.computeKineticEnergy(robot.model, robot.data, q, v)
    momentum = _angular_momentum_about_pivot(robot, q, v)
    return (
        abs(energy - energy0) / energy0,
        float(np.linalg.norm(momentum - momentum0) / np.linalg.norm(momentum0)),
    )


@pytest.mark.parametrize("scenario", [1, 2])
def test_rk4_conserves_and_converges_at_fourth_order(scenario: int) -> None:
    robot = Robot.paper(scenario, "attitude")
    rng = np.random.default_rng(7 + scenario)
    q0 = robot.random_configuration(rng, angle_range=0.6)
    v0 = 0.5 * rng.standard_normal(robot.nv)
    coarse = _drifts(robot, q0, v0, dt=4e-3, duration=2.0)
    fine = _drifts(robot, q0, v0, dt=2e-3, duration=2.0)
    for name, c, f in zip(("kinetic energy", "angular momentum"), coarse, fine, strict=True):
        assert f < 1e-5, f"{name}: relative drift {f:.3g} over 2 s at dt = 2 ms"
        ratio = c / f
        assert 11.0 < ratio < 22.0, f"{name}: halving dt divides the drift by {ratio:.3g}, not ~16"


def test_momentum_is_not_trivially_zero() -> None:
    robot = Robot.paper(2, "attitude")
    rng = np.random.default_rng(3)
    q = robot.random_configuration(rng, 0.6)
    v = rng.standard_normal(robot.nv)
    assert np.linalg.norm(_angular_momentum_about_pivot(robot, q, v)) > 1.0
