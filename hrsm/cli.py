"""The ``hrsm`` command line.

Every command has ``--help``. Exit codes: 0 done; 2 an error hrsm detected (bad parameters,
bad files, an unusable ``--out``: one line naming the problem, no traceback); 3 a run (or
either run of a comparison) stopped early and saved what it had; 130 (SIGINT, Ctrl-C) or 143
(SIGTERM) an interrupted run, saved and marked ``interrupted``, with one line saying where.
"""

from __future__ import annotations

import contextlib
import dataclasses
import functools
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Annotated, Any

import typer

from hrsm.errors import HrsmError, RunInterrupted, Terminated

app = typer.Typer(
    help="hrsm: control and simulation of hyper-redundant space manipulators.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


def _print_version(value: bool) -> None:
    if value:
        from hrsm import __version__

        typer.echo(f"hrsm {__version__}")
        raise typer.Exit()


@app.callback()
def _options(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_print_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """hrsm: control and simulation of hyper-redundant space manipulators."""


def _fail(error: HrsmError) -> None:
    typer.echo(f"error: {error}", err=True)
    raise typer.Exit(code=2)


#: Exit code of a run that stopped early (diverged) and saved what it had.
EXIT_STOPPED_EARLY = 3


@contextlib.contextmanager
def _handled() -> Iterator[None]:
    """HrsmError -> exit 2; SIGINT/SIGTERM -> one line saying where the partial run is."""
    from hrsm.sim.interrupts import sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():
            yield
    except HrsmError as error:
        _fail(error)
    except RunInterrupted as interrupt:
        where = f": the partial run is in {interrupt.path}" if interrupt.path else ""
        typer.echo(f"{interrupt}{where} (status 'interrupted')", err=True)
        raise typer.Exit(code=interrupt.exit_code) from None
    except KeyboardInterrupt as interrupt:  # before a run started: nothing to save
        terminated = isinstance(interrupt, Terminated)
        typer.echo(f"interrupted by {'SIGTERM' if terminated else 'SIGINT'}", err=True)
        raise typer.Exit(code=143 if terminated else 130) from None


def _out_option(value: str | None) -> Path | None:
    """``--out``: None for the default; an empty path is refused (it would mean '.')."""
    if value is None:
        return None
    if not value.strip():
        raise typer.BadParameter("an empty path would write into the current folder")
    return Path(value)


@app.command()
def urdf(
    check: Annotated[
        bool, typer.Option("--check", help="Fail if the committed files differ from the tables.")
    ] = False,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Folder (default: urdf/ in a clone of hrsm, else the current directory)",
            parser=_out_option,
        ),
    ] = None,
) -> None:
    """Generate hrsm_scenario{1,2}.urdf from the paper's tables (or check them)."""
    from hrsm.model.urdf import check_paper_urdfs, write_paper_urdfs

    if check:
        problems = check_paper_urdfs(out)
        for problem in problems:
            typer.echo(problem, err=True)
        if problems:
            raise typer.Exit(code=1)
        typer.echo("urdf: both files match the parameter tables")
        return
    for path in write_paper_urdfs(out):
        typer.echo(f"wrote {path}")


@app.command()
def info() -> None:
    """Print a summary of both paper models, with fixed and attitude-free base."""
    from hrsm.model import Robot

    try:
        for scenario in (1, 2):
            for base in ("fixed", "attitude"):
                typer.echo("\n".join(Robot.paper(scenario, base).summary().lines()))
    except HrsmError as error:
        _fail(error)


_SCENARIO_HELP = "scenario1, scenario2, or a path to a scenario TOML file"


def _print_metrics(metrics: dict) -> None:
    keys = (
        "status",
        "contact_transitions",
        "peak_normal_force_N",
        "ee_position_rmse_m",
        "object_position_error_final_m",
        "grip_contact_fraction",
        "max_penetration_m",
        "base_attitude_max_deg",
        "min_obstacle_distance_m",
        "qp_failures",
        "realtime_factor",
    )
    for key in keys:
        value = metrics.get(key)
        if value is not None:
            typer.echo(f"  {key}: {value:.4g}" if isinstance(value, float) else f"  {key}: {value}")
    for phase in metrics.get("force_phases") or []:
        if phase.get("mean_N") is not None:
            window = min(5.0, phase["t1"] - phase["t0"])
            typer.echo(
                f"  force {phase['t0']:g}-{phase['t1']:g} s: target {phase['target_N']:g} N, "
                f"mean {phase['mean_N']:.3g} N, rmse {phase['rmse_N']:.3g} N "
                f"(last {window:g} s)"
            )


