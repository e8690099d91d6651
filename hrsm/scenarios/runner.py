"""Run a scenario into a folder: log, run.json, metrics.json, figures, report.md.

``run_scenario`` is what ``hrsm run`` calls; ``compare_scenario`` (``hrsm compare``) runs the
file's own ``[compare]`` arms into ``DIR/<arm>`` (:mod:`hrsm.scenarios.arms`) or, without one,
runs it without and with impedance into ``DIR/no_impedance`` and ``DIR/impedance``, and writes
``DIR/comparison.md``; ``compare_controllers`` (``hrsm compare --controllers``) runs the
paper's controller and the QP controller into ``DIR/paper`` and ``DIR/qp``. Each comparison
checks the scenario file's ``[[claims]]`` on its two runs, named by these arms.
"""

from __future__ import annotations

import functools
import json
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, TypeVar

from hrsm.analysis.claims import ClaimResult, evaluate_claims
from hrsm.analysis.metrics import MetricsSpec, compute_metrics
from hrsm.errors import RunInterrupted, SimulationDiverged
from hrsm.scenarios.arms import ArmScenario, arm_scenarios
from hrsm.scenarios.builder import (
    ScenarioSetup,
    build_claims,
    build_metrics_spec,
    build_scenario,
)
from hrsm.scenarios.loader import load_scenario
from hrsm.scenarios.schema import ScenarioFile
from hrsm.sim.interrupts import interrupt_signal_name
from hrsm.sim.log import atomic_write
from hrsm.sim.run_folder import StagedRunFolder, mark_interrupted

__all__ = [
    "RunOutcome",
    "compare_controllers",
    "compare_scenario",
    "run_scenario",
]

METRICS_FILE = "metrics.json"
#: An arm's scenario file in its run folder (``hrsm compare`` with a ``[compare]`` table).
ARM_SCENARIO_FILE = "scenario.toml"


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


#: What a run is given: a packaged name, a TOML path, or a validated scenario.
Source = str | os.PathLike[str] | ScenarioFile


def _scenario_of(source: Source) -> tuple[ScenarioFile, str]:
    """The validated scenario and its name for messages."""
    if isinstance(source, ScenarioFile):
        return source, source.name
    return load_scenario(source), str(source)


