"""Real-time factor at equal contact accuracy: hrsm against MuJoCo on one impact-and-rest case.

The case (:func:`benchmarks.bench_integrators.impact_setup`), posed identically in both:

    * the same arm: the two-link chain of ``chain_arm(2, "zz")`` (paper links, fixed base,
      both joints about z), MuJoCo loading the URDF hrsm generates from those parameters
      (:func:`hrsm.model.urdf.generate_urdf`), its link cylinders turned into the capsules
      hrsm collides (same radius, same segment = the link), gravity off;
    * the same truss: a cylinder of radius 0.25 m and length 1 m, axis z, 2 cm beside link 2's
      middle;
    * the same initial state (arm straight, joint 1 at 0.5 rad/s: link 2's middle hits the
      truss at ~0.15 m/s) and the same 1 s;
    * the same joint PD, τ = K_p (θ_d − θ) − K_d θ̇ with the gains of the case, applied once
      per physics step in both (hrsm: :class:`hrsm.control.JointPDController` with
      dt_ctrl = dt_sim; MuJoCo: ``qfrc_applied`` set before each ``mj_step``).

The contact models differ (hrsm: Flores normal force + Stribeck friction; MuJoCo: its soft
constraints at the default solref/solimp, pyramidal friction cone, μ = 1), so each
simulator's accuracy is its convergence to ITS OWN limit: every run is compared with that
simulator's RK4 at :data:`REFERENCE_DT`. Errors: the relative contact impulse ∫ Σ f_n dt, the
relative peak of Σ f_n over the accepted states, and max |q − q_ref| over the joints at the
end [rad]. MuJoCo's normal forces: ``mj_contactForce`` (component 0, contact frame).

The impulse is the one the scheme applies where it can be read: hrsm weights each stage's
force by its quadrature weight (:data:`hrsm.sim.integrator.STAGE_WEIGHTS`); MuJoCo's Euler
and implicitfast apply the force of the step's start state for the whole step (a left sum is
exact); MuJoCo's RK4 does not expose its stage forces, so its impulse is the trapezoid sum
of the accepted states' forces (second order; the state errors carry RK4's order).

What the orders become on this case: MuJoCo's normal force JUMPS at contact onset (its
reference acceleration damps the approach velocity at zero penetration: ~30 N at the first
penetrating state, the pulse's peak), so its impulse and peak errors are first order in dt
(the onset falls between steps) for every scheme, RK4 included. hrsm's Flores force starts
from zero (δ^1.5 (1 + c δ̇)): continuous, and its schemes keep more of their order.

Tolerances (:data:`TOLERANCES`). Stated: impulse ≤ 1 % (the momentum the contact exchanges,
what a grasp or a push depends on), peak ≤ 5 % (a peak is sampled at the accepted states, so
it carries the sampling error of a ~10 ms pulse; 5 % is what a stress check can use), final
joint angles ≤ 1e-3 rad (≈ 0.3 mm at the contact point, far below the 2 cm approach and the
5 cm capsule radius). Tight, ten times stricter on the forces (0.1 %, 0.5 %) and 1e-5 rad on
the joints: a regression-grade tolerance (what a golden log compares), reported because the
stated one binds few schemes inside 0.0625-2 ms. The step a (simulator, integrator) needs is
the largest dt of :data:`DTS` that meets all three AND every smaller dt meets them too (no
lucky cancellation).

The real-time factor at that step: simulated time / wall time of the run, timed apart from
the error runs (no force bookkeeping), in one process, the configurations interleaved round
by round (each sample: back-to-back runs lasting >= :data:`TIMING_BATCH_S`), median over
:data:`TIMING_ROUNDS` rounds. hrsm's wall time is ``Simulator.run``'s
(its sensors, logging at max(dt, 1 ms) and checks included: what a user pays); MuJoCo's is
the Python loop setting ``qfrc_applied`` and calling ``mj_step``.

Run ``python -m benchmarks.bench_accuracy [--quick] [--out DIR]``; writes ``accuracy.json``
and ``accuracy.png`` into DIR (default ``benchmarks/results``).
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import time
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bench_integrators import ImpactSetup, _metered, impact_setup
from hrsm.contact import ContactModel
from hrsm.control import JointPDController
from hrsm.errors import SimulationDiverged
from hrsm.model.urdf import generate_urdf
from hrsm.sim import INTEGRATORS, SimulationConfig, Simulator
from hrsm.sim.integrator import STAGE_WEIGHTS

RESULTS = Path(__file__).resolve().parent / "results"
DTS = (6.25e-5, 1.25e-4, 2.5e-4, 5e-4, 1e-3, 2e-3)
"""Physics steps of the study [s]."""
REFERENCE_DT = 3.125e-5
"""Step of each simulator's RK4 reference [s]."""
DURATION = 1.0
"""Simulated time of every run [s]: the impact (~10 ms) and ~1 s pressed at rest."""
TOLERANCES = {
    "stated": {"impulse_error": 0.01, "peak_force_error": 0.05, "q_final_error_rad": 1e-3},
    "tight": {"impulse_error": 1e-3, "peak_force_error": 5e-3, "q_final_error_rad": 1e-5},
}
"""The accuracies every (simulator, integrator) must reach (see the module docstring)."""
MUJOCO_INTEGRATORS = ("RK4", "IMPLICITFAST", "EULER")
"""MuJoCo's integrators compared (``mjtIntegrator.mjINT_<name>``)."""
TIMING_ROUNDS = 5
"""Interleaved rounds of the real-time factor runs (median taken)."""
TIMING_BATCH_S = 0.25
"""Wall time each configuration's sample in a round lasts at least [s] (back-to-back runs)."""


