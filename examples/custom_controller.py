"""A controller written from scratch against hrsm's contract, holding a pose against a push.

Shows: the contract of ``hrsm.sim`` (a ``Measurement`` in, a ``Command`` out; optional
``signals()``, logged as ``ctrl_*`` channels, and ``summary()``). A joint impedance
τ = M(q) (K (θ_d − θ) − D θ̇) + h(q, θ̇), on the controller's own model of the arm, holds
scenario 1's straight arm (24 links, fixed base) while a free 5 kg cylinder, pushed by a
disturbance wrench on the object (``SimulationConfig.disturbances``), hits link 12.

Writes: ``custom_controller.png`` in the current folder (the joint-error norm and link 12's
contact force over time). Prints the peak and final joint error and the peak contact force.

Run: ``python examples/custom_controller.py [--quick]`` (or ``HRSM_EXAMPLES_QUICK=1``).
"""

import argparse
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from hrsm import Robot
from hrsm.contact import ContactModel
from hrsm.model import Cylinder, FreeObject, World
from hrsm.sim import Command, Disturbance, Measurement, SimulationConfig, Simulator


class JointImpedance:
    """Each joint a unit-inertia spring-damper of ``frequency`` [Hz], critically damped."""

    def __init__(self, robot: Robot, target: np.ndarray, frequency: float) -> None:
        self.robot, self.target = robot, np.asarray(target, dtype=float)  # θ_d [rad]
        omega = 2.0 * np.pi * frequency
        self.stiffness, self.damping = omega**2, 2.0 * omega  # K [1/s²], D [1/s]
        self.error = self.peak_error = 0.0

    def compute(self, measurement: Measurement) -> Command:
        """Joint torques [N m]; none on the (fixed) base."""
        error = self.target - measurement.joint_angles
        self.error = float(np.linalg.norm(error))
        self.peak_error = max(self.peak_error, self.error)
        acceleration = self.stiffness * error - self.damping * measurement.joint_rates
        q, v = measurement.arm_q, measurement.arm_v
        M, h = self.robot.mass_matrix(q), self.robot.bias_forces(q, v)
        return Command.of(M @ acceleration + h)

    def signals(self) -> dict[str, float]:
        """Logged every log period as ``ctrl_error_norm`` [rad]."""
        return {"error_norm": self.error}

    def summary(self) -> dict[str, float]:
        """Counters of the whole run (JSON-able)."""
        return {"peak_error_rad": self.peak_error}


parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--quick", action="store_true", help="seconds (or HRSM_EXAMPLES_QUICK=1)")
quick = parser.parse_args().quick or os.environ.get("HRSM_EXAMPLES_QUICK") == "1"

robot = Robot.paper(1)
link = robot.arm.link
# a 0.1 m cylinder 2 cm off link 12's side; the straight arm leaves (0, 0.6, 0) along +y
center = (link.capsule_radius + 0.1 + 0.02, 0.6 + 11.5 * link.length, 0.0)
world = World(robot, free_object=FreeObject(Cylinder("can", 0.1, 0.4, center), mass=5.0))
push = Disturbance(start=0.05, end=0.15, force=(-50.0, 0.0, 0.0))  # towards the arm [N]
controller = JointImpedance(Robot.paper(1), np.zeros(robot.n_links), frequency=1.0)
simulator = Simulator(
    world, controller, SimulationConfig(disturbances=(push,)), contact_model=ContactModel(world)
)
q0 = world.initial_configuration(robot.neutral())
log = simulator.run(q0, duration=0.6 if quick else 2.0, progress=False).log

print(f"joint error: peak {controller.peak_error:.3f} rad, final {controller.error:.2e} rad")
print(f"peak contact force on link 12: {log['link_normal_force'][:, 11].max():.1f} N")
figure, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(7, 5))
top.plot(log["time"], log["ctrl_error_norm"])
top.set_ylabel("‖θ_d − θ‖ [rad]")
bottom.plot(log["time"], log["link_normal_force"][:, 11])
bottom.axvspan(push.start, push.end, alpha=0.2, label="push on the cylinder")
bottom.set(xlabel="time [s]", ylabel="normal force on link 12 [N]")
bottom.legend()
figure.savefig("custom_controller.png", dpi=100)
print("wrote custom_controller.png")
