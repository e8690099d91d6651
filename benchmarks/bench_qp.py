"""QP control: the task-priority cascade's tick against the paper's, per-level solves, solvers.

Three measurements at N = 24, on the scenario-1 wrap and the scenario-2 carry snapshots of
:mod:`benchmarks.bench_control` (same joint angles, same velocities), here made a sequence of
*consecutive* control ticks: tick k is at time t + k dt_ctrl with the arm configuration
integrated along the measured velocity, so a warm start sees what it sees in a run.

1. The control tick [µs] of the paper controller (eq. 64), of the QP cascade controller
   (strict priority, its scenario's solver: ProxSuite), of the same cascade on DAQP
   (``solver = "daqp"``) and of the same QP controller in weighted mode (one QP), on the
   same snapshots, and the ratios to the paper's tick (the issue's aim: at most 1.5).
2. Each level's solve [µs] warm-started from the previous tick's result (the cascade's
   normal path) and cold (ProxSuite: equilibration recomputed, no initial guess; DAQP: set
   up again), with the iterations, on the level problems recorded over consecutive ticks,
   by the cascade's ProxSuite QPs and by a DAQP cascade's (``daqp.Model``) on the same
   problems.
3. The same recorded level problems solved by quadprog, DAQP, OSQP and ProxQP through
   ``qpsolvers.solve_qp`` (l ≤ C z ≤ u turned into G z ≤ h, padded rows dropped), by a fresh
   ``proxsuite.proxqp.dense.solve`` and by the cascade's persistent warm-started QP: the
   median solve time, the largest |z − z_ProxSuite| against the cascade's own first solve of
   the problem (converged or not: its status is reported), the largest constraint violation
   (rows are unit-norm, so in the units of x: rad/s²) and the largest cost difference.

By hand (``python -m benchmarks.bench_qp``): the four controllers' ticks interleaved in CPU
time (:func:`interleaved_ticks`), or with ``--against REV`` this QP controller against that of a git
revision in one process (:func:`against_revision`).

A solver that is not installed or fails is reported as such. The QP controller is the one
each scenario file configures in ``[controller.qp]`` (:func:`_qp_controller`).
"""

from __future__ import annotations

import contextlib
import copy
import math
import statistics
import time
import warnings
from collections.abc import Callable
from dataclasses import replace
from importlib import metadata
from typing import Any

import numpy as np
import pinocchio as pin
import proxsuite

from benchmarks.bench_control import _measurement
from benchmarks.timing import Timing, time_call
from hrsm.control.qp import (
    INFINITY,
    LevelProblem,
    QPController,
    TaskCascade,
    status_name,
)
from hrsm.scenarios import ScenarioSetup, build_scenario, load_scenario
from hrsm.sim import Measurement

#: The snapshots of :mod:`benchmarks.bench_control`: (time [s], joint → angle [rad]).
SNAPSHOTS: dict[str, tuple[float, dict[int, float]]] = {
    "scenario1": (8.0, {j: math.radians(37.2) for j in range(7, 15)} | {15: 1.57}),
    "scenario2": (15.0, {j: math.radians(32.2) for j in range(16, 25)}),
}
#: Measured contact force on each sensor link [N], as in bench_control.
SENSOR_FORCE = 10.0
#: The solvers compared through ``qpsolvers.solve_qp``, with their options. ProxQP and OSQP
#: get the cascade's tolerances (absolute 1e-8, no relative one; OSQP polishes its solution);
#: quadprog (dual active set) has none; DAQP (dual active set) keeps its defaults.
QPSOLVERS: dict[str, dict[str, Any]] = {
    "quadprog": {},
    "daqp": {},
    "osqp": {
        "eps_abs": 1e-8,
        "eps_rel": 0.0,
        "polishing": True,
        "max_iter": 20_000,
        "raise_error": False,
    },
    "proxqp": {"eps_abs": 1e-8, "eps_rel": 0.0},
}
_SOLVED = proxsuite.proxqp.QPSolverOutput.PROXQP_SOLVED.value
_BOUND = 0.5 * INFINITY  # |bound| at or beyond this: an unbounded (padded) row


# --------------------------------------------------------------------------------------------
# controllers and snapshots
# --------------------------------------------------------------------------------------------
def _qp_controller(name: str) -> QPController:
    """The QP cascade controller of scenario ``name``, from its ``[controller.qp]`` section."""
    controller = build_scenario(load_scenario(name), name, controller="qp").controller
    if not isinstance(controller, QPController):
        raise TypeError(f"{name}: build_scenario(controller='qp') gave {type(controller)}")
    return controller