# ------------------------------------------------------------------------------------- hrsm
def _hrsm_simulator(
    setup: ImpactSetup, integrator: str, dt: float
) -> tuple[Simulator, ContactModel]:
    """The case in hrsm: the PD every physics step, logging at max(dt, 1 ms)."""
    controller = JointPDController(setup.target, kp=setup.kp, kd=setup.kd)
    config = SimulationConfig(dt_sim=dt, dt_ctrl=dt, log_dt=max(dt, 1e-3), integrator=integrator)
    contact = ContactModel(setup.world)
    return Simulator(setup.world, controller, config, contact_model=contact), contact


def hrsm_run(
    setup: ImpactSetup, integrator: str, dt: float, duration: float, measure: bool = True
) -> dict[str, Any]:
    """One hrsm run: status, wall time, real-time factor and (``measure``) impulse, peak, q."""
    simulator, contact = _hrsm_simulator(setup, integrator, dt)
    totals = _metered(contact) if measure else []
    start = time.perf_counter()
    status = "completed"
    try:
        result = simulator.run(setup.q0, setup.v0, duration=duration, progress=False)
    except SimulationDiverged as error:
        status, result = "diverged", error.result
    wall = time.perf_counter() - start
    run: dict[str, Any] = {
        "simulator": "hrsm",
        "integrator": integrator,
        "dt": dt,
        "status": status,
        "wall_s": wall,
        "realtime_factor": duration / wall,
    }
    if not measure:
        return run
    weights = STAGE_WEIGHTS[integrator]
    steps = (len(totals) - 1) // len(weights)  # the last evaluation starts no step
    forces = np.array(totals[: steps * len(weights)]).reshape(steps, len(weights))
    joints = setup.world.robot.joint_q_indices
    run.update(
        impulse_Ns=float(dt * (forces @ np.array(weights)).sum()),
        peak_force_N=float(forces[:, 0].max()) if steps else 0.0,
        contact_onset_s=_onset(forces[:, 0], dt),
        q_final=None if result is None else result.log["q"][-1][joints].tolist(),
    )
    return run


def _onset(forces: np.ndarray, dt: float) -> float | None:
    """Time of the first accepted state with a normal force [s] (None if never)."""
    touching = np.flatnonzero(forces > 0.0)
    return float(touching[0] * dt) if touching.size else None


# ----------------------------------------------------------------------------------- MuJoCo
def mujoco_available() -> bool:
    """Whether ``mujoco`` imports (the bench extra)."""
    try:
        import mujoco  # noqa: F401
    except ImportError:
        return False
    return True


