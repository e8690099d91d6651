"""The impedance study of issue 19: arms × conditions × sensor-noise seeds, and a tuned arm.

Arms (scenario overrides of the paper controller, :data:`ARMS`):

* ``position_only`` (a): ``controller.force_control = false``, the segments' PD through
  P = I: no force law, no impedance.
* ``hybrid`` (b): ``controller.impedance = false``, eq. (33) throughout (``--no-impedance``).
* ``impedance`` (c): ``controller.impedance = true``, eq. (34) from the first contact, with
  the paper's gains.
* ``tuned`` (d): as (c) with the gains :mod:`hrsm.study.tuning` found with ``hrsm tune`` on
  the training conditions (:mod:`hrsm.study.conditions`), evaluated on all of them.

Every arm runs with the bounded approach of ``force.approach_speed`` (:data:`APPROACH`):
without it the force link never finds a target moved away from the plan (0 N for the whole
run at +2 cm), so (b)-(d) would compare nothing there; arm (a) has no force law and ignores
it.

Runs: per arm, one sweep over the conditions (``[[cases]]``) × :attr:`ImpedanceStudy.seeds`
in ``<out>/<arm>/grid/`` and one over the nominal condition × the further
:attr:`ImpedanceStudy.headline_seeds` in ``<out>/<arm>/headline/``; both resume. Arm (a)
reads no sensor, so its runs do not depend on the seed: it runs the first two seeds only
(the table shows they agree). Outputs: ``study.md`` (every cell's mean and 95 % interval,
Student's t over the seeds, and the per-claim verdicts), ``cells.csv``, ``verdicts.csv``
and ``figures/*.png`` (:mod:`hrsm.study.report`).
"""

from __future__ import annotations

import contextlib
import csv
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import tomli_w

from hrsm.errors import InvalidParameterError
from hrsm.study.plan import (
    APPROACH,
    ARMS,
    ImpedanceStudy,
    StudyResult,
    arm_scenario,
    summarise,
    write_plan_file,
)
from hrsm.study.report import write_report
from hrsm.study.tuning import read_tuning, tune_impedance
from hrsm.sweep import run_sweep
from hrsm.sweep.campaign import choose_executor

__all__ = [
    "APPROACH",
    "ARMS",
    "report_impedance_study",
    "run_impedance_study",
]


def _existing_rows(
    out: Path, study: ImpedanceStudy
) -> dict[str, list[tuple[Path, dict[str, Any]]]]:
    """Per arm, (campaign folder, results.csv row) of every point the study folder holds."""
    rows: dict[str, list[tuple[Path, dict[str, Any]]]] = {}
    for arm in study.arms:
        _, headline_seeds = study.arm_seeds(arm)
        parts = ("grid", "headline") if headline_seeds else ("grid",)
        rows[arm] = []
        for part in parts:
            results = out / arm / part / "results.csv"
            if not results.is_file():
                raise InvalidParameterError(
                    "--out", str(out), f"a study folder holding {arm}/{part}/results.csv"
                )
            with results.open(encoding="utf-8", newline="") as stream:
                rows[arm].extend((results.parent, dict(row)) for row in csv.DictReader(stream))
    return rows


def report_impedance_study(
    out: str | os.PathLike[str], study: ImpedanceStudy | None = None
) -> StudyResult:
    """Rewrite a study folder's report from the runs it holds; run nothing, change no plan.

    For a report whose code or claims changed after the runs (the claims are read from the
    packaged scenario when the report is written): the sweeps' ``results.csv`` and the points'
    ``metrics.json`` are read as they are, the tuning study is read from its journal.

    Args:
        out: A study folder :func:`run_impedance_study` finished.
        study: The study it ran (default: :meth:`ImpedanceStudy.full` of scenario 1).

    Raises:
        InvalidParameterError: ``out`` lacks an arm's sweep, or its tuning is not finished.
    """
    study = ImpedanceStudy.full() if study is None else study
    out = Path(out)
    rows = _existing_rows(out, study)
    tuning = read_tuning(out / "tune", study) if "tuned" in study.arms else None
    cells = summarise(rows, study)
    report = write_report(out, study, cells, tuning)
    return StudyResult(study, tuple(cells), dict(tuning.params if tuning else {}), report)


class _SharedExecutor:
    """The study's executor, opened once by the first sweep with points left, closed at the end."""

    def __init__(self, executor: Any, stack: contextlib.ExitStack) -> None:
        self._executor = executor
        self._stack = stack
        self._opened: Any = None

    def __call__(self) -> contextlib.AbstractContextManager[Any]:
        if self._opened is None:
            self._opened = self._stack.enter_context(choose_executor(self._executor, None))
        return contextlib.nullcontext(self._opened)


def _arm_sweeps(
    out: Path,
    study: ImpedanceStudy,
    arm: str,
    tuned: Mapping[str, Any],
    executor: Any,
    progress: bool,
) -> list[tuple[Path, Mapping[str, Any]]]:
    scenarios = out / "scenarios"
    scenarios.mkdir(parents=True, exist_ok=True)
    path = write_plan_file(
        scenarios / f"{arm}.toml", tomli_w.dumps(arm_scenario(study, arm, tuned)), out / arm
    )
    grid_seeds, headline_seeds = study.arm_seeds(arm)
    conditions = study.chosen_conditions()
    parts = [("grid", [c.case() for c in conditions], grid_seeds)]
    if headline_seeds:
        parts.append(("headline", [conditions[0].case()], headline_seeds))
    rows: list[tuple[Path, Mapping[str, Any]]] = []
    for part, cases, seeds in parts:
        spec = {
            "scenario": str(path.resolve()),
            "duration": study.duration,
            "seeds": list(seeds),
            "cases": cases,
        }
        folder = out / arm / part
        result = run_sweep(spec, folder, executor=executor, progress=progress)
        rows.extend((folder, row) for row in result.rows)
    return rows


def run_impedance_study(
    out: str | os.PathLike[str],
    study: ImpedanceStudy | None = None,
    *,
    executor: Any = None,
    progress: bool = True,
) -> StudyResult:
    """Run every arm's sweeps (tuning the tuned arm first) into ``out`` and write the report.

    Resumes: finished points, and a finished tuning study, are not rerun.

    Args:
        out: The study folder.
        study: What to run (default: :meth:`ImpedanceStudy.full` of scenario 1).
        executor: As :func:`hrsm.sweep.run_sweep`'s ``executor``; opened once for the study.
        progress: Progress bars.

    Returns:
        The cells, the tuned gains and the path of ``study.md``.
    """
    study = ImpedanceStudy.full() if study is None else study
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows: dict[str, list[tuple[Path, Mapping[str, Any]]]] = {}
    tuned: Mapping[str, Any] = {}
    tuning = None
    with contextlib.ExitStack() as stack:
        shared = _SharedExecutor(executor, stack) if executor != "serial" else "serial"
        for arm in study.arms:
            if arm == "tuned":
                tuning = tune_impedance(out / "tune", study, executor=shared, progress=progress)
                tuned = tuning.params
            rows[arm] = _arm_sweeps(out, study, arm, tuned, shared, progress)
    cells = summarise(rows, study)
    report = write_report(out, study, cells, tuning)
    return StudyResult(study, tuple(cells), dict(tuned), report)
