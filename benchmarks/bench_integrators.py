"""Integrator work-precision study: error against a fine-step reference versus cost.

Two cases, each run with every integrator of :data:`hrsm.sim.integrator.INTEGRATORS` over a
range of physics steps dt, and compared with RK4 at a much finer step:

    * ``impact_and_rest``: a capsule on the truss: a two-link arm swings its distal link
      onto a 0.25 m truss at ~0.15 m/s, bounces and comes to rest pressed on it under a
      joint PD (1 s, :func:`impact_case`);
    * ``scenario1``: the first ``window`` seconds of scenario 1 with the paper controller,
      as ``hrsm run`` builds it (the wrap closes over 1-8 s).

Errors, against the reference: the contact impulse ∫ Σ f_n dt as the integrator applies it
(each evaluation weighted by its stage's quadrature weight), the peak of Σ f_n over the
accepted states, and the final joint angles (max |q − q_ref| in [rad]). Cost: the number of
contact evaluations (each with one ABA call) per simulated second, s/dt for an s-stage scheme,
which is what the physics' wall time is proportional to (the wall time per simulated second
is recorded too, but on a shared machine it is noisy). A run that diverges (the penetration
stop rule) is reported as such.

Run ``python -m benchmarks.bench_integrators [--quick] [--window S] [--out DIR]``; writes
``integrators.json`` and ``integrators.png`` into DIR (default ``benchmarks/results``).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from hrsm.contact import ContactGeometry, ContactModel
from hrsm.control import JointPDController
from hrsm.errors import SimulationDiverged
from hrsm.model import Robot
from hrsm.model.world import Cylinder, World
from hrsm.params import chain_arm
from hrsm.sim import INTEGRATORS, SimulationConfig, Simulator
from hrsm.sim.integrator import STAGE_WEIGHTS

RESULTS = Path(__file__).resolve().parent / "results"
DTS = (6.25e-5, 1.25e-4, 2.5e-4, 5e-4, 1e-3)
"""Physics steps of the study [s] (each divides the 1 ms control period)."""
REFERENCE_DT = 3.125e-5
"""Step of the RK4 reference [s]."""


def _metered(model: ContactModel) -> list[float]:
    """Record Σ f_n of every evaluation of ``model`` in call order (a list it fills).

    The simulator's calls: ``evaluate_lean`` (each accepted state, stage 1) and
    ``stage_forces`` (the other stages; their f_n from ``stage_normal_forces``).
    """
    totals: list[float] = []
    evaluate_lean, stage_forces = model.evaluate_lean, model.stage_forces

    def metered_lean(*args: Any, **kwargs: Any) -> Any:
        evaluation = evaluate_lean(*args, **kwargs)
        totals.append(float(evaluation.normal_forces.sum()))
        return evaluation

    def metered_stage(*args: Any, **kwargs: Any) -> Any:
        forces = stage_forces(*args, **kwargs)
        totals.append(float(model.stage_normal_forces.sum()))
        return forces

    model.evaluate_lean = metered_lean  # type: ignore[method-assign]
    model.stage_forces = metered_stage  # type: ignore[method-assign]
    return totals


def _measure(
    build: Callable[[str, float], Any],
    integrator: str,
    dt: float,
) -> dict[str, Any]:
    """One run: impulse, peak force, final joint angles, wall time per simulated second."""
    simulator, (q0, v0), duration, contact = build(integrator, dt)
    totals = _metered(contact)
    peak = [0.0]

    def observe(t: float, q: np.ndarray, summary: Any) -> None:
        if summary is not None:
            peak[0] = max(peak[0], float(summary.normal_force.sum()))

    start = time.perf_counter()
    status = "completed"
    try:
        result = simulator.run(q0, v0, duration=duration, progress=False, observer=observe)
    except SimulationDiverged as error:
        status, result = "diverged", error.result
    wall = time.perf_counter() - start
    weights = STAGE_WEIGHTS[integrator]
    stages = len(weights)
    steps = (len(totals) - 1) // stages  # the last evaluation starts a step never taken
    forces = np.array(totals[: steps * stages]).reshape(steps, stages)
    impulse = float(dt * (forces @ np.array(weights)).sum())
    joints = simulator.world.robot.joint_q_indices
    q_final = result.log["q"][-1][joints] if result is not None else None
    simulated = steps * dt
    return {
        "integrator": integrator,
        "dt": dt,
        "status": status,
        "simulated_s": simulated,
        "wall_s": wall,
        "cost_s_per_s": wall / simulated if simulated > 0 else math.inf,
        "evaluations_per_s": stages / dt,
        "impulse_Ns": impulse,
        "peak_force_N": peak[0],
        "q_final": None if q_final is None else q_final.tolist(),
    }


@dataclass(frozen=True)
class ImpactSetup:
    """The impact-and-rest case's world, initial state and joint PD (see :func:`impact_setup`).

    Attributes:
        world: The two-link arm (fixed base, both joints about z) and the truss.
        q0: Initial configuration (world q), shape (world.nq,).
        v0: Initial velocity, shape (world.nv,): joint 1 at ``sweep_rate``.
        target: The PD's joint targets [rad], shape (2,).
        kp: PD stiffness [N m/rad], shape (2,).
        kd: PD damping [N m s/rad], shape (2,).
        sweep_rate: Joint 1's initial rate [rad/s].
        reach: Distance from joint 1 to link 2's middle [m] (impact speed ≈ rate × reach).
    """

    world: World
    q0: np.ndarray
    v0: np.ndarray
    target: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    sweep_rate: float
    reach: float


def impact_setup() -> ImpactSetup:
    """A two-link arm swings its distal capsule onto a truss, hits it and rests pressed on it.

    Both joints turn about z; the truss (radius 0.25 m, axis z) stands 2 cm beside link 2's
    middle, which joint 1 at 0.5 rad/s sweeps into it (~0.15 m/s). A joint PD (ω = 5 rad/s,
    critically damped) holds a target 0.05 rad beyond the contact: the capsule bounces, then
    rests pressed against the truss.
    """
    robot = Robot.from_params(chain_arm(2, "zz"))
    q_arm = robot.configuration(np.zeros(2))
    probe = ContactGeometry(World(robot))
    probe.update(World(robot).initial_configuration(q_arm))
    segment = probe.segment_world(World(robot).link_geometry_ids[1])
    middle = segment.mean(axis=0)
    radius, gap = 0.25, 0.02
    centre = middle + np.array([-1.0, 0.0, 0.0]) * (radius + robot.arm.link.capsule_radius + gap)
    world = World(robot, [Cylinder("truss", radius, 1.0, center=tuple(centre))])
    reach = float(np.linalg.norm(middle[:2] - probe.data.oMi[1].translation[:2]))
    target = np.array([gap / reach + 0.05, 0.0])
    q0 = world.initial_configuration(q_arm)
    v0 = np.zeros(world.nv)
    sweep_rate = 0.5  # [rad/s] joint 1
    v0[0] = sweep_rate
    inertia = np.diag(robot.mass_matrix(robot.configuration(target)))
    return ImpactSetup(world, q0, v0, target, 25.0 * inertia, 10.0 * inertia, sweep_rate, reach)


def impact_case(duration: float = 1.0) -> Callable[[str, float], Any]:
    """The :func:`impact_setup` case, as a build for :func:`study` (1 kHz PD, default logging)."""
    setup = impact_setup()

    def build(integrator: str, dt: float) -> tuple[Simulator, tuple, float, ContactModel]:
        controller = JointPDController(setup.target, kp=setup.kp, kd=setup.kd)
        contact = ContactModel(setup.world)
        config = SimulationConfig(dt_sim=dt, integrator=integrator)
        simulator = Simulator(setup.world, controller, config, contact_model=contact)
        return simulator, (setup.q0, setup.v0), duration, contact

    return build


def scenario1_case(window: float) -> Callable[[str, float], Any]:
    """The first ``window`` seconds of scenario 1 (paper controller), as ``hrsm run`` builds it."""
    from hrsm.scenarios.builder import build_scenario
    from hrsm.scenarios.loader import load_scenario, packaged_scenario_path

    scenario = load_scenario(packaged_scenario_path("scenario1"))

    def build(integrator: str, dt: float) -> tuple[Simulator, tuple, float, ContactModel]:
        simulation = scenario.simulation.model_copy(update={"dt_sim": dt, "integrator": integrator})
        setup = build_scenario(
            scenario.model_copy(update={"simulation": simulation}), "scenario1", duration=window
        )
        return setup.simulator(), (setup.q0, None), window, setup.contact_model

    return build


def study(
    build: Callable[[str, float], Any], dts: tuple[float, ...], reference_dt: float
) -> dict[str, Any]:
    """Every integrator at every dt, with errors against RK4 at ``reference_dt``."""
    reference = _measure(build, "rk4", reference_dt)
    q_ref = np.array(reference["q_final"])
    runs = []
    for integrator in INTEGRATORS:
        for dt in dts:
            run = _measure(build, integrator, dt)
            if run["status"] == "completed":
                run["impulse_error"] = abs(run["impulse_Ns"] / reference["impulse_Ns"] - 1.0)
                run["peak_force_error"] = abs(run["peak_force_N"] / reference["peak_force_N"] - 1.0)
                run["q_final_error_rad"] = float(np.max(np.abs(np.array(run["q_final"]) - q_ref)))
            runs.append(run)
            print(
                f"{integrator:>20s} dt={dt * 1e3:.4g} ms {run['status']}: "
                f"cost {run['cost_s_per_s']:.3g} s/s, impulse err "
                f"{run.get('impulse_error', math.nan):.2e}, peak err "
                f"{run.get('peak_force_error', math.nan):.2e}, q err "
                f"{run.get('q_final_error_rad', math.nan):.2e}",
                flush=True,
            )
    return {"reference": reference, "runs": runs}


def plot(results: dict[str, dict[str, Any]], path: Path) -> None:
    """Error vs cost, one column per case, one row per error measure, one line per scheme."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measures = (
        ("impulse_error", "contact impulse, relative error"),
        ("peak_force_error", "peak Σ f_n, relative error"),
        ("q_final_error_rad", "final joint angles, max error [rad]"),
    )
    cases = list(results)
    figure, axes = plt.subplots(
        len(measures), len(cases), figsize=(5.0 * len(cases), 10.0), squeeze=False
    )
    for column, case in enumerate(cases):
        runs = results[case]["runs"]
        for row, (key, label) in enumerate(measures):
            ax = axes[row][column]
            for integrator in INTEGRATORS:
                mine = [r for r in runs if r["integrator"] == integrator and key in r]
                cost = [len(STAGE_WEIGHTS[integrator]) / r["dt"] for r in mine]
                error = [max(r[key], 1e-16) for r in mine]
                ax.loglog(cost, error, "o-", label=integrator)
                for r, x, y in zip(mine, cost, error, strict=True):
                    ax.annotate(f"{r['dt'] * 1e3:g}", (x, y), fontsize=7)
            ax.set_xlabel("contact evaluations + ABA calls per simulated second")
            ax.set_ylabel(label)
            ax.set_title(f"{case} (labels: dt [ms])")
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Run the study and write the JSON and the plot."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_integrators")
    parser.add_argument("--quick", action="store_true", help="impact case only, 3 steps")
    parser.add_argument("--window", type=float, default=8.0, help="scenario 1 window [s]")
    parser.add_argument(
        "--scenario-dts", type=float, nargs="*", default=None, help="scenario 1 steps [ms]"
    )
    parser.add_argument("--out", type=Path, default=RESULTS, help="results folder")
    args = parser.parse_args(argv)
    results: dict[str, Any] = {}
    if args.quick:
        results["impact_and_rest"] = study(impact_case(0.3), (2.5e-4, 5e-4, 1e-3), 1.25e-4)
    else:
        results["impact_and_rest"] = study(impact_case(), DTS, REFERENCE_DT)
        dts = DTS if args.scenario_dts is None else tuple(d * 1e-3 for d in args.scenario_dts)
        results[f"scenario1_{args.window:g}s"] = study(
            scenario1_case(args.window), dts, min(dts) / 2.0
        )
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "integrators.json").write_text(json.dumps(results, indent=2))
    plot(results, args.out / "integrators.png")
    return results


if __name__ == "__main__":
    main()
