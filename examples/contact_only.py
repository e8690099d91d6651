"""One link capsule thrown at the truss: the Flores contact law's restitution against Cr.

Shows: the contact model alone (``hrsm.contact.ContactModel``: coal distances, the Flores
normal force of paper eqs. (9)-(10), Stribeck friction) in the simulator, with no
controller: one paper link on a fixed pivot swings at 0.5 m/s onto a 0.25 m truss
cylinder parallel to its joint axis, lands across it and rebounds. For each coefficient
of restitution Cr (``ContactMaterial.restitution``) the measured restitution is the ratio of
the link's rates after and before the impact (the pivot makes the contact point's normal
speed proportional to the rate), with friction off, so that the normal law acts alone, and
with Table 3's friction (the link's surface also slides on the truss and loses more).

Prints: one row per Cr: the measured restitution without friction, its relative difference
to Cr, the peak normal force and the contact's duration; the measured restitution with
friction. (Measured: within 1 % of Cr for Cr >= 0.9, 3 % below at 0.7, 15 % below at 0.3.)

Run: ``python examples/contact_only.py [--quick]`` (or ``HRSM_EXAMPLES_QUICK=1``).
"""

import argparse
import dataclasses
import os

import numpy as np

from hrsm import Robot, chain_arm
from hrsm.contact import ContactModel
from hrsm.control import ZeroTorqueController
from hrsm.model import Cylinder, World
from hrsm.params import TABLE3_MATERIAL, ContactMaterial
from hrsm.sim import SimulationConfig, Simulator

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--quick", action="store_true", help="seconds (or HRSM_EXAMPLES_QUICK=1)")
quick = parser.parse_args().quick or os.environ.get("HRSM_EXAMPLES_QUICK") == "1"
restitutions = (0.5, 0.9) if quick else (0.3, 0.5, 0.7, 0.9, 1.0)

robot = Robot.from_params(chain_arm(1, "x"), "fixed")  # joint 1 turns about x at (0, 0.6, 0)
link = robot.arm.link
arm_point = 0.8 * link.length  # where the capsule meets the truss, from the pivot [m]
radius, gap, speed = 0.25, 0.005, 0.5  # truss radius, initial gap [m], approach speed [m/s]
truss = Cylinder(
    "truss", radius, 1.0, (0.0, 0.6 + arm_point, -(link.capsule_radius + radius + gap)), (1, 0, 0)
)
world = World(robot, obstacles=[truss])
q0 = world.initial_configuration(robot.neutral())
v0 = np.array([-speed / arm_point])  # turning about +x by a negative rate moves the link to -z


def bounce(material: ContactMaterial) -> tuple[float, float, float]:
    """(restitution, peak normal force [N], contact duration [s]) of one throw."""
    contact_model = ContactModel(world, material)
    config = SimulationConfig(log_dt=5e-4)  # every physics step
    simulator = Simulator(world, ZeroTorqueController(1), config, contact_model=contact_model)
    log = simulator.run(q0, v0, duration=0.06, progress=False).log
    touching = log["link_in_contact"][:, 0]
    first = int(np.argmax(touching))  # the first sample in contact, then the first one out
    after = first + int(np.argmax(~touching[first:]))
    if not touching[first] or after == first:
        raise SystemExit(f"{material}: the link must hit the truss and leave it within the run")
    peak = float(log["link_normal_force"][first:after, 0].max())
    return -log["v"][after, 0] / v0[0], peak, log["time"][after] - log["time"][first]


print("Cr      measured (μ = 0)  rel. diff  peak f_n [N]  contact [ms]  measured (Table 3 μ)")
for cr in restitutions:
    frictionless = dataclasses.replace(
        TABLE3_MATERIAL, restitution=cr, static_friction=0.0, dynamic_friction=0.0
    )
    measured, peak, duration = bounce(frictionless)
    with_friction = bounce(dataclasses.replace(TABLE3_MATERIAL, restitution=cr))[0]
    print(
        f"{cr:4.2f} {measured:17.4f} {measured / cr - 1:+10.2%} {peak:13.1f} "
        f"{duration * 1e3:13.1f} {with_friction:21.4f}"
    )