def mujoco_model(setup: ImpactSetup, integrator: str, dt: float) -> Any:
    """The case in MuJoCo: hrsm's generated URDF, capsule links, the truss, no gravity.

    The base's box collides with nothing (hrsm has no link-base pairs); MuJoCo's own filter
    drops the parent-child pair (links 1-2), which hrsm's pair set leaves out too.
    """
    import mujoco

    spec = mujoco.MjSpec.from_string(generate_urdf(setup.world.robot.arm))
    spec.option.timestep = dt
    spec.option.integrator = getattr(mujoco.mjtIntegrator, f"mjINT_{integrator}")
    spec.option.gravity = [0.0, 0.0, 0.0]
    for geom in spec.geoms:
        if geom.type == mujoco.mjtGeom.mjGEOM_CYLINDER:
            # URDF has no capsule; hrsm collides capsules of the cylinder's radius whose
            # segment is the cylinder's axis, which is MuJoCo's capsule of the same size
            geom.type = mujoco.mjtGeom.mjGEOM_CAPSULE
        elif geom.type == mujoco.mjtGeom.mjGEOM_BOX:
            # the satellite's box: hrsm tests link-link and link-truss pairs only
            geom.contype = geom.conaffinity = 0
    truss = setup.world.obstacles[0]
    geom = spec.worldbody.add_geom()
    geom.name = truss.name
    geom.type = mujoco.mjtGeom.mjGEOM_CYLINDER
    geom.size = [truss.radius, 0.5 * truss.length, 0.0]
    geom.pos = list(truss.center)
    return spec.compile()


def _normal_force(mujoco: Any, model: Any, data: Any, buffer: np.ndarray) -> float:
    """Σ f_n over MuJoCo's active contacts [N] (``mj_contactForce``, component 0)."""
    total = 0.0
    for index in range(data.ncon):
        mujoco.mj_contactForce(model, data, index, buffer)
        total += buffer[0]
    return total


def mujoco_run(
    setup: ImpactSetup, integrator: str, dt: float, duration: float, measure: bool = True
) -> dict[str, Any]:
    """One MuJoCo run of the case; the same fields as :func:`hrsm_run`.

    Only the control law and ``mj_step`` are timed. The normal force of step k's start state
    x_k (under step k's command): for Euler/implicitfast read after ``mj_step`` (its
    ``mj_forward`` ran at x_k); for RK4 (whose stages overwrite it) from an untimed
    ``mj_forward`` at x_k before the step (same state and command, so the step is unchanged).
    """
    import mujoco

    model = mujoco_model(setup, integrator, dt)
    data = mujoco.MjData(model)
    joints = setup.world.robot.joint_q_indices
    data.qpos[:] = setup.q0[joints]
    data.qvel[:] = setup.v0[setup.world.robot.joint_v_indices]
    mujoco.mj_forward(model, data)
    kp, kd, target = setup.kp, setup.kd, setup.target
    steps = round(duration / dt)
    forces = np.zeros(steps + 1)
    buffer = np.zeros(6)
    rk4 = integrator == "RK4"
    status, wall = "completed", 0.0
    for k in range(steps):
        start = time.perf_counter()
        data.qfrc_applied[:] = kp * (target - data.qpos) - kd * data.qvel
        if measure and rk4:
            wall += time.perf_counter() - start
            mujoco.mj_forward(model, data)
            forces[k] = _normal_force(mujoco, model, data, buffer)
            start = time.perf_counter()
        mujoco.mj_step(model, data)
        wall += time.perf_counter() - start
        if measure and not rk4:
            forces[k] = _normal_force(mujoco, model, data, buffer)
        if (
            not np.all(np.isfinite(data.qpos))
            or data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number
        ):
            status = "diverged"
            break
    run: dict[str, Any] = {
        "simulator": "mujoco",
        "integrator": integrator,
        "dt": dt,
        "status": status,
        "wall_s": wall,
        "realtime_factor": duration / wall if wall > 0 else math.inf,
    }
    if not measure:
        return run
    data.qfrc_applied[:] = kp * (target - data.qpos) - kd * data.qvel
    mujoco.mj_forward(model, data)
    forces[steps] = _normal_force(mujoco, model, data, buffer)
    if rk4:
        impulse = dt * (forces.sum() - 0.5 * (forces[0] + forces[-1]))
    else:
        impulse = dt * forces[:steps].sum()
    run.update(
        impulse_Ns=float(impulse),
        peak_force_N=float(forces.max()),
        contact_onset_s=_onset(forces, dt),
        q_final=data.qpos.tolist(),
    )
    return run