def run_scenario(
    source: Source,
    out_dir: str | os.PathLike[str],
    *,
    impedance: bool | None = None,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
    figures: bool = True,
    view: bool = False,
    controller: str | None = None,
    record: Mapping[str, Any] | None = None,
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
    work = functools.partial(
        _run_scenario_into,
        source,
        impedance=impedance,
        duration=duration,
        seed=seed,
        progress=progress,
        figures=figures,
        view=view,
        controller=controller,
        record=record,
    )
    return _in_staged_folder(
        out_dir, work, lambda outcome, staging: replace(outcome, path=staging.destination)
    )


def _run_scenario_into(
    source: Source,
    out_dir: str | os.PathLike[str],
    *,
    impedance: bool | None = None,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
    figures: bool = True,
    view: bool = False,
    controller: str | None = None,
    record: Mapping[str, Any] | None = None,
) -> RunOutcome:
    """Load, build, simulate and report one scenario run.

    A run that diverges still writes its partial log, metrics, figures and report, and
    returns with ``status = "diverged"`` (the CLI exits non-zero).

    Args:
        source: ``scenario1``, ``scenario2``, a TOML path, or a validated scenario.
        out_dir: The run folder.
        impedance: Override the file's ``controller.impedance``.
        duration: Override the duration [s].
        seed: Override the seed.
        progress: Show a progress bar.
        figures: Write figures, report.md and replay.html.
        view: Stream the run to a meshcat browser view (about 30 frames per second).
        controller: ``"paper"`` or ``"qp"`` (default: the file's ``controller.kind``).
        record: Further entries of run.json's ``description`` (a comparison arm's changes).
    """
    scenario, name = _scenario_of(source)
    setup = build_scenario(
        scenario,
        name,
        impedance=impedance,
        duration=duration,
        seed=seed,
        controller=controller,
    )
    out = Path(out_dir)
    simulator = setup.simulator(record)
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
    # the controller's own counters and events, under its kind (qp_failures, ...)
    for key, value in setup.controller.summary().items():
        metrics[f"{setup.controller_kind}_{key}"] = value
    _write_json(out / METRICS_FILE, metrics)
    if figures:
        from hrsm.viz import write_replay_html

        notes = [failure] if failure else []
        _figures_and_report(setup, log, info, metrics, out, notes)
        write_replay_html(out)
    return RunOutcome(out, info["status"], metrics, failure)


def _write_comparison(
    out: Path,
    outcomes: dict[str, RunOutcome],
    spec: MetricsSpec,
    title: str,
    claims: list[ClaimResult],
    captions: tuple[str, str] | None = None,
) -> Path:
    """Side-by-side figures of two finished runs (by arm, (a) first) and ``out/comparison.md``."""
    from hrsm.analysis.figures import make_comparison_figures
    from hrsm.analysis.report import write_comparison
    from hrsm.sim.log import load_run

    runs = {}
    for arm, outcome in outcomes.items():
        record = load_run(outcome.path)
        runs[arm] = (record.log, record.info)
    extra = {} if captions is None else {"captions": captions}
    figures = make_comparison_figures(runs, spec, out / "figures", **extra)
    a, b = outcomes.values()
    return write_comparison(out, a.metrics, b.metrics, figures, title, claims, **extra)


def compare_scenario(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run the file's two arms into ``out_dir``, then write ``comparison.md``.

    The arms are the file's ``[compare]`` (``DIR/<arm>/`` each, :mod:`hrsm.scenarios.arms`),
    or without it the paper controller without and with impedance (``DIR/no_impedance``,
    ``DIR/impedance``). Written into a fresh folder moved into place at the end, as
    :func:`run_scenario`; both arms of a ``[compare]`` are validated before either runs.

    Returns:
        (arm (a), arm (b), path of comparison.md).

    Raises:
        ScenarioError: the file, or an arm's scenario, is invalid (nothing is written).
    """
    scenario = load_scenario(source)
    if scenario.compare is None:
        work = functools.partial(
            _compare_scenario_into, source, duration=duration, seed=seed, progress=progress
        )
    else:
        arms = arm_scenarios(scenario, str(source))
        work = functools.partial(
            _compare_arms_into, scenario, arms, duration=duration, seed=seed, progress=progress
        )
    return _in_staged_folder(out_dir, work, _rebase_outcomes)


def _compare_runs(
    out: Path,
    scenario: ScenarioFile,
    runs: Mapping[str, Callable[[Path], RunOutcome]],
    spec: MetricsSpec,
    title: str,
    captions: tuple[str, str] | None = None,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run each arm into ``out/<arm>``, check the file's claims on them, write comparison.md."""
    claims = build_claims(scenario)
    outcomes = {arm: run(out / arm) for arm, run in runs.items()}
    results = evaluate_claims(claims, {arm: o.metrics for arm, o in outcomes.items()})
    path = _write_comparison(out, outcomes, spec, title, results, captions)
    first, second = outcomes.values()
    return first, second, path


def _compare_scenario_into(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run without and with impedance, then write ``comparison.md``.

    The file's claims are checked on the arms ``"no_impedance"`` and ``"impedance"``.

    Returns:
        (without, with, path of comparison.md).
    """
    scenario = load_scenario(source)
    run = functools.partial(run_scenario, source, duration=duration, seed=seed, progress=progress)
    return _compare_runs(
        Path(out_dir),
        scenario,
        {
            "no_impedance": functools.partial(run, impedance=False),
            "impedance": functools.partial(run, impedance=True),
        },
        build_metrics_spec(scenario, scenario.controller.kind),
        f"{scenario.name}: {scenario.description}",
    )


def _compare_arms_into(
    scenario: ScenarioFile,
    arms: tuple[ArmScenario, ArmScenario],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run the file's ``[compare]`` arms into ``out_dir/<arm>``, then write ``comparison.md``.

    Each arm's folder keeps its scenario as ``scenario.toml`` (also when the run is
    interrupted) and its changes in run.json's ``description.compare_arm``; the file's claims
    are checked on the arms' names.

    Returns:
        (arm (a), arm (b), path of comparison.md).
    """

    def run(arm: ArmScenario, out: Path) -> RunOutcome:
        try:
            return run_scenario(
                arm.scenario,
                out,
                duration=duration,
                seed=seed,
                progress=progress,
                record={"compare_arm": arm.record()},
            )
        finally:
            if out.is_dir():
                (out / ARM_SCENARIO_FILE).write_text(arm.text, encoding="utf-8")

    first, second = arms
    return _compare_runs(
        Path(out_dir),
        scenario,
        {arm.name: functools.partial(run, arm) for arm in arms},
        build_metrics_spec(scenario, scenario.controller.kind),
        f"{scenario.name}: {first.name} against {second.name}",
        (f"(a) {first.name}", f"(b) {second.name}"),
    )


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
    work = functools.partial(
        _compare_controllers_into, source, duration=duration, seed=seed, progress=progress
    )
    return _in_staged_folder(out_dir, work, _rebase_outcomes)


def _compare_controllers_into(
    source: str | os.PathLike[str],
    out_dir: str | os.PathLike[str],
    *,
    duration: float | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> tuple[RunOutcome, RunOutcome, Path]:
    """Run the paper's controller (with impedance) and the QP controller; write comparison.md.

    The file's claims are checked on the arms ``"paper"`` and ``"qp"``.

    Returns:
        (paper run, QP run, path of comparison.md).
    """
    scenario = load_scenario(source)
    run = functools.partial(run_scenario, source, duration=duration, seed=seed, progress=progress)
    return _compare_runs(
        Path(out_dir),
        scenario,
        {
            "paper": functools.partial(run, controller="paper"),
            "qp": functools.partial(run, controller="qp"),
        },
        build_metrics_spec(scenario, "paper"),
        f"{scenario.name}: paper controller against the task-priority QP",
        ("(a) paper controller (eq. 64)", "(b) task-priority QP"),
    )
