"""The integrators besides RK4: conservation in free motion, their order, and the simulator.

Free motion of the attitude-free arm of scenario 2 (no gravity, no torque) conserves kinetic
energy and the angular momentum about the base's fixed centre. Tolerances, over 2 s from a
seeded random state (0.5 rad/s joint rates):

    * Heun (RK2): final relative energy and angular-momentum errors < 1e-4 at dt = 2 ms
      (measured 2.9e-5, 2.5e-5); the largest energy error over the run < 1e-3 (5.3e-4),
      divided by ~4 when dt is halved (between 3.5 and 4.5: order 2);
    * semi-implicit (symplectic) Euler: the largest relative energy error < 5e-2 at
      dt = 1 ms (measured 3.8e-2), divided by ~2 when dt is halved (between 1.5 and 3: order
      1); it does not drift secularly: the largest error over 2 s is below twice that over
      the first 0.5 s (1.6 times); angular momentum < 2e-2 (1.4e-2).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.contact import ContactModel
from hrsm.control import ZeroTorqueController
from hrsm.errors import InvalidParameterError
from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.sim import (
    ConfigurationRate,
    SimulationConfig,
    Simulator,
    heun_step,
    integrator_step,
    semi_implicit_euler_step,
)


def _angular_momentum_about_pivot(robot: Robot, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    pin.computeCentroidalMomentum(robot.model, robot.data, q, v)
    momentum = robot.data.hg
    return momentum.angular + np.cross(robot.data.com[0], momentum.linear)


@pytest.fixture(scope="module")
def free_arm():
    robot = Robot.paper(2, "attitude")
    rng = np.random.default_rng(9)
    q0 = robot.random_configuration(rng, angle_range=0.6)
    v0 = 0.5 * rng.standard_normal(robot.nv)
    return robot, q0, v0


def _errors(robot, q0, v0, step, dt: float, duration: float) -> tuple[float, float, float]:
    """Largest relative energy error, final relative energy and momentum errors."""
    rate = ConfigurationRate(robot.model)
    zero = np.zeros(robot.nv)

    def acceleration(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.aba(robot.model, robot.data, q, v, zero).copy()

    energy0 = pin.computeKineticEnergy(robot.model, robot.data, q0, v0)
    momentum0 = _angular_momentum_about_pivot(robot, q0, v0)
    q, v = q0.copy(), v0.copy()
    largest = 0.0
    for _ in range(round(duration / dt)):
        q, v = step(rate, q, v, acceleration, dt)
        energy = pin.computeKineticEnergy(robot.model, robot.data, q, v)
        largest = max(largest, abs(energy - energy0) / energy0)
    momentum = _angular_momentum_about_pivot(robot, q, v)
    return (
        largest,
        abs(energy - energy0) / energy0,
        float(np.linalg.norm(momentum - momentum0) / np.linalg.norm(momentum0)),
    )


def test_heun_conserves_at_second_order(free_arm) -> None:
    robot, q0, v0 = free_arm
    coarse = _errors(robot, q0, v0, heun_step, dt=4e-3, duration=2.0)
    fine = _errors(robot, q0, v0, heun_step, dt=2e-3, duration=2.0)
    for name, f in zip(("energy", "angular momentum"), fine[1:], strict=True):
        assert f < 1e-4, f"Heun {name}: relative drift {f:.3g} over 2 s at dt = 2 ms"
    assert fine[0] < 1e-3, f"Heun: largest energy error {fine[0]:.3g} at dt = 2 ms"
    ratio = coarse[0] / fine[0]
    assert 3.5 < ratio < 4.5, f"Heun: halving dt divides the energy error by {ratio:.3g}"


def test_semi_implicit_euler_bounded_energy_error_at_first_order(free_arm) -> None:
    robot, q0, v0 = free_arm
    coarse = _errors(robot, q0, v0, semi_implicit_euler_step, dt=2e-3, duration=2.0)
    fine = _errors(robot, q0, v0, semi_implicit_euler_step, dt=1e-3, duration=2.0)
    early = _errors(robot, q0, v0, semi_implicit_euler_step, dt=1e-3, duration=0.5)
    assert fine[0] < 5e-2, f"energy error {fine[0]:.3g} at dt = 1 ms"
    ratio = coarse[0] / fine[0]
    assert 1.5 < ratio < 3.0, f"halving dt divides the energy error by {ratio:.3g}, not ~2"
    assert fine[0] <= 2.0 * early[0], "the energy error grows secularly (not symplectic)"
    assert fine[2] < 2e-2, f"angular momentum drift {fine[2]:.3g} at dt = 1 ms"


def test_unknown_integrator_is_named() -> None:
    with pytest.raises(InvalidParameterError, match="integrator"):
        integrator_step("leapfrog")


@pytest.mark.parametrize(("name", "tolerance"), [("heun", 1e-6), ("semi_implicit_euler", 1e-4)])
def test_simulator_scheme_keeps_object_impulse_equal_to_momentum(
    name: str, tolerance: float
) -> None:
    """Through impacts, the object's momentum changes by the stage-weighted contact impulse.

    To the scheme's accuracy: the world momentum m R v_body is updated in the body frame, so
    the first-order Euler matches the impulse to 1e-4 of the change (measured 1.5e-5),
    Heun to 1e-6 (as RK4 in tests/test_sim_contact.py).
    """
    robot = Robot.paper(2, "attitude")
    cylinder = Cylinder("object", 0.2, 0.8, center=(-0.27, 0.6 + 0.2 * 19.5, 0.0))
    world = World(robot, free_object=FreeObject(cylinder, mass=100.0))
    q0 = world.initial_configuration(robot.neutral())
    v0 = np.zeros(world.nv)
    v0[robot.v_indices([14])] = 0.3
    config = SimulationConfig(dt_sim=2.5e-4, integrator=name)
    simulator = Simulator(world, ZeroTorqueController(24), config, ContactModel(world))
    log = simulator.run(q0, v0, duration=0.6, progress=False).log
    momentum = np.array(
        [
            world.free_object.mass * pin.XYZQUATToSE3(pose).rotation @ twist[:3]
            for pose, twist in zip(log["object_pose"], log["object_velocity"], strict=True)
        ]
    )
    change = momentum - momentum[0]
    assert np.linalg.norm(change[-1]) > 0.1, "the arm should have hit the object"
    np.testing.assert_allclose(
        change, log["object_contact_impulse"], atol=tolerance * np.abs(change).max()
    )