# ------------------------------------------------------------------------------------ study
RUNNERS = {"hrsm": hrsm_run, "mujoco": mujoco_run}


def configurations() -> list[tuple[str, str]]:
    """(simulator, integrator) pairs: hrsm's every integrator, MuJoCo's if it imports."""
    pairs = [("hrsm", name) for name in INTEGRATORS]
    if mujoco_available():
        pairs += [("mujoco", name) for name in MUJOCO_INTEGRATORS]
    return pairs


def _errors(run: dict[str, Any], reference: dict[str, Any]) -> None:
    """Add the relative impulse/peak errors and the final-joint error to ``run`` (in place)."""
    if run["status"] != "completed":
        return
    run["impulse_error"] = abs(run["impulse_Ns"] / reference["impulse_Ns"] - 1.0)
    run["peak_force_error"] = abs(run["peak_force_N"] / reference["peak_force_N"] - 1.0)
    run["q_final_error_rad"] = float(
        np.max(np.abs(np.array(run["q_final"]) - np.array(reference["q_final"])))
    )


def meets(run: dict[str, Any], tolerance: dict[str, float]) -> bool:
    """Whether a completed run's three errors are within ``tolerance``."""
    return run["status"] == "completed" and all(
        run.get(key, math.inf) <= limit for key, limit in tolerance.items()
    )


def needed_step(runs: list[dict[str, Any]], tolerance: dict[str, float]) -> float | None:
    """Largest dt whose run and every finer run meet ``tolerance`` (None if the finest fails)."""
    chosen = None
    for run in sorted(runs, key=lambda r: r["dt"]):
        if not meets(run, tolerance):
            break
        chosen = run["dt"]
    return chosen


def _timed_factor(
    runner: Any, setup: ImpactSetup, integrator: str, dt: float, duration: float
) -> float:
    """Real-time factor of back-to-back runs lasting >= :data:`TIMING_BATCH_S` of wall time.

    A MuJoCo run at 2 ms lasts ~5 ms of wall time, too short to time alone on a shared
    machine; the batch makes every configuration's sample about as long.
    """
    simulated = wall = 0.0
    while wall < TIMING_BATCH_S:
        run = runner(setup, integrator, dt, duration, measure=False)
        simulated += duration
        wall += run["wall_s"]
    return simulated / wall