@app.command()
def run(
    scenario: Annotated[str, typer.Argument(help=_SCENARIO_HELP)],
    no_impedance: Annotated[
        bool, typer.Option("--no-impedance", help="Switch the impedance off (the paper's case)")
    ] = False,
    controller: Annotated[
        str | None,
        typer.Option(
            "--controller",
            help="'paper' (eq. 64) or 'qp' (task-priority QP); default: the file's kind",
        ),
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Simulated time [s] (default: the file's)")
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", min=0, help="Sensor-noise seed (>= 0)")
    ] = None,
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Run folder (default runs/<scenario>)", parser=_out_option),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar")] = False,
    view: Annotated[
        bool, typer.Option("--view", help="Stream the run to meshcat in the browser")
    ] = False,
) -> None:
    """Simulate a scenario; write log.npz, run.json, metrics.json, figures/, report.md."""
    from hrsm.errors import ScenarioError
    from hrsm.scenarios import run_scenario

    with _handled():
        if controller not in (None, "paper", "qp"):
            raise ScenarioError(
                scenario, "--controller", f"{controller!r}: expected 'paper' or 'qp'"
            )
        name = Path(scenario).stem
        suffix = ("_qp" if controller == "qp" else "") + ("_no_impedance" if no_impedance else "")
        folder = out or Path("runs") / (name + suffix)
        outcome = run_scenario(
            scenario,
            folder,
            impedance=False if no_impedance else None,
            duration=duration,
            seed=seed,
            progress=not quiet,
            view=view,
            controller=controller,
        )
    typer.echo(f"{outcome.path}: {outcome.status}")
    _print_metrics(outcome.metrics)
    if outcome.failure:
        typer.echo(f"error: {outcome.failure}", err=True)
        raise typer.Exit(code=EXIT_STOPPED_EARLY)


@app.command()
def compare(
    scenario: Annotated[str, typer.Argument(help=_SCENARIO_HELP)],
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Folder (default runs/<scenario>)", parser=_out_option),
    ] = None,
    duration: Annotated[
        float | None, typer.Option("--duration", help="Simulated time [s] (default: the file's)")
    ] = None,
    seed: Annotated[
        int | None, typer.Option("--seed", min=0, help="Sensor-noise seed (>= 0)")
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar")] = False,
    controllers: Annotated[
        bool,
        typer.Option(
            "--controllers",
            help=(
                "Compare the paper controller with the QP instead (DIR/{paper,qp}/; the "
                "file's [compare] is not used)"
            ),
        ),
    ] = False,
) -> None:
    """Run the file's two arms; write DIR/<arm>/ for each and DIR/comparison.md.

    The arms are the file's [compare] table (arms = ["a", "b"], each with its set/unset keys),
    or without one the paper controller without and with impedance
    (DIR/{no_impedance,impedance}/); --controllers runs the paper controller and the QP.
    """
    from hrsm.scenarios import compare_controllers, compare_scenario, load_scenario

    stem = Path(scenario).stem
    folder = out or Path("runs") / (stem + "_controllers" if controllers else stem)
    compare_runs = compare_controllers if controllers else compare_scenario
    with _handled():
        labels = ("paper controller", "QP controller")
        if not controllers:
            own = load_scenario(scenario).compare  # the file's own arms, named by it
            labels = (
                ("without impedance", "with impedance")
                if own is None
                else (own.arms[0], own.arms[1])
            )
        first, second, path = compare_runs(
            scenario, folder, duration=duration, seed=seed, progress=not quiet
        )
    for label, outcome in zip(labels, (first, second), strict=True):
        typer.echo(f"{label}: {outcome.path} ({outcome.status})")
        _print_metrics(outcome.metrics)
    typer.echo(f"wrote {path}")
    failures = [(label, o) for label, o in zip(labels, (first, second), strict=True) if o.failure]
    for label, outcome in failures:
        typer.echo(f"error: {label}: {outcome.failure}", err=True)
    if failures:
        raise typer.Exit(code=EXIT_STOPPED_EARLY)


