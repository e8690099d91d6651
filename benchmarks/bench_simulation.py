"""Simulation: one physics step with ~5 touching pairs, against the C++ floor and MuJoCo.

The setting: scenario 1's arm (fixed base) with joints 7–10 bent so that links 6–10 rest on
a 0.25 m truss with 1 mm penetration (5 touching pairs, 276 link-link and 24 link-truss pairs
tested). Measured in the same run:

    * hrsm's physics step (RK4: four contact evaluations and four ABA calls), in the steady
      state of a run (see :func:`run`);
    * the C++ floor: four × (``pin.aba`` + ``pin.computeDistances`` over all pairs), the
      work an RK4 step cannot avoid, called straight from Python;
    * MuJoCo's ``mj_step`` on the same chain loaded from ``urdf/`` with the same truss
      added, at the same configuration and dt (0.5 ms), with RK4 and with MuJoCo's default
      ``implicitfast``;
    * the real-time factor of a closed-loop run (joint PD holding the wrap, contacts on).
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any

import numpy as np
import pinocchio as pin

from hrsm.contact import ContactModel
from hrsm.control import JointPDController
from hrsm.model import Robot, paper_urdf_path
from hrsm.model.world import Cylinder, World
from hrsm.scenarios.wrapping import wrap_bend_angle, wrap_center_world, wrap_inradius
from hrsm.sim import SimulationConfig, Simulator

TRUSS_RADIUS = 0.25
PENETRATION = 1e-3


def wrapped_world() -> tuple[World, np.ndarray]:
    """Scenario 1's arm resting on a truss with links 6–10, and that configuration (world q)."""
    robot = Robot.paper(1, "fixed")
    radius = robot.arm.link.capsule_radius
    length = robot.arm.link.length
    bend = wrap_bend_angle(length, TRUSS_RADIUS, radius)
    angles = np.zeros(robot.n_links)
    angles[6:10] = bend  # joints 7..10
    q = robot.configuration(angles)
    center = wrap_center_world(robot, q, 8, wrap_inradius(length, bend))
    truss = Cylinder("truss", TRUSS_RADIUS + PENETRATION, 1.0, center=tuple(center))
    world = World(robot, [truss])
    return world, world.initial_configuration(q)


def _mujoco_step(world: World, q: np.ndarray, integrator: str = "RK4") -> tuple[Any, int] | None:
    """MuJoCo's step on the same arm and truss, with ``integrator`` ("RK4", "IMPLICITFAST")."""
    try:
        import mujoco
    except ImportError:
        return None
    spec = mujoco.MjSpec.from_file(str(paper_urdf_path(1)))
    spec.option.timestep = 5e-4
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    spec.option.gravity = [0.0, 0.0, 0.0]
    truss = world.obstacles[0]
    geom = spec.worldbody.add_geom()
    geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    geom.size = [truss.radius, 0.5 * truss.length, 0.0]
    geom.pos = list(truss.center)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:] = q[: model.nq]
    mujoco.mj_forward(model, data)
    contacts = int(data.ncon)

    def step() -> None:
        data.qpos[:] = q[: model.nq]
        data.qvel[:] = 0.0
        mujoco.mj_step(model, data)

    return step, contacts


def interleaved(functions: dict[str, Callable[[], Any]], repeats: int) -> dict[str, list[float]]:
    """Per-call times [µs] of each function over ``repeats`` rounds of one batch each.

    The batches of every function alternate within each round, so a ratio taken round by
    round compares calls made under the same load (the machine may be shared).
    """
    numbers = {}
    for name, function in functions.items():
        for _ in range(3):
            function()
        start, count = time.perf_counter(), 0
        while time.perf_counter() - start < 0.01:
            function()
            count += 1
        numbers[name] = max(count, 1)
    per_call: dict[str, list[float]] = {name: [] for name in functions}
    for _ in range(repeats):
        for name, function in functions.items():
            number = numbers[name]
            start = time.perf_counter()
            for _ in range(number):
                function()
            per_call[name].append((time.perf_counter() - start) / number * 1e6)
    return per_call


def _timing(samples: list[float]) -> dict[str, float]:
    return {
        "median_us": statistics.median(samples),
        "min_us": min(samples),
        "max_us": max(samples),
        "repeats": len(samples),
    }


def _ratio(numerator: list[float], denominator: list[float]) -> float:
    """Median over rounds of the round's ratio (interleaved batches)."""
    return statistics.median(a / b for a, b in zip(numerator, denominator, strict=True))