def study(
    dts: tuple[float, ...] = DTS,
    reference_dt: float = REFERENCE_DT,
    duration: float = DURATION,
    rounds: int = TIMING_ROUNDS,
    tolerances: dict[str, dict[str, float]] | None = None,
) -> dict[str, Any]:
    """Errors of every configuration at every dt, the step each needs, its real-time factor.

    ``tolerances``: {"stated": ..., "tight": ...} (default :data:`TOLERANCES`).
    """
    tolerances = dict(TOLERANCES if tolerances is None else tolerances)
    setup = impact_setup()
    pairs = configurations()
    simulators = sorted({simulator for simulator, _ in pairs})
    for simulator, integrator in pairs:  # warm-up: compiled kernels loaded, caches filled
        RUNNERS[simulator](setup, integrator, 1e-3, 0.05, measure=False)
    references = {
        name: RUNNERS[name](setup, "rk4" if name == "hrsm" else "RK4", reference_dt, duration)
        for name in simulators
    }
    runs: list[dict[str, Any]] = []
    for dt in dts:  # interleaved: every configuration at one dt before the next dt
        for simulator, integrator in pairs:
            run = RUNNERS[simulator](setup, integrator, dt, duration)
            _errors(run, references[simulator])
            runs.append(run)
            print(
                f"{simulator:>6s} {integrator:>19s} dt={dt * 1e3:.4g} ms {run['status']}: "
                f"RTF {run['realtime_factor']:.3g}, impulse err "
                f"{run.get('impulse_error', math.nan):.2e}, peak err "
                f"{run.get('peak_force_error', math.nan):.2e}, q err "
                f"{run.get('q_final_error_rad', math.nan):.2e}",
                flush=True,
            )
    needed = {
        level: {
            f"{simulator}/{integrator}": needed_step(
                [r for r in runs if (r["simulator"], r["integrator"]) == (simulator, integrator)],
                limits,
            )
            for simulator, integrator in pairs
        }
        for level, limits in tolerances.items()
    }
    timed: dict[tuple[str, float], list[float]] = {
        (key, dt): [] for steps in needed.values() for key, dt in steps.items() if dt is not None
    }
    for _ in range(rounds):  # interleaved rounds, no force bookkeeping
        for key, dt in timed:
            simulator, integrator = key.split("/")
            timed[key, dt].append(
                _timed_factor(RUNNERS[simulator], setup, integrator, dt, duration)
            )
    at_equal_accuracy: dict[str, dict[str, Any]] = {}
    for level, steps in needed.items():
        at_equal_accuracy[level] = {}
        for key, dt in steps.items():
            factors = timed.get((key, dt)) if dt is not None else None
            at_equal_accuracy[level][key] = {
                "dt_s": dt,
                "at_coarsest_tested": dt is not None and dt == max(dts),
                "realtime_factor": statistics.median(factors) if factors else None,
                "realtime_factor_min": min(factors) if factors else None,
                "realtime_factor_max": max(factors) if factors else None,
            }
    return {
        "case": {
            "arm": "chain_arm(2, 'zz'), fixed base",
            "truss_radius_m": setup.world.obstacles[0].radius,
            "sweep_rate_rad_s": setup.sweep_rate,
            "impact_speed_m_s": setup.sweep_rate * setup.reach,
            "duration_s": duration,
            "pd_kp": setup.kp.tolist(),
            "pd_kd": setup.kd.tolist(),
        },
        "tolerances": tolerances,
        "dts": list(dts),
        "reference_dt": reference_dt,
        "timing_rounds": rounds,
        "references": references,
        "runs": runs,
        "realtime_factor_at_equal_accuracy": at_equal_accuracy["stated"],
        "realtime_factor_at_equal_accuracy_tight": at_equal_accuracy["tight"],
    }


def run(quick: bool = False) -> dict[str, Any]:
    """The study (``quick``: 0.3 s, three steps, a 0.25 ms reference, one timing round)."""
    if quick:
        return study((5e-4, 1e-3, 2e-3), 2.5e-4, 0.3, 1)
    return study()


# ------------------------------------------------------------------------------ reporting
def _describe(tolerance: dict[str, float]) -> str:
    return (
        f"impulse ≤ {tolerance['impulse_error']:g}, peak ≤ {tolerance['peak_force_error']:g}, "
        f"final joints ≤ {tolerance['q_final_error_rad']:g} rad"
    )