def _weighted(controller: QPController) -> QPController:
    """The same controller in weighted mode: one QP, Σ_k w_k ‖A_k x − b_k‖² (soft priority).

    A shallow copy (same tasks, limits and state) with a weighted cascade of the same rows,
    ε and settings, the default level weights 10^(−3k).
    """
    strict = controller.cascade
    weighted = copy.copy(controller)
    weighted.cascade = TaskCascade(
        strict.n_x,
        strict.task_rows,
        strict.n_eq_hard,
        strict.n_in_hard,
        strict.soft_rows,
        mode="weighted",
        epsilon=strict.epsilon,
        settings=strict.settings,
        soft_weight=strict.soft_weight,
        relaxation_weight=strict.relaxation_weight,
    )
    return weighted


def _with_solver(controller: QPController, solver: str) -> QPController:
    """A shallow copy of the controller whose cascade (same rows, ε, settings) uses ``solver``."""
    strict = controller.cascade
    other = copy.copy(controller)
    other.cascade = TaskCascade(
        strict.n_x,
        strict.task_rows,
        strict.n_eq_hard,
        strict.n_in_hard,
        strict.soft_rows,
        mode=strict.mode,
        epsilon=strict.epsilon,
        settings=replace(strict.settings, solver=solver),
        soft_weight=strict.soft_weight,
        relaxation_weight=strict.relaxation_weight,
    )
    return other


def _snapshots(setup: ScenarioSetup, name: str, count: int) -> list[Measurement]:
    """``count`` consecutive ticks from the scenario's snapshot (module docstring).

    Tick k: time t + k dt_ctrl [s], arm configuration q ⊕ k dt_ctrl v (the snapshot's
    velocity, 0.01 rad/s scale), the same velocity and sensor forces.
    """
    t, bends = SNAPSHOTS[name]
    base = _measurement(setup, t, bends, SENSOR_FORCE)
    robot = setup.world.robot
    dt = setup.config.dt_ctrl
    attitude = base.base_quaternion is not None
    snapshots = []
    for k in range(count):
        q = pin.integrate(robot.model, np.asarray(base.arm_q), k * dt * np.asarray(base.arm_v))
        snapshots.append(
            replace(
                base,
                time=t + k * dt,
                arm_q=q,
                joint_angles=q[robot.joint_q_indices],
                base_quaternion=q[:4] if attitude else None,
            )
        )
    return snapshots


def _time_ticks(controller: Any, snapshots: list[Measurement], repeats: int) -> Timing:
    """time_call of ``controller.compute`` cycling through the snapshots in order.

    For a QP controller the timing also holds ``failures_per_tick`` (failed level solves and
    input errors) and ``held_fraction`` (ticks whose command was held) over the timed calls.
    """
    state = {"k": 0}
    cascade = getattr(controller, "cascade", None)
    before = (cascade.failures, cascade.holds) if cascade is not None else None

    def tick() -> None:
        controller.compute(snapshots[state["k"] % len(snapshots)])
        state["k"] += 1

    timing = time_call(tick, repeats=repeats)
    if cascade is not None and before is not None and state["k"]:
        timing["failures_per_tick"] = (cascade.failures - before[0]) / state["k"]
        timing["held_fraction"] = (cascade.holds - before[1]) / state["k"]
    return timing


# --------------------------------------------------------------------------------------------
# recorded level problems
# --------------------------------------------------------------------------------------------
def _copy(problem: LevelProblem) -> LevelProblem:
    return problem._replace(**{f: np.array(getattr(problem, f)) for f in "HgAbClu"})