@app.command()
def view(
    run_dir: Annotated[Path, typer.Argument(help="Run folder (log.npz + run.json)")],
    no_browser: Annotated[
        bool, typer.Option("--no-browser", help="Print the URL only; do not open a browser")
    ] = False,
    port: Annotated[
        int | None,
        typer.Option(
            "--port", help="Web port 1-65535, or 0 for any free one (default: from 7000 up)"
        ),
    ] = None,
    host: Annotated[
        str, typer.Option("--host", help="Address to listen on (default loopback only)")
    ] = "127.0.0.1",
) -> None:
    """Replay a saved run in meshcat: real time, time slider, contact forces; Ctrl-C stops."""
    from hrsm.viz import serve

    with _handled():
        serve(run_dir, host=host, port=port, open_browser=not no_browser, echo=typer.echo)


@app.command()
def demo(
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bars")] = False,
) -> None:
    """The main job: both scenarios with and without impedance, then with the QP, into runs/."""
    info()
    for scenario in ("scenario1", "scenario2"):
        compare(scenario, out=Path("runs") / scenario, duration=None, seed=None, quiet=quiet)
    for scenario in ("scenario1", "scenario2"):
        run(
            scenario,
            no_impedance=False,
            controller="qp",
            duration=None,
            seed=None,
            out=Path("runs") / f"{scenario}_qp",
            quiet=quiet,
            view=False,
        )


@app.command()
def bench(
    quick: Annotated[bool, typer.Option("--quick", help="Fewer repeats and sizes (smoke)")] = False,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Results folder (default: benchmarks/results/; --quick: a temporary folder)",
            parser=_out_option,
        ),
    ] = None,
) -> None:
    """Print the command that runs the benchmark suite (it is not part of the package).

    The suite (``benchmarks/``) lives in a clone of the repository and needs the ``bench``
    extra; ``make bench`` installs it and runs ``python -m benchmarks``. This command prints
    that command (with ``--quick`` and ``--out`` passed on) and exits with code 2: it runs
    nothing itself.
    """
    options = (["--quick"] if quick else []) + ([] if out is None else ["--out", str(out)])
    command = "make bench" if not options else "python -m benchmarks " + " ".join(options)
    _fail(
        HrsmError(
            "the benchmark suite is not part of the installed package: from a clone of hrsm, "
            f"run `{command}`"
            + ("" if options else " (or `python -m benchmarks --quick` for a smoke run)")
        )
    )


def main() -> None:
    """Console-script entry point (SIGTERM is handled like Ctrl-C for the whole command)."""
    from hrsm.sim.interrupts import sigterm_as_interrupt

    try:
        with sigterm_as_interrupt():
            app()
    except HrsmError as error:  # pragma: no cover - commands catch their own
        typer.echo(f"error: {error}", err=True)
        sys.exit(2)
    except Terminated:  # outside a run (the commands report their own)
        typer.echo("interrupted by SIGTERM", err=True)
        sys.exit(143)


# the executor options of sweep, tune and study (hrsm.sweep.executor.open_executor)
_Workers = Annotated[
    int | None, typer.Option("--workers", help="LocalCluster processes (default: CPUs)")
]
_Scheduler = Annotated[
    str | None, typer.Option("--scheduler", help="Dask scheduler address, tcp://HOST:PORT")
]
_SchedulerFile = Annotated[
    Path | None, typer.Option("--scheduler-file", help="Dask scheduler file (JSON)")
]
_Serial = Annotated[bool, typer.Option("--serial", help="A plain loop in this process (debugging)")]


