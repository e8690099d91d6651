"""Run a scenario into a folder: log, run.json, metrics.json, figures, report.md.

``run_scenario`` is what ``hrsm run`` calls; ``compare_scenario`` (``hrsm compare``) runs it
without and with impedance into ``DIR/no_impedance`` and ``DIR/impedance`` and writes
``DIR/comparison.md``; ``compare_controllers`` (``hrsm compare --controllers``) runs the
paper's controller and the QP controller into ``DIR/paper`` and ``DIR/qp``.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

from hrsm.analysis.metrics import compute_metrics
from hrsm.errors import RunInterrupted, SimulationDiverged
from hrsm.scenarios.builder import ScenarioSetup, build_scenario
from hrsm.scenarios.loader import load_scenario
from hrsm.sim.interrupts import interrupt_signal_name
from hrsm.sim.log import atomic_write
from hrsm.sim.run_folder import StagedRunFolder, mark_interrupted

__all__ = [
    "RunOutcome",
    "compare_controllers",
    "compare_scenario",
    "paper_claims",
    "qp_claims",
    "run_scenario",
]

METRICS_FILE = "metrics.json"


@dataclass
class RunOutcome:
    """What a scenario run left.

    Attributes:
        path: The run folder.
        status: ``completed`` or ``diverged``.
        metrics: The contents of ``metrics.json``.
        failure: The divergence message, or None.
    """

    path: Path
    status: str
    metrics: dict[str, Any]
    failure: str | None = None


def _write_json(path: Path, data: dict[str, Any]) -> None:
    text = json.dumps(data, indent=2, sort_keys=False, default=float).encode("utf-8")
    atomic_write(path, lambda stream: stream.write(text), ".json")


def _figures_and_report(
    setup: ScenarioSetup, log: dict, info: dict, metrics: dict, out: Path, notes: list[str]
) -> None:
    from hrsm.analysis.figures import make_figures
    from hrsm.analysis.report import write_report

    figures = make_figures(log, info, setup.metrics, out / "figures")
    write_report(out, metrics, setup.metrics, figures, list(setup.scenario.choices), notes)


_Result = TypeVar("_Result")


def _in_staged_folder(
    out_dir: str | os.PathLike[str],
    work: Callable[[Path], _Result],
    rebase: Callable[[_Result, StagedRunFolder], _Result],
) -> _Result:
    """Run ``work(folder)`` in a fresh folder and move it to ``out_dir`` when it returns.

    ``out_dir`` is checked (and its parent created) before ``work`` starts; an error in
    ``work`` leaves ``out_dir`` as it was; SIGINT or SIGTERM moves what was written into place,
    marked ``interrupted`` (see :mod:`hrsm.sim.run_folder`), and raises
    :class:`RunInterrupted` naming where it is.
    """
    staging = StagedRunFolder(out_dir)
    try:
        result = work(staging.path)
    except KeyboardInterrupt as interrupt:
        _commit_interrupted(staging, interrupt)
        raise  # nothing was saved: the destination is as it was
    except BaseException:
        staging.discard()
        raise
    staging.commit()
    return rebase(result, staging)


def _commit_interrupted(staging: StagedRunFolder, interrupt: KeyboardInterrupt) -> None:
    """Move an interrupted run into place and raise RunInterrupted; return if nothing to keep."""
    signal_name = interrupt_signal_name(interrupt)
    time = None
    folder = staging.path
    if isinstance(interrupt, RunInterrupted):
        signal_name, time = interrupt.signal_name, interrupt.time
        if interrupt.path is not None and Path(interrupt.path).is_relative_to(staging.path):
            folder = Path(interrupt.path)
    reached = mark_interrupted(folder, signal_name, time, METRICS_FILE)
    if reached is None and not any(staging.path.glob("*/run.json")):  # nothing simulated yet
        staging.discard()
        return
    staging.commit()
    raise RunInterrupted(
        time if time is not None else (reached if reached is not None else float("nan")),
        signal_name,
        getattr(interrupt, "result", None),
        staging.rebase(folder),
    ) from None


def _rebase_outcomes(
    result: tuple[RunOutcome, RunOutcome, Path], staging: StagedRunFolder
) -> tuple[RunOutcome, RunOutcome, Path]:
    a, b, path = result
    return (
        replace(a, path=staging.rebase(a.path)),
        replace(b, path=staging.rebase(b.path)),
        staging.rebase(path),
    )


def run_scenario(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    impedance: bool | None = None,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
    figures: bool = True,
    view: bool = False,
    controller: str | None = None,
) -> RunOutcome:
    """Load, build, simulate and report one scenario run into ``out_dir``.

    The run is written into a fresh folder and moved to ``out_dir`` at the end, replacing a
    previous run there as a whole (see :mod:`hrsm.sim.run_folder`); a bad ``out_dir`` is
    refused before anything is simulated. Arguments as for :func:`_run_scenario_into`.

    Raises:
        RunFolderError: ``out_dir`` is a file, not an hrsm folder, or not writable.
        RunInterrupted: SIGINT or SIGTERM; the partial run is in ``out_dir``, marked
            ``interrupted``.
    """
    options = {
        "impedance": impedance,
        "duration": duration,
        "seed": seed,
        "progress": progress,
        "figures": figures,
        "view": view,
        "controller": controller,
    }
    return _in_staged_folder(
        out_dir,
        lambda folder: _run_scenario_into(source, folder, **options),  # type: ignore[arg-type]
        lambda outcome, staging: replace(outcome, path=staging.destination),
    )


def _run_scenario_into(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    impedance: bool | None = None,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
    figures: bool = True,
    view: bool = False,
    controller: str | None = None,
) -> RunOutcome:
    """Load, build, simulate and report one scenario run.

    A run that diverges still writes its partial log, metrics, figures and report, and
    returns with ``status = "diverged"`` (the CLI exits non-zero).

    Args:
        source: ``scenario1``, ``scenario2`` or a TOML path.
        out_dir: The run folder.
        impedance: Override the file's ``controller.impedance``.
        duration: Override the duration [s].
        seed: Override the seed.
        progress: Show a progress bar.
        figures: Write figures, report.md and replay.html.
        view: Stream the run to a meshcat browser view (about 30 frames per second).
        controller: ``"paper"`` or ``"qp"`` (default: the file's ``controller.kind``).
    """
    scenario = load_scenario(source)
    setup = build_scenario(
        scenario,
        str(source),
        impedance=impedance,
        duration=duration,
        seed=seed,
        controller=controller,
    )
    out = Path(out_dir)
    simulator = setup.simulator()
    failure = None
    live = None
    if view:
        from hrsm.viz import LiveView

        live = LiveView(setup.world, open_browser=True, q0=setup.q0)
    try:
        result = simulator.run(
            setup.q0,
            duration=setup.duration,
            out_dir=out,
            progress=progress,
            observer=None if live is None else live.update,
        )
    except SimulationDiverged as error:
        result = error.result
        failure = str(error)
    finally:
        if live is not None:
            live.close()
    log, info = result.log, result.info
    metrics = compute_metrics(setup.world, log, info, setup.metrics)
    metrics = {
        "scenario": scenario.name,
        "controller": setup.controller_kind,
        "impedance": setup.impedance,
        "status": info["status"],
        "failure": failure,
        **metrics,
    }
    if setup.controller_kind == "qp":
        cascade = setup.controller.cascade  # type: ignore[union-attr]
        metrics["qp_failures"] = int(cascade.failures)
        metrics["qp_holds"] = int(cascade.holds)
        metrics["qp_warm_retries"] = int(cascade.warm_retries)
        metrics["qp_events"] = [event._asdict() for event in cascade.events[:20]]
    _write_json(out / METRICS_FILE, metrics)
    if figures:
        from hrsm.viz import write_replay_html

        notes = [failure] if failure else []
        _figures_and_report(setup, log, info, metrics, out, notes)
        write_replay_html(out)
    return RunOutcome(out, info["status"], metrics, failure)


def paper_claims(
    scenario: str, without: dict[str, Any], with_: dict[str, Any]
) -> list[tuple[str, bool | None, str]]:
    """The paper's claims for a scenario, checked on our two runs: (claim, met, evidence)."""

    def ratio(key: str) -> float | None:
        a, b = without.get(key), with_.get(key)
        if a in (None, 0) or b is None:
            return None
        return b / a

    claims: list[tuple[str, bool | None, str]] = []
    transitions = ratio("contact_transitions")
    claims.append(
        (
            "At most half the contact transitions with impedance",
            None if transitions is None else transitions <= 0.5,
            f"{with_.get('contact_transitions')} vs {without.get('contact_transitions')} "
            f"(ratio {transitions:.2f})"
            if transitions is not None
            else "n/a",
        )
    )
    peak = ratio("peak_normal_force_N")
    claims.append(
        (
            "At most a third of the unfiltered peak force with impedance",
            None if peak is None else peak <= 1.0 / 3.0,
            f"{with_.get('peak_normal_force_N', 0):.1f} N vs "
            f"{without.get('peak_normal_force_N', 0):.1f} N (ratio {peak:.2f})"
            if peak is not None
            else "n/a",
        )
    )
    if scenario == "scenario1":
        phases = with_.get("force_phases") or []
        if phases and phases[-1].get("mean_N") is not None:
            mean = phases[-1]["mean_N"]
            claims.append(
                (
                    "Link-14 force mean within 10 ± 1 N over the last 5 s (noise on)",
                    abs(mean - phases[-1]["target_N"]) <= 1.0,
                    f"{mean:.2f} N",
                )
            )
        for key, label in (
            ("ee_position_rmse_m", "Lower end-effector position RMSE with impedance"),
            ("ee_velocity_rmse_mps", "Lower end-effector velocity RMSE with impedance"),
        ):
            a, b = without.get(key), with_.get(key)
            claims.append((label, None if a is None or b is None else b < a, f"{b} vs {a}"))
    if scenario == "scenario2":
        phases = with_.get("force_phases") or []
        for phase in phases:
            if phase.get("target_N") and phase.get("mean_N") is not None:
                error = abs(phase["mean_N"] - phase["target_N"]) / phase["target_N"]
                claims.append(
                    (
                        f"End-effector force within 15 % of {phase['target_N']:g} N over the "
                        f"last 5 s of [{phase['t0']:g}, {phase['t1']:g}) s",
                        error <= 0.15,
                        f"{phase['mean_N']:.2f} N",
                    )
                )
        checks = (
            ("grip_contact_fraction", "Object held by >= 2 links (fraction >= 0.95)", 0.95, True),
            ("object_position_error_final_m", "Final object position error < 0.05 m", 0.05, False),
            ("object_position_error_max_m", "Max object position error < 0.15 m", 0.15, False),
            ("min_obstacle_distance_m", "Min distance to further obstacles > 0", 0.0, True),
            ("min_self_distance_m", "Min self distance > 0", 0.0, True),
            ("base_attitude_max_deg", "Base attitude deviation < 1 deg", 1.0, False),
        )
        for key, label, bound, above in checks:
            value = with_.get(key)
            met = None if value is None else (value >= bound if above else value < bound)
            claims.append((label, met, "n/a" if value is None else f"{value:.4g}"))
    penetration = with_.get("max_penetration_m")
    claims.append(
        (
            "Penetration below 5 mm with impedance",
            None if penetration is None else penetration < 5e-3,
            f"{penetration * 1e3:.2f} mm" if penetration is not None else "n/a",
        )
    )
    return claims


def _write_comparison(
    source: str | os.PathLike[str],
    out: Path,
    outcomes: tuple[RunOutcome, RunOutcome],
    title: str,
    claims: list[tuple[str, bool | None, str]],
    captions: tuple[str, str] | None = None,
) -> Path:
    """Side-by-side figures of two finished runs and ``out/comparison.md``."""
    from hrsm.analysis.figures import make_comparison_figures
    from hrsm.analysis.report import write_comparison
    from hrsm.sim.log import load_run

    setup = build_scenario(load_scenario(source), str(source))
    runs = {}
    for label, outcome in zip(("without", "with"), outcomes, strict=True):
        record = load_run(outcome.path)
        runs[label] = (record.log, record.info)
    extra = {} if captions is None else {"captions": captions}
    figures = make_comparison_figures(runs, setup.metrics, out / "figures", **extra)
    a, b = outcomes
    return write_comparison(out, a.metrics, b.metrics, figures, title, claims, **extra)


def compare_scenario(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run without and with impedance into ``out_dir``, then write ``comparison.md``.

    Written into a fresh folder moved into place at the end, as :func:`run_scenario`.

    Returns:
        (without, with, path of comparison.md).
    """
    common = {"duration": duration, "seed": seed, "progress": progress}
    return _in_staged_folder(
        out_dir,
        lambda folder: _compare_scenario_into(source, folder, **common),  # type: ignore[arg-type]
        _rebase_outcomes,
    )


def _compare_scenario_into(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run without and with impedance, then write ``comparison.md``.

    Returns:
        (without, with, path of comparison.md).
    """
    out = Path(out_dir)
    without = run_scenario(
        source,
        out / "no_impedance",
        impedance=False,
        duration=duration,
        seed=seed,
        progress=progress,
    )
    with_ = run_scenario(
        source,
        out / "impedance",
        impedance=True,
        duration=duration,
        seed=seed,
        progress=progress,
    )
    scenario = load_scenario(source)
    claims = paper_claims(scenario.name, without.metrics, with_.metrics)
    path = _write_comparison(
        source, out, (without, with_), f"{scenario.name}: {scenario.description}", claims
    )
    return without, with_, path


def qp_claims(
    scenario: str, paper: dict[str, Any], qp: dict[str, Any], safety_distance: float | None
) -> list[tuple[str, bool | None, str]]:
    """The [scenarios] claims checked on the QP run, and the QP's own: (claim, met, evidence).

    Args:
        scenario: The scenario's name.
        paper: metrics.json of the paper controller's run.
        qp: metrics.json of the QP run.
        safety_distance: d_safe of the QP's obstacle barriers [m], or None.
    """
    claims = [c for c in paper_claims(scenario, paper, qp) if "impedance" not in c[0].lower()]
    claims.append(
        (
            "No QP failure (every level solved, none relaxed or held)",
            qp.get("qp_failures") == 0 and qp.get("qp_holds") == 0,
            f"{qp.get('qp_failures')} failures, {qp.get('qp_holds')} holds",
        )
    )
    distance = qp.get("min_obstacle_distance_m")
    if safety_distance is not None and distance is not None:
        claims.append(
            (
                f"Min obstacle distance >= d_safe - 1 mm ({safety_distance - 1e-3:.3f} m)",
                distance >= safety_distance - 1e-3,
                f"{distance:.4f} m",
            )
        )
    penetration = qp.get("max_penetration_m")
    claims.append(
        (
            "Penetration below 5 mm",
            None if penetration is None else penetration < 5e-3,
            "n/a" if penetration is None else f"{penetration * 1e3:.2f} mm",
        )
    )
    return claims


def compare_controllers(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run the paper's controller and the QP into ``out_dir``; write comparison.md.

    Written into a fresh folder moved into place at the end, as :func:`run_scenario`.

    Returns:
        (paper run, QP run, path of comparison.md).
    """
    common = {"duration": duration, "seed": seed, "progress": progress}
    return _in_staged_folder(
        out_dir,
        lambda folder: _compare_controllers_into(source, folder, **common),  # type: ignore[arg-type]
        _rebase_outcomes,
    )


def _compare_controllers_into(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run the paper's controller (with impedance) and the QP controller; write comparison.md.

    Returns:
        (paper run, QP run, path of comparison.md).
    """
    out = Path(out_dir)
    common = {"duration": duration, "seed": seed, "progress": progress}
    paper = run_scenario(source, out / "paper", controller="paper", **common)  # type: ignore[arg-type]
    qp = run_scenario(source, out / "qp", controller="qp", **common)  # type: ignore[arg-type]
    scenario = load_scenario(source)
    section = scenario.controller.qp
    safety = None
    if section is not None:
        obstacle = [b.safety_distance for b in section.barriers if b.obstacles]
        safety = min(obstacle) if obstacle else None
    path = _write_comparison(
        source,
        out,
        (paper, qp),
        f"{scenario.name}: paper controller against the task-priority QP",
        qp_claims(scenario.name, paper.metrics, qp.metrics, safety),
        ("(a) paper controller (eq. 64)", "(b) task-priority QP"),
    )
    return paper, qp, path