def _record(
    controller: QPController, snapshots: list[Measurement], count: int
) -> tuple[list[list[LevelProblem]], list[list[np.ndarray]], dict[str, Any]]:
    """Run ``count`` consecutive ticks; keep each level's problem as first posed, and its z.

    The first :meth:`TaskCascade.solve_problem` call of each level in a tick is recorded (a
    wrapper on this cascade instance): the problem the cascade poses, not the relaxed retry
    it falls back to when that one is not solved. Two untimed ticks first (the QPs were last
    warm-started elsewhere in the sequence).

    Returns:
        (problems[level][tick], ProxSuite's z of that first solve [level][tick], tick
        statistics: the median share of the tick spent in the cascade's builds and solves,
        failures, held ticks, and per level the first solves' statuses and the retries).
    """
    cascade = controller.cascade
    for measurement in snapshots[:2]:
        controller.compute(measurement)
    failures, holds = cascade.failures, cascade.holds
    levels = len(cascade.qps)
    problems: list[list[LevelProblem]] = [[] for _ in range(levels)]
    solutions: list[list[np.ndarray]] = [[] for _ in range(levels)]
    statuses: list[list[str]] = [[] for _ in range(levels)]
    retries = [0] * levels
    posed: set[int] = set()
    original = cascade.solve_problem

    def recording(index: int, problem: LevelProblem, cold: bool = False) -> tuple[int, int]:
        status, iterations = original(index, problem, cold=cold)
        if index in posed:
            retries[index] += 1
        else:
            posed.add(index)
            problems[index].append(_copy(problem))
            solutions[index].append(np.array(cascade.solvers[index].z))
            statuses[index].append(status_name(status))
        return status, iterations

    shares = []
    cascade.solve_problem = recording  # type: ignore[method-assign]
    try:
        for measurement in snapshots[2 : 2 + count]:
            posed.clear()
            controller.compute(measurement)
            result = controller.last_result
            tick = controller.signals()["qp_solve_time"]
            if result is not None and tick > 0.0:
                shares.append(float(np.sum(result.solve_times)) / tick)
    finally:
        del cascade.solve_problem  # the class's method again
    stats = {
        "ticks": count,
        "solve_share_median": statistics.median(shares) if shares else None,
        "failures": cascade.failures - failures,
        "held_ticks": cascade.holds - holds,
        "first_solve": {
            f"level{k}": {
                "statuses": {name: statuses[k].count(name) for name in sorted(set(statuses[k]))},
                "retries": retries[k],
            }
            for k in range(levels)
        },
    }
    return problems, solutions, stats


def _time_sequence(solve: Callable[[int], Any], count: int, repeats: int) -> tuple[Timing, list]:
    """Time ``solve(k)`` for k = 1..count−1 in order, ``repeats`` passes (k = 0 untimed).

    Each pass is one batch of time_call's kind: the figures are the per-call mean of a pass,
    median (min–max) over the passes [µs]. Returns the timing and the last pass's outputs.
    """
    per_call = []
    outputs: list = []
    for _ in range(repeats + 1):  # the first pass is a warm-up
        solve(0)
        outputs = []
        elapsed = 0.0
        for k in range(1, count):
            start = time.perf_counter()
            outputs.append(solve(k))
            elapsed += time.perf_counter() - start
        per_call.append(elapsed / max(count - 1, 1) * 1e6)
    per_call = per_call[1:]
    timing = Timing(
        median_us=statistics.median(per_call),
        min_us=min(per_call),
        max_us=max(per_call),
        repeats=repeats,
        number=count - 1,
    )
    return timing, outputs


def _iteration_stats(outputs: list[tuple[int, int]]) -> dict[str, Any]:
    iterations = [iters for _, iters in outputs]
    return {
        "iterations_median": statistics.median(iterations),
        "iterations_max": max(iterations),
        "solved": sum(status == _SOLVED for status, _ in outputs),
        "statuses": sorted({status_name(status) for status, _ in outputs}),
    }


def _warm_cold(
    cascade: TaskCascade, problems: list[list[LevelProblem]], repeats: int
) -> dict[str, Any]:
    """Per level: ``solve_problem`` warm (previous tick's result) vs cold, time and iterations."""
    levels = {}
    for index, sequence in enumerate(problems):
        if len(sequence) < 2:
            continue
        entry: dict[str, Any] = {"dimensions": list(cascade.dimensions[index][:3])}
        for label, cold in (("warm", False), ("cold", True)):
            timing, outputs = _time_sequence(
                lambda k, i=index, s=sequence, c=cold: cascade.solve_problem(i, s[k], cold=c),
                len(sequence),
                repeats,
            )
            entry[label] = {**timing, **_iteration_stats(outputs)}
        entry["cold_over_warm"] = entry["cold"]["median_us"] / entry["warm"]["median_us"]
        levels[f"level{index}"] = entry
    return levels


# --------------------------------------------------------------------------------------------
# solver comparison
# --------------------------------------------------------------------------------------------
def _inequality_form(problem: LevelProblem) -> dict[str, np.ndarray | None]:
    """P, q, G, h, A, b of ``qpsolvers.solve_qp`` for a level problem.

    l ≤ C z ≤ u becomes [C; −C] z ≤ [u; −l] without the rows whose bound is ±INFINITY (or
    infinite); the all-zero (padded) equality rows are dropped.
    """
    H, g, A, b, C, lower, upper = problem[:7]
    upper_rows = np.isfinite(upper) & (upper < _BOUND)
    lower_rows = np.isfinite(lower) & (lower > -_BOUND)
    G = np.vstack([C[upper_rows], -C[lower_rows]])
    h = np.concatenate([upper[upper_rows], -lower[lower_rows]])
    used = np.any(A != 0.0, axis=1)
    return {
        "P": H,
        "q": g,
        "G": G if G.shape[0] else None,
        "h": h if G.shape[0] else None,
        "A": A[used] if used.any() else None,
        "b": b[used] if used.any() else None,
    }


