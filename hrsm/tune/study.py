"""``run_study``: an Optuna study whose trials run through the sweep executor.

The Python API of ``hrsm tune``::

    from hrsm.tune import run_study

    result = run_study("tune.toml", "runs/tune", executor="serial")
    result.best  # the best feasible trial's row of trials.csv (None if none is feasible)

How it runs: the baseline (the scenario with the ``[baseline]`` overrides, on every seed)
runs first and is stored in the study; then batches of ``batch`` trials are asked (trial
``k`` by a sampler seeded by ``k``, see :mod:`hrsm.tune.sampler`), every run of the batch
(trials × seeds) goes to the executor at once as sweep points
(:class:`hrsm.sweep.point.PointTask`, built on the worker from its validated scenario
text), and the trials are told in trial-number order once the whole batch is back. Batches
are fixed by trial number (trials ``[b·batch, (b+1)·batch)``), so a study resumed after
``trials`` grew starts by completing the last partial batch.

The study lives in ``DIR/study.journal`` (Optuna's ``JournalStorage`` with a file backend:
no database server, fine on a shared filesystem). A rerun into the same folder continues to
``trials``: the baseline is not rerun, finished trials are kept, and trials a killed study
left running are rerun with the parameters they were asked with. A folder holding a study of
another spec (anything but ``trials`` changed, or the scenario file) is refused.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import uuid
import warnings
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

# the sweep's own executor choice (serial | local | address | Client | Executor | factory)
from hrsm.sweep.campaign import choose_executor
from hrsm.sweep.executor import Executor
from hrsm.sweep.point import PointOutcome, PointTask
from hrsm.sweep.spec import PointPlan
from hrsm.tune.errors import TuneError
from hrsm.tune.objective import RunMetrics, baseline_scales, evaluate, metric_value
from hrsm.tune.outputs import best_row, trial_rows, write_best, write_trials
from hrsm.tune.report import write_summary
from hrsm.tune.sampler import make_sampler
from hrsm.tune.spec import TuneSpec, load_tune_spec, parse_tune_spec, sweep_points, trial_points

__all__ = ["JOURNAL", "STUDY_NAME", "TuneResult", "open_study", "run_study"]

#: The study's file in the output folder.
JOURNAL = "study.journal"
#: The study's name in the journal.
STUDY_NAME = "hrsm-tune"

SpecLike = TuneSpec | Mapping[str, Any] | str | os.PathLike[str]


@dataclass
class TuneResult:
    """A study after ``run_study``.

    Attributes:
        out: The study folder.
        spec: The spec.
        study: The ``optuna.Study`` (loaded from ``DIR/study.journal``).
        rows: One dict per trial, the rows of trials.csv.
        best: The best feasible trial's row, or None.
        ran: Numbers of the trials run by this call.
        executor: Where they ran.
    """

    out: Path
    spec: TuneSpec
    study: Any
    rows: list[dict[str, Any]]
    best: dict[str, Any] | None
    ran: list[int] = field(default_factory=list)
    executor: str = ""

    @property
    def frame(self) -> Any:
        """The rows as a ``pandas.DataFrame`` (columns as in trials.csv)."""
        import pandas as pd

        from hrsm.tune.outputs import trial_columns

        return pd.DataFrame(self.rows, columns=trial_columns(self.spec))

    @property
    def exit_code(self) -> int:
        """0 with a feasible trial (best.toml written), else 3 (``hrsm tune``'s exit code)."""
        return 0 if self.best is not None else 3


def _spec_of(spec: SpecLike) -> TuneSpec:
    if isinstance(spec, TuneSpec):
        return spec
    if isinstance(spec, Mapping):
        return parse_tune_spec(spec)
    return load_tune_spec(spec)


def _identity(spec: TuneSpec) -> dict[str, Any]:
    """What must not change between runs into one folder (``trials`` may grow)."""
    data = {key: value for key, value in spec.data.items() if key != "trials"}
    text = spec.scenario_path.read_bytes()
    return {
        "spec": json.loads(json.dumps(data, sort_keys=True, default=str)),
        "seeds": list(spec.seeds),
        "scenario_sha256": hashlib.sha256(text).hexdigest(),
    }


def _storage(out: Path) -> Any:
    from optuna.storages import JournalStorage
    from optuna.storages.journal import JournalFileBackend

    return JournalStorage(JournalFileBackend(str(out / JOURNAL)))


def open_study(out: str | os.PathLike[str], spec: TuneSpec) -> Any:
    """Create or load the study of ``spec`` in ``out/study.journal``.

    A study in which nothing ran yet (its baseline stopped it, say) takes the new spec.

    Raises:
        TuneError: the journal holds a study of another spec or scenario file.
    """
    import optuna

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(
        study_name=STUDY_NAME, storage=_storage(out), direction="minimize", load_if_exists=True
    )
    identity = _identity(spec)
    stored = study.user_attrs.get("identity")
    untouched = "baseline" not in study.user_attrs and not study.get_trials(deepcopy=False)
    if stored is None or (stored != identity and untouched):  # nothing ran: a fixed spec
        study.set_user_attr("identity", identity)
    elif stored != identity:
        what = next(k for k in identity if identity[k] != stored.get(k))
        if what == "spec":
            keys = sorted(set(identity["spec"]) | set(stored["spec"]))
            what = "spec key " + next(
                k for k in keys if identity["spec"].get(k) != stored["spec"].get(k)
            )
        raise TuneError(
            str(out),
            f"holds a study of another spec ({what} differs; only trials may change): "
            "use another --out, or delete the folder to start again",
        )
    return study


def _job(prefix: str, plan: PointPlan) -> str:
    """A run's job id: ``<prefix>-s<seed>``, or ``<prefix>-<case>-s<seed>`` with cases."""
    return f"{prefix}-s{plan.seed}" if plan.case is None else f"{prefix}-{plan.case}-s{plan.seed}"


def _run_metrics(spec: TuneSpec, plan: PointPlan, outcome: PointOutcome | None) -> RunMetrics:
    if outcome is None:
        return RunMetrics(plan.seed, "failed", None, "no outcome came back", case=plan.case)
    metrics = None
    if outcome.metrics is not None:
        metrics = {name: metric_value(outcome.metrics, name) for name in spec.metrics}
    return RunMetrics(
        plan.seed, outcome.status, metrics, outcome.error, outcome.worker, case=plan.case
    )


def _run_points(
    executor: Executor, jobs: Sequence[tuple[str, PointPlan]]
) -> dict[str, PointOutcome]:
    """Run ``(point id, plan)`` jobs at once; the outcomes by point id."""
    campaign = uuid.uuid4().hex[:12]
    tasks = [PointTask(campaign, point, plan.scenario_toml) for point, plan in jobs]
    outcomes: dict[str, PointOutcome] = {}

    def collect(outcome: PointOutcome) -> None:
        outcome.files = {}  # the metrics are in outcome.metrics; no file is kept
        outcomes[outcome.point] = outcome

    executor.run(tasks, collect)
    return outcomes


def _baseline(study: Any, spec: TuneSpec, executor: Executor) -> dict[str, float]:
    stored = study.user_attrs.get("baseline")
    if stored is not None:
        return dict(stored["scales"])
    plans = sweep_points(spec, spec.baseline, "baseline")
    jobs = [(_job("baseline", plan), plan) for plan in plans]
    outcomes = _run_points(executor, jobs)
    runs = [_run_metrics(spec, plan, outcomes.get(point)) for point, plan in jobs]
    raw = [outcomes[point].metrics if point in outcomes else None for point, _ in jobs]
    scales = baseline_scales(spec, runs, raw)
    study.set_user_attr("baseline", {"scales": scales, "runs": [run.record() for run in runs]})
    return scales


def _tell(study: Any, spec: TuneSpec, scales: Mapping[str, float], trial: Any, runs: Any) -> None:
    import optuna

    evaluation = evaluate(spec, scales, runs)
    handle = optuna.trial.Trial(study, trial._trial_id)
    handle.set_user_attr("runs", [run.record() for run in evaluation.runs])
    handle.set_user_attr("metrics", dict(evaluation.metrics))
    handle.set_user_attr("status", evaluation.status)
    handle.set_user_attr("error", evaluation.error)
    handle.set_user_attr("feasible", evaluation.feasible)
    handle.set_user_attr("constraints", dict(evaluation.constraints))
    for name, value in evaluation.constraints.items():
        handle.set_constraint(name, value)
    if evaluation.objective is None:
        study.tell(trial.number, state=optuna.trial.TrialState.FAIL)
    else:
        study.tell(trial.number, evaluation.objective)


def _run_batch(
    study: Any, spec: TuneSpec, scales: Mapping[str, float], executor: Executor, batch: list
) -> None:
    """Run every trial of ``batch`` (trials × cases × seeds at once), then tell them in order."""
    plans = {trial.number: trial_points(spec, trial.params) for trial in batch}
    jobs = [
        (_job(f"t{number:05d}", plan), plan) for number, points in plans.items() for plan in points
    ]
    outcomes = _run_points(executor, jobs)
    for trial in sorted(batch, key=lambda t: t.number):
        runs = [
            _run_metrics(spec, plan, outcomes.get(_job(f"t{trial.number:05d}", plan)))
            for plan in plans[trial.number]
        ]
        _tell(study, spec, scales, trial, runs)


def _ask(study: Any, spec: TuneSpec, count: int) -> list:
    distributions = {key: value.distribution() for key, value in spec.space.items()}
    asked = []
    for _ in range(count):
        study.sampler = make_sampler(spec, len(study.get_trials(deepcopy=False)))
        asked.append(study.ask(fixed_distributions=dict(distributions)))
    return asked


def _progress(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm

    interactive = sys.stderr.isatty()
    return tqdm(
        total=total,
        initial=initial,
        unit="trial",
        desc="tune",
        disable=not enabled,
        mininterval=0.5 if interactive else 30.0,
        maxinterval=60.0,
        dynamic_ncols=interactive,
    )


@contextlib.contextmanager
def _quiet_optuna() -> Iterator[None]:
    import optuna

    verbosity = optuna.logging.get_verbosity()
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            yield
    finally:
        optuna.logging.set_verbosity(verbosity)


def _optimise(study: Any, spec: TuneSpec, executor: Executor, bar: Any) -> list[int]:
    import optuna

    ran: list[int] = []
    scales = _baseline(study, spec, executor)
    running = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    left = [t for t in running if set(t.params) == set(spec.space)]
    for trial in running:
        if trial not in left:  # killed while being asked: it has no complete parameters
            study.tell(trial.number, state=optuna.trial.TrialState.FAIL)
    for start in range(0, len(left), spec.batch):
        chunk = left[start : start + spec.batch]
        _run_batch(study, spec, scales, executor, chunk)
        ran += [t.number for t in chunk]
        bar.update(len(chunk))
    while (asked := len(study.get_trials(deepcopy=False))) < spec.trials:
        count = min(spec.batch - asked % spec.batch, spec.trials - asked)
        batch = _ask(study, spec, count)
        _run_batch(study, spec, scales, executor, batch)
        ran += [t.number for t in batch]
        bar.update(len(batch))
    return ran


def _pending(study: Any, spec: TuneSpec) -> bool:
    import optuna

    trials = study.get_trials(deepcopy=False)
    running = [t for t in trials if t.state == optuna.trial.TrialState.RUNNING]
    return "baseline" not in study.user_attrs or bool(running) or len(trials) < spec.trials


def run_study(
    spec: SpecLike,
    out: str | os.PathLike[str] | None = None,
    *,
    executor: Any = None,
    workers: int | None = None,
    progress: bool = True,
) -> TuneResult:
    """Run (or resume) a tuning study into ``out``; write trials.csv, best.toml, summary.md.

    Args:
        spec: A spec file, its TOML data, or a :class:`~hrsm.tune.spec.TuneSpec`.
        out: The study folder (default ``runs/tune_<spec file stem>``).
        executor: As for :func:`hrsm.sweep.run_sweep`: ``None`` (``DASK_SCHEDULER_ADDRESS``
            if set, else a LocalCluster), ``"local"``, ``"serial"``, a scheduler address, a
            ``distributed.Client``, an :class:`~hrsm.sweep.executor.Executor`, or a
            function returning a context manager of one (opened only if a run is left).
        workers: LocalCluster size (default: the CPU count).
        progress: Show a tqdm bar over trials.

    Returns:
        The trials, the best feasible one, and what ran.

    Raises:
        SpecError: the spec or an argument is invalid (nothing ran).
        ScenarioError: a space or baseline key or value is invalid (nothing ran).
        TuneError: the baseline cannot normalise the objective, or ``out`` holds another
            study.
    """
    parsed = _spec_of(spec)
    if out is None:
        stem = Path(parsed.source).stem if parsed.source != "<spec>" else "spec"
        out = Path("runs") / f"tune_{stem}"
    out = Path(out)
    with _quiet_optuna():
        study = open_study(out, parsed)
        (out / "tune.toml").write_text(tomli_w.dumps(dict(parsed.data)), encoding="utf-8")
        ran: list[int] = []
        description = "none (the study was done)"
        if _pending(study, parsed):
            finished = sum(t.state.is_finished() for t in study.get_trials(deepcopy=False))
            bar = _progress(parsed.trials, min(finished, parsed.trials), progress)
            try:
                with choose_executor(executor, workers) as chosen:
                    description = chosen.description
                    ran = _optimise(study, parsed, chosen, bar)
            finally:
                bar.close()
        rows = trial_rows(parsed, study)
        best = best_row(rows)
        write_trials(out, parsed, rows)
        write_best(out, parsed, best)
        write_summary(out, parsed, study, rows, best, description)
    return TuneResult(out, parsed, study, rows, best, ran, description)
