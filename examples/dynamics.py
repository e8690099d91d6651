"""The paper's arm in Pinocchio (CRBA, ABA, a Jacobian) against the Kane's-method reference.

Shows: load the robot of the paper's scenario 2 (24 links on an attitude-free base, the
committed URDF), compute at random states the mass matrix M(q) by CRBA, the forward
dynamics M⁻¹(τ − h) by ABA and the tip's point Jacobian, and the same three by the plain
numpy Kane's method of ``hrsm.kane`` (paper eqs. (4)-(7), built from the paper's tables,
not from the URDF).

Prints: the largest relative difference of each quantity between the two, and the median
wall time of each computation (Pinocchio in µs, called through ``Robot`` with its input
checks; Kane in ms). Exits with code 1 if they disagree beyond 1e-9.

Run: ``python examples/dynamics.py [--quick]`` (or ``HRSM_EXAMPLES_QUICK=1``).
"""

import argparse
import os
import sys
import time

import numpy as np
import pinocchio as pin

from hrsm import Robot, kane

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--quick", action="store_true", help="seconds (or HRSM_EXAMPLES_QUICK=1)")
quick = parser.parse_args().quick or os.environ.get("HRSM_EXAMPLES_QUICK") == "1"
n_states, repeats = (2, 3) if quick else (20, 20)

robot = Robot.paper(2)
chain = kane.KaneChain.from_arm(robot.arm, robot.base_motion)
# the tip frame hangs on joint n, whose frame is Kane's body n
tip_in_last_link = robot.model.frames[robot.tip_frame_id].placement.translation.copy()
print(robot)


def tip_jacobian(q: np.ndarray) -> np.ndarray:
    """Pinocchio's point Jacobian of the tip, world-aligned axes, shape (3, nv)."""
    J = pin.computeFrameJacobian(
        robot.model, robot.data, q, robot.tip_frame_id, pin.LOCAL_WORLD_ALIGNED
    )
    return J[:3]


pairs = {  # name: (Pinocchio, Kane), each a function of (q, v, tau)
    "M (CRBA)": (
        lambda q, v, tau: robot.mass_matrix(q),
        lambda q, v, tau: kane.mass_matrix(chain, q),
    ),
    "ABA": (
        lambda q, v, tau: robot.forward_dynamics(q, v, tau),
        lambda q, v, tau: kane.forward_dynamics(chain, q, v, tau),
    ),
    "tip Jacobian": (
        lambda q, v, tau: tip_jacobian(q),
        lambda q, v, tau: kane.partial_velocities(chain, q, robot.n_links, tip_in_last_link),
    ),
}
rng = np.random.default_rng(0)
states = [
    (robot.random_configuration(rng), rng.normal(size=robot.nv), rng.normal(size=robot.nv))
    for _ in range(n_states)
]
worst_overall = 0.0
print(f"{'quantity':14s} {'max rel. diff':>14s} {'Pinocchio':>11s} {'Kane':>10s}")
for name, (fast, reference) in pairs.items():
    worst = max(
        np.linalg.norm(fast(*s) - reference(*s)) / np.linalg.norm(reference(*s)) for s in states
    )
    worst_overall = max(worst_overall, worst)
    times = []
    for function in (fast, reference):
        function(*states[0])  # warm-up
        samples = []
        for _ in range(repeats):
            start = time.perf_counter()
            function(*states[0])
            samples.append(time.perf_counter() - start)
        times.append(float(np.median(samples)))
    print(f"{name:14s} {worst:14.2e} {times[0] * 1e6:8.1f} µs {times[1] * 1e3:7.2f} ms")
agree = worst_overall < 1e-9
print(f"Pinocchio and Kane {'agree' if agree else 'DISAGREE'} to {worst_overall:.1e}")
sys.exit(0 if agree else 1)