def run(quick: bool = False) -> dict[str, Any]:
    """Time the step, the floor and MuJoCo, interleaved; measure a closed-loop real-time factor.

    The step is timed in the steady state of a run: each call is one :meth:`Simulator.step`
    from the wrap at rest, after which the state is written back into the arrays ``step``
    returns (so the next step evaluates the contacts at the same state anew, as MuJoCo's
    case resets ``qpos``/``qvel``). A full ``reset`` per call would also time the sensors'
    random generator and the first evaluation's cold caches, which a run does not pay.
    """
    repeats = 7 if quick else 21
    world, q = wrapped_world()
    contact = ContactModel(world)
    evaluation = contact.evaluate(q, np.zeros(world.nv))
    touching = len(evaluation.contacts)
    robot = world.robot
    target = q[robot.joint_q_indices]
    inertia = np.diag(robot.mass_matrix(target))
    controller = JointPDController(target, kp=4.0 * inertia, kd=4.0 * inertia)
    simulator = Simulator(world, controller, SimulationConfig(), contact_model=contact)
    simulator.reset(q)

    def physics_step() -> None:
        state_q, state_v = simulator.step()
        state_q[:] = q
        state_v[:] = 0.0

    model, data = world.model, world.data
    geometry_model, geometry_data = world.geometry_model, world.geometry_data
    v = np.zeros(world.nv)
    tau = np.zeros(world.nv)

    def cpp_floor() -> None:
        for _ in range(4):
            pin.computeDistances(model, data, geometry_model, geometry_data, q)
            pin.aba(model, data, q, v, tau)

    functions: dict[str, Callable[[], Any]] = {"step": physics_step, "floor": cpp_floor}
    contacts = None
    for integrator, key in (("RK4", "mujoco_step"), ("IMPLICITFAST", "mujoco_implicitfast_step")):
        mujoco_case = _mujoco_step(world, q, integrator)
        if mujoco_case is not None:
            functions[key], contacts = mujoco_case
    samples = interleaved(functions, repeats)
    step = _timing(samples["step"])
    result: dict[str, Any] = {
        "touching_pairs": touching,
        "pairs": len(geometry_model.collisionPairs),
        "physics_step": step,
        "physics_step_us": step["median_us"],
        "cpp_floor": _timing(samples["floor"]),
        "physics_step_over_cpp_floor": _ratio(samples["step"], samples["floor"]),
        "interleaved_rounds": repeats,
    }
    for key, ratio in (
        ("mujoco_step", "physics_step_over_mujoco"),
        ("mujoco_implicitfast_step", "physics_step_over_mujoco_implicitfast"),
    ):
        if key in samples:
            result[key] = _timing(samples[key])
            result["mujoco_contacts"] = contacts
            result[ratio] = _ratio(samples["step"], samples[key])
    duration = 1.0 if quick else 10.0
    closed_loop = simulator.run(q, duration=duration, progress=False)
    result["closed_loop_duration_s"] = duration
    result["closed_loop_realtime_factor"] = closed_loop.info["realtime_factor"]
    return result


def table(result: dict[str, Any]) -> list[str]:
    """Markdown rows."""
    rows = [
        f"Arm on a truss: {result['touching_pairs']} touching pairs of {result['pairs']}.",
        "",
        "| case | median [µs] (min–max) | ratio |",
        "| --- | --- | --- |",
    ]
    step = result["physics_step"]
    rows.append(
        f"| hrsm physics step (RK4, 4 contact evaluations) | {result['physics_step_us']:.1f} "
        f"({step['min_us']:.1f}–{step['max_us']:.1f}) | 1 |"
    )
    floor = result["cpp_floor"]
    rows.append(
        f"| C++ floor: 4 × (aba + computeDistances) | {floor['median_us']:.1f} "
        f"({floor['min_us']:.1f}–{floor['max_us']:.1f}) "
        f"| step / floor = {result['physics_step_over_cpp_floor']:.2f} |"
    )
    if "mujoco_step" in result:
        mj = result["mujoco_step"]
        rows.append(
            f"| MuJoCo mj_step (RK4, {result['mujoco_contacts']} contacts) | "
            f"{mj['median_us']:.1f} ({mj['min_us']:.1f}–{mj['max_us']:.1f}) "
            f"| step / MuJoCo = {result['physics_step_over_mujoco']:.2f} |"
        )
    if "mujoco_implicitfast_step" in result:
        mj = result["mujoco_implicitfast_step"]
        rows.append(
            f"| MuJoCo mj_step (implicitfast, same dt) | "
            f"{mj['median_us']:.1f} ({mj['min_us']:.1f}–{mj['max_us']:.1f}) "
            f"| step / MuJoCo = {result['physics_step_over_mujoco_implicitfast']:.2f} |"
        )
    rows.append("")
    rows.append(
        f"Ratios: median over {result['interleaved_rounds']} rounds of interleaved batches "
        "(each round times every case under the same load)."
    )
    rows.append("")
    rows.append(
        f"Closed loop (joint PD holding the wrap, contacts on, "
        f"{result['closed_loop_duration_s']:g} s): real-time factor "
        f"{result['closed_loop_realtime_factor']:.2f}."
    )
    return rows


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """``python -m benchmarks.bench_simulation [--quick] [--json]``: this suite alone.

    Prints the markdown table (or the JSON result with ``--json``); writes nothing.
    """
    import argparse
    import json

    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_simulation")
    parser.add_argument("--quick", action="store_true", help="fewer repeats, 1 s closed loop")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    args = parser.parse_args(argv)
    result = run(quick=args.quick)
    print(json.dumps(result, indent=1) if args.json else "\n".join(table(result)))
    return result


if __name__ == "__main__":
    main()