def table(result: dict[str, Any]) -> list[str]:
    """Markdown rows: the step each configuration needs and its real-time factor there."""
    case = result["case"]
    tolerances = result["tolerances"]
    rows = [
        f"Impact and rest ({case['arm']}, truss r = {case['truss_radius_m']:g} m, impact at "
        f"{case['impact_speed_m_s']:.3f} m/s, {case['duration_s']:g} s, joint PD every step), "
        "posed identically in hrsm and MuJoCo; errors against each simulator's own RK4 at "
        f"{result['reference_dt'] * 1e3:g} ms. Stated tolerance: "
        f"{_describe(tolerances['stated'])}; tight: {_describe(tolerances['tight'])}.",
        "",
        "| simulator / integrator | stated: step [ms] | stated: real-time factor (min–max) "
        "| tight: step [ms] | tight: real-time factor (min–max) |",
        "| --- | --- | --- | --- | --- |",
    ]
    stated = result["realtime_factor_at_equal_accuracy"]
    tight = result["realtime_factor_at_equal_accuracy_tight"]

    def cells(entry: dict[str, Any]) -> str:
        if entry["dt_s"] is None:
            return "none tested | – "
        step = f"{entry['dt_s'] * 1e3:g}" + (
            " (coarsest tested)" if entry["at_coarsest_tested"] else ""
        )
        return (
            f"{step} | {entry['realtime_factor']:.1f} "
            f"({entry['realtime_factor_min']:.1f}–{entry['realtime_factor_max']:.1f}) "
        )

    for key in stated:
        rows.append(f"| {key} | {cells(stated[key])}| {cells(tight[key])}|")
    rows.append("")
    rows.append(
        f"Step: the largest dt of {[d * 1e3 for d in result['dts']]} ms meeting the tolerance "
        "with every finer dt meeting it too ('coarsest tested': the tolerance does not bind in "
        "this range, the factor is a lower bound). Real-time factor: simulated / wall time of "
        f"runs at that step, median of {result['timing_rounds']} interleaved rounds (each "
        f"sample >= {TIMING_BATCH_S:g} s of runs, no force bookkeeping). The contact models "
        "differ (hrsm: Flores + Stribeck; MuJoCo: default soft constraints), so each "
        "converges to its own limit; errors per dt in accuracy.json, "
        "error vs wall time in accuracy.png."
    )
    return rows


def plot(result: dict[str, Any], path: Path) -> None:
    """Error vs wall time per simulated second, one panel per error, one line per config."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    measures = (
        ("impulse_error", "contact impulse, relative error"),
        ("peak_force_error", "peak Σ f_n, relative error"),
        ("q_final_error_rad", "final joint angles, max error [rad]"),
    )
    figure, axes = plt.subplots(1, len(measures), figsize=(16.0, 5.0), squeeze=False)
    keys = list(result["realtime_factor_at_equal_accuracy"])
    for column, (measure, label) in enumerate(measures):
        ax = axes[0][column]
        for key in keys:
            simulator, integrator = key.split("/")
            mine = [
                r
                for r in result["runs"]
                if (r["simulator"], r["integrator"]) == (simulator, integrator) and measure in r
            ]
            cost = [1.0 / r["realtime_factor"] for r in mine]
            error = [max(r[measure], 1e-16) for r in mine]
            style = "o-" if simulator == "hrsm" else "s--"
            ax.loglog(cost, error, style, label=key)
            for r, x, y in zip(mine, cost, error, strict=True):
                ax.annotate(f"{r['dt'] * 1e3:g}", (x, y), fontsize=7)
        for level, style in (("stated", ":"), ("tight", "-.")):
            limit = result["tolerances"][level][measure]
            ax.axhline(limit, color="k", linewidth=0.8, linestyle=style, label=f"{level} tolerance")
        ax.set_xlabel("wall time per simulated second [s/s] (one run; labels: dt [ms])")
        ax.set_ylabel(label)
        ax.set_title(label.split(",")[0])
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7)
    figure.suptitle("Impact and rest: each simulator against its own fine-step RK4")
    figure.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(path, dpi=110)
    plt.close(figure)


def write(result: dict[str, Any], out: Path, quick: bool) -> None:
    """``accuracy.json`` (with the machine, as the suite writes it) and ``accuracy.png``."""
    from benchmarks.timing import machine_info

    out.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"machine": machine_info(), "quick": quick, **result}, indent=2)
    (out / "accuracy.json").write_text(text)
    plot(result, out / "accuracy.png")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """``python -m benchmarks.bench_accuracy [--quick] [--out DIR]``: run, write, print."""
    parser = argparse.ArgumentParser(prog="python -m benchmarks.bench_accuracy")
    parser.add_argument("--quick", action="store_true", help="0.3 s, 3 steps, 1 timing round")
    parser.add_argument("--out", type=Path, default=RESULTS, help="results folder")
    args = parser.parse_args(argv)
    result = run(quick=args.quick)
    write(result, args.out, args.quick)
    print("\n".join(table(result)))
    return result


if __name__ == "__main__":
    main()