def _executor_factory(
    command: str,
    serial: bool,
    scheduler: str | None,
    scheduler_file: Path | None,
    workers: int | None,
    dashboard: bool = False,
) -> Callable[[], Any]:
    """Check the executor options and return what opens the executor when a run is left.

    Raises:
        SpecError: contradictory options, the message naming ``command``.
    """
    from hrsm.sweep import SpecError
    from hrsm.sweep.executor import check_executor_options, open_executor

    try:
        check_executor_options(serial, scheduler, scheduler_file, workers)
    except SpecError as error:  # its messages name hrsm sweep
        raise SpecError(command, error.key, error.problem) from None
    return functools.partial(
        open_executor,
        serial=serial,
        scheduler=scheduler,
        scheduler_file=scheduler_file,
        workers=workers,
        dashboard=dashboard,
    )


@app.command()
def sweep(
    spec: Annotated[Path, typer.Argument(help="The sweep spec (TOML)")],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out", help="Campaign folder (default runs/sweep_<spec>)", parser=_out_option
        ),
    ] = None,
    workers: _Workers = None,
    scheduler: _Scheduler = None,
    scheduler_file: _SchedulerFile = None,
    serial: _Serial = False,
    artifacts: Annotated[
        str, typer.Option("--artifacts", help="What a point keeps: metrics | log | full")
    ] = "metrics",
    dry_run: Annotated[
        bool, typer.Option("--dry-run", help="Validate and list the points; run nothing")
    ] = False,
    dashboard: Annotated[
        bool, typer.Option("--dashboard", help="LocalCluster dashboard on 127.0.0.1:8787")
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar")] = False,
) -> None:
    """Run a parameter sweep or Monte-Carlo campaign on Dask (resumes into the same --out).

    Exit codes: 0 every point completed; 2 bad spec, key or value (nothing ran); 3 some
    point diverged or failed (the counts are printed).
    """
    from hrsm.sweep import plan_sweep, run_sweep

    try:
        executor = _executor_factory(
            "hrsm sweep", serial, scheduler, scheduler_file, workers, dashboard
        )
        if dry_run:
            plan = plan_sweep(spec)
            keys = plan.spec.swept_keys
            typer.echo(f"{spec}: {len(plan.points)} points, every one valid")
            for point in plan.points:
                columns = point.columns()
                values = ", ".join(f"{key} = {columns[key]!r}" for key in keys)
                typer.echo(f"  {point.id}  seed {point.seed}  {values}")
            return
        result = run_sweep(spec, out, executor=executor, artifacts=artifacts, progress=not quiet)
    except HrsmError as error:
        _fail(error)
    counts = result.counts
    skipped = len(result.rows) - len(result.ran)
    typer.echo(
        f"{result.out}: {len(result.rows)} points ({skipped} done before) on "
        f"{result.executor}: {counts['completed']} completed, {counts['diverged']} diverged, "
        f"{counts['failed']} failed; results.csv, summary.md"
    )
    if result.exit_code:
        raise typer.Exit(code=result.exit_code)


@app.command()
def tune(
    spec: Annotated[Path, typer.Argument(help="The tuning spec (TOML)")],
    out: Annotated[
        Path | None,
        typer.Option("--out", help="Study folder (default runs/tune_<spec>)", parser=_out_option),
    ] = None,
    workers: _Workers = None,
    scheduler: _Scheduler = None,
    scheduler_file: _SchedulerFile = None,
    serial: _Serial = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar")] = False,
) -> None:
    """Tune gains with Optuna; trials run as sweep points (resumes into the same --out).

    Writes DIR/study.journal, trials.csv, best.toml (a scenario file for hrsm run) and
    summary.md. Exit codes: 0 a feasible trial was found; 2 bad spec, key or value, or an
    unusable baseline (no trial ran); 3 no trial is feasible (no best.toml).
    """
    from hrsm.tune import load_tune_spec, run_study

    try:
        executor = _executor_factory("hrsm tune", serial, scheduler, scheduler_file, workers)
        parsed = load_tune_spec(spec)
        result = run_study(parsed, out, executor=executor, progress=not quiet)
    except HrsmError as error:
        _fail(error)
    done = len(result.rows) - len(result.ran)
    feasible = sum(row["feasible"] for row in result.rows)
    typer.echo(
        f"{result.out}: {len(result.rows)} trials ({done} done before) on {result.executor}: "
        f"{feasible} feasible; trials.csv, summary.md"
    )
    if result.best is None:
        typer.echo("error: no feasible trial: no best.toml written", err=True)
        raise typer.Exit(code=result.exit_code)
    typer.echo(
        f"best: trial {result.best['number']}, objective {result.best['objective']:.4g}: "
        f"{result.out / 'best.toml'}"
    )