def _violation(form: dict[str, np.ndarray | None], z: np.ndarray) -> float:
    """max(G z − h, |A z − b|, 0) [units of x: the rows are unit-norm]."""
    worst = 0.0
    if form["G"] is not None:
        worst = max(worst, float(np.max(form["G"] @ z - form["h"])))
    if form["A"] is not None:
        worst = max(worst, float(np.max(np.abs(form["A"] @ z - form["b"]))))
    return worst


def _cost(problem: LevelProblem, z: np.ndarray) -> float:
    """½ zᵀHz + gᵀz."""
    return float(0.5 * z @ problem.H @ z + problem.g @ z)


def _solver_versions() -> dict[str, str | None]:
    versions = {}
    for package in ("qpsolvers", "quadprog", "daqp", "osqp", "proxsuite"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return versions


def _qpsolvers_call(solver: str, form: dict[str, Any]) -> Callable[[], np.ndarray | None]:
    """A no-argument call of ``qpsolvers.solve_qp`` (OSQP gets CSC matrices, built here)."""
    import qpsolvers

    options = QPSOLVERS[solver]
    arrays = dict(form)
    if solver == "osqp":
        import scipy.sparse as sparse

        for key in ("P", "G", "A"):
            if arrays[key] is not None:
                arrays[key] = sparse.csc_matrix(arrays[key])
    return lambda: qpsolvers.solve_qp(**arrays, solver=solver, **options)


def _fresh_proxsuite_call(problem: LevelProblem, settings: Any) -> Callable[[], np.ndarray]:
    """A no-argument ``proxsuite.proxqp.dense.solve`` of the padded problem, returning z.

    Raises RuntimeError (the status) when ProxSuite does not report the problem solved.
    """
    H, g, A, b, C, lower, upper = problem[:7]
    eq = (A, b) if A.shape[0] else (None, None)
    ineq = (C, lower, upper) if C.shape[0] else (None, None, None)

    def solve() -> np.ndarray:
        results = proxsuite.proxqp.dense.solve(
            H,
            g,
            *eq,
            *ineq,
            eps_abs=settings.eps_abs,
            eps_rel=settings.eps_rel,
            max_iter=settings.max_iter,
        )
        if results.info.status.value != _SOLVED:
            raise RuntimeError(status_name(results.info.status.value))
        return np.array(results.x)

    return solve


def _persistent_call(
    cascade: TaskCascade, index: int, problem: LevelProblem
) -> Callable[[], np.ndarray]:
    """A no-argument warm ``solve_problem`` on the cascade's own QP, returning z.

    Raises RuntimeError (the status) when the level is not solved; the cascade then starts
    the next solve of that level cold, as it does in a tick.
    """

    def solve() -> np.ndarray:
        status, _ = cascade.solve_problem(index, problem, cold=False)
        if status != _SOLVED:
            raise RuntimeError(status_name(status))
        return np.array(cascade.solvers[index].z)

    return solve


class _Guarded:
    """Call ``function()``; an exception gives None and is kept in :attr:`error`."""

    def __init__(self, function: Callable[[], np.ndarray | None]) -> None:
        self.function = function
        self.error: str | None = None

    def __call__(self) -> np.ndarray | None:
        try:
            return self.function()
        except Exception as error:  # a failing solver is reported, not fatal
            self.error = f"{type(error).__name__}: {error}"[:200]
            return None


def _compare(
    cascade: TaskCascade,
    problems: list[list[LevelProblem]],
    solutions: list[list[np.ndarray]],
    repeats: int,
) -> dict[str, Any]:
    """Per level, per solver: median solve time, max |z − z_ProxSuite|, max violation."""
    try:
        import qpsolvers

        available = set(qpsolvers.available_solvers)
        missing_reason = "not installed (qpsolvers does not list it)"
    except ImportError:
        available = set()
        missing_reason = "qpsolvers is not installed"
    try:
        daqp_cascade: TaskCascade | None = TaskCascade(
            cascade.n_x,
            cascade.task_rows,
            cascade.n_eq_hard,
            cascade.n_in_hard,
            cascade.soft_rows,
            mode=cascade.mode,
            epsilon=cascade.epsilon,
            settings=replace(cascade.settings, solver="daqp"),
        )
    except Exception:  # DAQP not installed: reported in the table
        daqp_cascade = None
    levels = {}
    for index, sequence in enumerate(problems):
        if len(sequence) < 2:
            continue
        references = solutions[index]
        forms = [_inequality_form(problem) for problem in sequence]
        entry: dict[str, Any] = {
            "variables": int(sequence[0].H.shape[0]),
            "equalities": 0 if forms[0]["A"] is None else int(forms[0]["A"].shape[0]),
            "inequalities": 0 if forms[0]["G"] is None else int(forms[0]["G"].shape[0]),
        }
        calls: dict[str, list[_Guarded] | str] = {
            "proxsuite persistent (warm)": [
                _Guarded(_persistent_call(cascade, index, problem)) for problem in sequence
            ],
            "daqp persistent (warm, the cascade's DAQP back-end)": (
                [_Guarded(_persistent_call(daqp_cascade, index, problem)) for problem in sequence]
                if daqp_cascade is not None
                else "DAQP is not installed"
            ),
            "proxsuite dense.solve (fresh)": [
                _Guarded(_fresh_proxsuite_call(problem, cascade.settings)) for problem in sequence
            ],
        }
        for solver in QPSOLVERS:
            name = f"{solver} (qpsolvers)"
            if solver in available:
                calls[name] = [_Guarded(_qpsolvers_call(solver, form)) for form in forms]
            else:
                calls[name] = missing_reason
        solvers: dict[str, Any] = {}
        for name, guarded in calls.items():
            if isinstance(guarded, str):
                solvers[name] = {"error": guarded}
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                timing, outputs = _time_sequence(lambda k, c=guarded: c[k](), len(guarded), repeats)
            good = [(k + 1, z) for k, z in enumerate(outputs) if z is not None]
            errors = sorted({call.error for call in guarded if call.error is not None})
            if len(good) < len(outputs) and not errors:  # qpsolvers warns and returns None
                first = next(k + 1 for k, z in enumerate(outputs) if z is None)
                with warnings.catch_warnings(record=True) as caught:
                    warnings.simplefilter("always")
                    guarded[first]()
                errors = [str(w.message)[:200] for w in caught[:1]] or errors
            solvers[name] = {
                **timing,
                "failed": len(outputs) - len(good),
                "errors": errors[:3],
                "max_abs_dz": max(
                    (float(np.max(np.abs(z - references[k]))) for k, z in good), default=None
                ),
                "max_violation": max((_violation(forms[k], z) for k, z in good), default=None),
                "max_cost_minus_proxsuite": max(
                    (_cost(sequence[k], z) - _cost(sequence[k], references[k]) for k, z in good),
                    default=None,
                ),
            }
            if not good:
                solvers[name]["error"] = "failed on every problem" + (
                    f" ({errors[0]})" if errors else ""
                )
        entry["solvers"] = solvers
        levels[f"level{index}"] = entry
    return levels


# --------------------------------------------------------------------------------------------
# the suite
# --------------------------------------------------------------------------------------------
def run(quick: bool = False) -> dict[str, Any]:
    """Ticks, per-level warm/cold solves and the solver comparison, for both scenarios."""
    repeats = 5 if quick else 9
    recorded = 8 if quick else 30
    ticks, warm_cold, solvers, recording = {}, {}, {}, {}
    for name in SNAPSHOTS:
        paper = build_scenario(load_scenario(name), name)
        snapshots = _snapshots(paper, name, 200)
        cascade_controller = _qp_controller(name)
        entry = {
            "paper": _time_ticks(paper.controller, snapshots, repeats),
            "cascade": _time_ticks(cascade_controller, snapshots, repeats),
        }
        entry["cascade_over_paper"] = entry["cascade"]["median_us"] / entry["paper"]["median_us"]
        try:
            daqp_controller = _with_solver(cascade_controller, "daqp")
            entry["cascade_daqp"] = _time_ticks(daqp_controller, snapshots, repeats)
            entry["cascade_daqp_over_paper"] = (
                entry["cascade_daqp"]["median_us"] / entry["paper"]["median_us"]
            )
        except Exception as error:  # DAQP not installed: reported, not fatal
            daqp_controller = None
            entry["cascade_daqp"] = {"error": f"{type(error).__name__}: {error}"[:200]}
        try:
            weighted = _weighted(cascade_controller)
            entry["weighted"] = _time_ticks(weighted, snapshots, repeats)
            entry["weighted_over_paper"] = (
                entry["weighted"]["median_us"] / entry["paper"]["median_us"]
            )
        except Exception as error:  # reported, not fatal
            entry["weighted"] = {"error": f"{type(error).__name__}: {error}"[:200]}
        entry["levels"] = cascade_controller.cascade.n_levels
        entry["mode"] = cascade_controller.cascade.mode
        ticks[name] = entry
        problems, solutions, recording[name] = _record(cascade_controller, snapshots, recorded)
        warm_cold[name] = _warm_cold(cascade_controller.cascade, problems, repeats)
        if daqp_controller is not None:
            fresh = _with_solver(cascade_controller, "daqp").cascade
            for level, entry_daqp in _warm_cold(fresh, problems, repeats).items():
                warm_cold[name][level]["daqp"] = entry_daqp
                warm_cold[name][level]["proxsuite_over_daqp_warm"] = (
                    warm_cold[name][level]["warm"]["median_us"] / entry_daqp["warm"]["median_us"]
                )
        solvers[name] = _compare(cascade_controller.cascade, problems, solutions, repeats)
    return {
        "qp_tick": ticks,
        "recording": recording,
        "level_warm_cold": warm_cold,
        "solver_comparison": solvers,
        "solver_options": QPSOLVERS,
        "solver_versions": _solver_versions(),
        "controller": "each scenario's [controller.qp] (build_scenario(..., controller='qp'))",
    }


def _range(timing: dict[str, Any]) -> str:
    return f"{timing['median_us']:.0f} µs ({timing['min_us']:.0f}–{timing['max_us']:.0f})"


def _health(timing: dict[str, Any]) -> str:
    if "failures_per_tick" not in timing:
        return ""
    return f" ({timing['failures_per_tick']:.2g}, {timing['held_fraction']:.0%})"


def _number(value: float | None) -> str:
    return "–" if value is None else f"{value:.1e}"


def table(result: dict[str, Any]) -> list[str]:
    """Markdown rows: ticks, warm/cold per level, solver comparison."""
    rows = [
        f"QP controller: {result['controller']}. Same consecutive snapshots for every controller.",
        "",
        "Failed: failed ProxSuite solves (retries included) and input errors per tick, as the "
        "cascade counts them; held: share of the ticks whose command was held (no level "
        "solved); both over the timed ticks.",
        "",
        "| case | paper tick | cascade tick (failed, held) | cascade / paper "
        "| DAQP cascade tick (failed, held), / paper "
        "| weighted tick (failed, held), / paper | cascade share in build+solve |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, entry in result["qp_tick"].items():
        weighted = entry["weighted"]
        weighted_text = (
            weighted["error"]
            if "error" in weighted
            else f"{_range(weighted)}{_health(weighted)}, {entry['weighted_over_paper']:.2f}"
        )
        share = result["recording"][name]["solve_share_median"]
        daqp = entry.get("cascade_daqp", {"error": "not run"})
        daqp_text = (
            daqp["error"]
            if "error" in daqp
            else f"{_range(daqp)}{_health(daqp)}, {entry['cascade_daqp_over_paper']:.2f}"
        )
        rows.append(
            f"| {name}, {entry['levels']} levels ({entry['mode']}) | {_range(entry['paper'])} "
            f"| {_range(entry['cascade'])}{_health(entry['cascade'])} "
            f"| {entry['cascade_over_paper']:.2f} | {daqp_text} | {weighted_text} "
            f"| {'–' if share is None else f'{share:.0%}'} |"
        )
    rows += [
        "",
        "Each level's problem as the cascade first poses it in a tick (before any relaxed "
        "retry), recorded over consecutive ticks; warm: from the previous tick's result (after "
        "an unsolved level the cascade starts cold), cold: equilibration recomputed, no guess.",
        "",
        "| level | (nz, n_eq, n_in) | first solve in the ticks | ProxSuite warm solve "
        "(iterations median/max) | ProxSuite cold solve (iterations median/max) | cold / warm "
        "| DAQP warm solve (iterations median/max) | ProxSuite warm / DAQP warm |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for name, levels in result["level_warm_cold"].items():
        first = result["recording"][name]["first_solve"]
        for level, entry in levels.items():
            warm, cold = entry["warm"], entry["cold"]
            statuses = ", ".join(
                f"{count} {status.removeprefix('PROXQP_')}"
                for status, count in first[level]["statuses"].items()
            )
            daqp = entry.get("daqp")
            daqp_text = (
                "– | –"
                if daqp is None
                else f"{_range(daqp['warm'])} ({daqp['warm']['iterations_median']:g}/"
                f"{daqp['warm']['iterations_max']}) | {entry['proxsuite_over_daqp_warm']:.2f}"
            )
            rows.append(
                f"| {name} {level} | {tuple(entry['dimensions'])} | {statuses} "
                f"| {_range(warm)} ({warm['iterations_median']:g}/{warm['iterations_max']}) "
                f"| {_range(cold)} ({cold['iterations_median']:g}/{cold['iterations_max']}) "
                f"| {entry['cold_over_warm']:.2f} | {daqp_text} |"
            )
    rows += [
        "",
        "The same problems, G z ≤ h form without the padded rows. z_ProxSuite: the cascade's "
        "first solve (converged or not, see above); Δcost: ½zᵀHz + gᵀz minus ProxSuite's "
        "(negative: a lower cost). Violation in the units of x (unit-norm rows).",
        "",
        "| level (vars, eq, ineq) | solver | median solve | max abs(z − z_ProxSuite) "
        "| max violation | max Δcost |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, levels in result["solver_comparison"].items():
        for level, entry in levels.items():
            label = (
                f"{name} {level} ({entry['variables']}, {entry['equalities']}, "
                f"{entry['inequalities']})"
            )
            for solver, outcome in entry["solvers"].items():
                if "error" in outcome:
                    rows.append(f"| {label} | {solver} | {outcome['error']} | – | – | – |")
                    continue
                failed = ""
                if outcome["failed"]:
                    reason = outcome["errors"][0][:60] if outcome["errors"] else "no reason given"
                    failed = f", failed on {outcome['failed']}/{outcome['number']} ({reason})"
                rows.append(
                    f"| {label} | {solver} | {_range(outcome)}{failed} "
                    f"| {_number(outcome['max_abs_dz'])} | {_number(outcome['max_violation'])} "
                    f"| {_number(outcome['max_cost_minus_proxsuite'])} |"
                )
    return rows


# --------------------------------------------------------------------------------------------
# interleaved ticks (by hand on a shared machine)
# --------------------------------------------------------------------------------------------
def _cpu_batch(
    controller: Any, snapshots: list[Measurement], ticks: dict[str, int], key: str, batch: int
) -> float:
    """CPU time per tick [µs] of ``batch`` consecutive ticks of ``controller``."""
    start = time.process_time()
    for _ in range(batch):
        controller.compute(snapshots[ticks[key] % len(snapshots)])
        ticks[key] += 1
    return (time.process_time() - start) / batch * 1e6


def interleaved_ticks(rounds: int = 25, batch: int = 20) -> dict[str, Any]:
    """CPU time per tick [µs] of the paper, cascade, DAQP-cascade and weighted controllers.

    The four controllers are timed batch by batch in turn (``batch`` consecutive snapshots
    each, ``rounds`` rounds after three untimed ones), with ``time.process_time``, so a
    loaded machine slows them alike and the ratios of the medians hold where
    :func:`run`'s wall-clock phases (one controller after the other) do not. Each
    controller is its own instance (its own tasks and state).

    Returns:
        Per scenario: the median CPU time per tick of each controller, its ratio to the
        paper's, and the cascades' failures over the run.
    """
    result: dict[str, Any] = {"rounds": rounds, "batch": batch}
    for name in SNAPSHOTS:
        paper = build_scenario(load_scenario(name), name)
        snapshots = _snapshots(paper, name, 200)
        controllers: dict[str, Any] = {"paper": paper.controller, "cascade": _qp_controller(name)}
        with contextlib.suppress(Exception):  # DAQP not installed: left out
            controllers["cascade_daqp"] = _with_solver(_qp_controller(name), "daqp")
        controllers["weighted"] = _weighted(_qp_controller(name))
        ticks = dict.fromkeys(controllers, 0)
        samples: dict[str, list[float]] = {key: [] for key in controllers}
        for round_ in range(3 + rounds):
            for key, controller in controllers.items():
                cpu = _cpu_batch(controller, snapshots, ticks, key, batch)
                if round_ >= 3:  # three untimed rounds first
                    samples[key].append(cpu)
        medians = {key: statistics.median(values) for key, values in samples.items()}
        result[name] = {
            "cpu_us": medians,
            "over_paper": {k: v / medians["paper"] for k, v in medians.items() if k != "paper"},
            "failures": {k: c.cascade.failures for k, c in controllers.items() if k != "paper"},
        }
    return result


def _former_module(revision: str, path: str, name: str) -> Any:
    """The module at ``path`` as of git ``revision``, loaded under ``name`` (beside today's)."""
    import importlib.util
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    source = subprocess.run(
        ["git", "show", f"{revision}:{path}"], check=True, capture_output=True, text=True
    ).stdout
    file = Path(tempfile.mkdtemp(prefix="bench_qp_")) / Path(path).name
    file.write_text(source)
    spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


#: The QP modules whose classes :func:`against_revision` takes from the former revision.
FORMER_MODULES = (
    "problem",
    "backends",
    "priority",
    "controller",
    "tasks",
    "force_task",
    "object_task",
    "constraints",
)


def against_revision(revision: str, rounds: int = 20, batch: int = 20) -> dict[str, Any]:
    """CPU time per tick [µs]: the paper's, this QP controller's, and that of ``revision``.

    The former controller is today's with the classes of ``revision``'s QP modules
    (:data:`FORMER_MODULES` of ``hrsm/control/qp/``, loaded beside today's): its own class
    (its level blocks rebuilt by the former module's block classes), its cascade's, and
    those of its tasks and limits. The three controllers are interleaved batch by batch as
    in :func:`interleaved_ticks`, so one process's load slows them alike. For the A/B of a
    change to those modules (the kinematics kernels, the state and the solvers are today's
    in both).
    """
    former_modules = {
        f"hrsm.control.qp.{module}": _former_module(
            revision, f"hrsm/control/qp/{module}.py", f"bench_qp_{module}"
        )
        for module in FORMER_MODULES
    }
    import hrsm.control.qp.constraints as constraints
    import hrsm.control.qp.tasks as tasks

    for former_module in former_modules.values():  # the row types shared by every module
        for shared in (constraints, tasks):
            for type_name in ("Constraint", "Interval", "Equality", "WitnessRows", "Residual"):
                if hasattr(former_module, type_name) and hasattr(shared, type_name):
                    setattr(former_module, type_name, getattr(shared, type_name))

    def swap(instance: object) -> None:
        """``instance`` made an instance of the former module's class of the same name."""
        former_module = former_modules.get(type(instance).__module__)
        if former_module is not None:
            instance.__class__ = getattr(former_module, type(instance).__name__)

    control = former_modules["hrsm.control.qp.controller"]
    result: dict[str, Any] = {"revision": revision, "rounds": rounds, "batch": batch}
    for name in SNAPSHOTS:
        paper = build_scenario(load_scenario(name), name)
        snapshots = _snapshots(paper, name, 200)
        controllers = {"paper": paper.controller, "new": _qp_controller(name)}
        former = _qp_controller(name)
        nx = former.state.nx
        # the blocks first: the former controller sorts its members by today's Task class
        former._blocks = [control._LevelBlock(level, nx) for level in former.levels]
        former._hard = control._HardBlock(nx, former.cascade.n_eq_hard, former.cascade.n_in_hard)
        for instance in [former, former.cascade, *former.limits]:
            swap(instance)
        for level in former.levels:
            for member in level:
                swap(member)
                swap(getattr(member, "limit", None))  # a SoftConstraint's limit
        controllers["former"] = former
        ticks = dict.fromkeys(controllers, 0)
        samples: dict[str, list[float]] = {key: [] for key in controllers}
        for round_ in range(3 + rounds):
            for key, controller in controllers.items():
                cpu = _cpu_batch(controller, snapshots, ticks, key, batch)
                if round_ >= 3:
                    samples[key].append(cpu)
        medians = {key: statistics.median(values) for key, values in samples.items()}
        result[name] = {
            "cpu_us": medians,
            "new_over_former": medians["new"] / medians["former"],
            "new_over_paper": medians["new"] / medians["paper"],
            "former_over_paper": medians["former"] / medians["paper"],
            "failures": {k: controllers[k].cascade.failures for k in ("new", "former")},
            "holds": {k: controllers[k].cascade.holds for k in ("new", "former")},
        }
    return result


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(
        prog="python -m benchmarks.bench_qp",
        description="Interleaved CPU-time ticks of the paper and QP controllers (by hand).",
    )
    parser.add_argument("--rounds", type=int, default=25, help="timed rounds (default 25)")
    parser.add_argument(
        "--against",
        metavar="REV",
        help="A/B: this QP controller against git revision REV's (FORMER_MODULES)",
    )
    arguments = parser.parse_args()
    if arguments.against:
        print(json.dumps(against_revision(arguments.against, arguments.rounds), indent=2))
    else:
        print(json.dumps(interleaved_ticks(arguments.rounds), indent=2))