study_app = typer.Typer(
    help="Studies on the sweep engine (issue 19).", no_args_is_help=True, add_completion=False
)
app.add_typer(study_app, name="study")


@study_app.command("impedance")
def study_impedance(
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="Study folder (default runs/study_impedance_<scenario>_<preset>)",
            parser=_out_option,
        ),
    ] = None,
    scenario: Annotated[
        str, typer.Option("--scenario", help="scenario1 | scenario2")
    ] = "scenario1",
    preset: Annotated[
        str,
        typer.Option(
            "--preset",
            help="full (the issue's grid) | reduced (what fits a few hours here) | quick",
        ),
    ] = "full",
    quick: Annotated[
        bool, typer.Option("--quick", help="= --preset quick: a CI smoke run of every step")
    ] = False,
    arms: Annotated[
        str | None,
        typer.Option("--arms", help="Comma-separated arms to run (default: all; see below)"),
    ] = None,
    conditions: Annotated[
        str | None,
        typer.Option(
            "--conditions",
            help="Comma-separated conditions, 'nominal' first (default: the preset's)",
        ),
    ] = None,
    workers: _Workers = None,
    scheduler: _Scheduler = None,
    scheduler_file: _SchedulerFile = None,
    serial: _Serial = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bar")] = False,
    report_only: Annotated[
        bool,
        typer.Option(
            "--report-only",
            help="Rewrite DIR's report from the runs it holds; run nothing (a finished study)",
        ),
    ] = False,
) -> None:
    """What the impedance buys: arms x conditions x seeds, the tuned arm tuned first.

    Arms: position_only (a), hybrid (b), impedance (c, paper gains), tuned (d, gains tuned by
    hrsm tune on the training conditions); beyond the paper target_impedance (e), skin (f),
    gentle (g: both, contact sensing), gentle_proximity (h). Sweeps in DIR/<arm>/ and the
    tuning in DIR/tune/ resume; then DIR/study.md (verdict per paper claim, every cell's mean
    and 95 % interval), cells.csv, verdicts.csv, figures/. Exit codes: 0 done; 2 bad options.
    """
    from hrsm.errors import InvalidParameterError
    from hrsm.study import ImpedanceStudy, report_impedance_study, run_impedance_study

    presets = {
        "full": ImpedanceStudy.full,
        "reduced": ImpedanceStudy.reduced,
        "quick": ImpedanceStudy.quick,
    }
    chosen = "quick" if quick else preset
    try:
        executor = _executor_factory(
            "hrsm study impedance", serial, scheduler, scheduler_file, workers
        )
        if chosen not in presets:
            raise InvalidParameterError("--preset", preset, f"one of {list(presets)}")
        if scenario not in ("scenario1", "scenario2"):
            raise InvalidParameterError("--scenario", scenario, "scenario1 or scenario2")
        study = presets[chosen](scenario)
        for key, chosen_names in (("arms", arms), ("conditions", conditions)):
            if chosen_names is not None:
                names = tuple(n.strip() for n in chosen_names.split(",") if n.strip())
                study = dataclasses.replace(study, **{key: names})
        folder = out or Path("runs") / f"study_impedance_{scenario}_{chosen}"
        if report_only:
            result = report_impedance_study(folder, study)
        else:
            result = run_impedance_study(folder, study, executor=executor, progress=not quiet)
    except HrsmError as error:
        _fail(error)
    runs = sum(len(cell.statuses) for cell in result.cells)
    typer.echo(f"{folder}: {len(result.cells)} cells, {runs} runs; wrote {result.report}")


if __name__ == "__main__":
    main()
