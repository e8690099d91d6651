"""``run_sweep``: expand a spec, validate every point, run the missing ones, aggregate.

The Python API of ``hrsm sweep``::

    from hrsm.sweep import run_sweep

    result = run_sweep("study.toml", "runs/study", executor="serial")
    result.frame  # pandas DataFrame of results.csv
"""

from __future__ import annotations

import contextlib
import os
import sys
import uuid
from collections import Counter
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import tomli_w

from hrsm.sweep.aggregate import make_row, write_results
from hrsm.sweep.errors import SpecError
from hrsm.sweep.executor import (
    DaskExecutor,
    Executor,
    SerialExecutor,
    local_cluster,
    open_executor,
)
from hrsm.sweep.folder import is_done, prepare_folder, read_point, write_point
from hrsm.sweep.point import ARTIFACT_LEVELS, PointOutcome, PointTask
from hrsm.sweep.report import write_summary
from hrsm.sweep.spec import SweepPlan, SweepSpec, expand, load_spec, parse_spec

__all__ = ["SweepResult", "plan_sweep", "run_sweep"]

SpecLike = SweepSpec | Mapping[str, Any] | str | os.PathLike[str]


@dataclass
class SweepResult:
    """A finished campaign.

    Attributes:
        out: The campaign folder.
        rows: One dict per point, the rows of results.csv.
        ran: Ids of the points run by this call (the others were done already).
        executor: Where they ran.
    """

    out: Path
    rows: list[dict[str, Any]]
    ran: list[str] = field(default_factory=list)
    executor: str = ""

    @property
    def counts(self) -> dict[str, int]:
        """Points per status (completed, diverged, failed)."""
        counts = Counter(row["status"] for row in self.rows)
        return {status: counts.get(status, 0) for status in ("completed", "diverged", "failed")}

    @property
    def exit_code(self) -> int:
        """0 when every point completed, else 3 (``hrsm sweep``'s exit code)."""
        return 0 if self.counts["completed"] == len(self.rows) else 3

    @property
    def frame(self) -> Any:
        """The rows as a ``pandas.DataFrame`` (columns as in results.csv)."""
        import pandas as pd

        from hrsm.sweep.aggregate import result_columns

        return pd.DataFrame(self.rows, columns=result_columns(self.rows))


def _spec_and_text(spec: SpecLike) -> tuple[SweepSpec, str]:
    if isinstance(spec, SweepSpec):
        return spec, tomli_w.dumps(dict(spec.data))
    if isinstance(spec, Mapping):
        return parse_spec(spec), tomli_w.dumps(dict(spec))
    path = Path(spec)
    parsed = load_spec(path)
    return parsed, path.read_text(encoding="utf-8")


def plan_sweep(spec: SpecLike) -> SweepPlan:
    """Parse a spec (a path, its TOML data or a :class:`SweepSpec`) and validate every point.

    Raises:
        SpecError: the spec is invalid.
        ScenarioError: a point's scenario data is invalid (the key is named).
    """
    return expand(_spec_and_text(spec)[0])


@contextlib.contextmanager
def choose_executor(executor: Any, workers: int | None) -> Iterator[Executor]:
    """Open the executor that ``run_sweep``'s (and ``run_study``'s) ``executor`` names.

    Args:
        executor: None (the environment's or a LocalCluster), ``"local"``, ``"serial"``, a
            scheduler address, an opened executor, a ``distributed.Client``, or a callable
            that opens one (called only when a point is left to run).
        workers: LocalCluster processes (default: the CPUs).
    """
    if executor is None:
        with open_executor(workers=workers) as chosen:
            yield chosen
    elif executor == "local":
        from distributed import Client

        n = workers or os.cpu_count() or 1
        with local_cluster(n) as cluster, Client(cluster) as client:
            yield DaskExecutor(client, f"LocalCluster({n} workers, 127.0.0.1)")
    elif executor == "serial":
        yield SerialExecutor()
    elif isinstance(executor, str):
        with open_executor(scheduler=executor) as chosen:
            yield chosen
    elif hasattr(executor, "run") and hasattr(executor, "description"):
        yield executor
    elif hasattr(executor, "submit") and hasattr(executor, "scheduler"):
        yield DaskExecutor(executor)
    elif callable(executor):  # opened only when some point is left to run
        with executor() as chosen:
            yield chosen
    else:
        raise SpecError(
            "run_sweep",
            "executor",
            f"{executor!r}: expected 'serial', 'local', a scheduler address, a "
            "distributed.Client or an Executor",
        )


def _progress(total: int, enabled: bool) -> Any:
    from tqdm import tqdm

    interactive = sys.stderr.isatty()
    return tqdm(
        total=total,
        unit="point",
        desc="sweep",
        disable=not enabled or total == 0,
        mininterval=0.5 if interactive else 30.0,
        maxinterval=60.0,
        dynamic_ncols=interactive,
    )


def run_sweep(
    spec: SpecLike,
    out: str | os.PathLike[str] | None = None,
    *,
    executor: Any = None,
    workers: int | None = None,
    artifacts: str = "metrics",
    progress: bool = True,
    faults: Mapping[str, tuple[str, str]] | None = None,
) -> SweepResult:
    """Run a campaign into ``out`` (resuming it if ``out`` holds the same spec).

    Args:
        spec: A spec file, its TOML data, or a :class:`SweepSpec`.
        out: The campaign folder (default ``runs/sweep_<spec file stem>``).
        executor: ``None`` (``DASK_SCHEDULER_ADDRESS`` if set, else a LocalCluster),
            ``"local"`` (a LocalCluster of ``workers``), ``"serial"``, a scheduler address, a
            ``distributed.Client``, an :class:`~hrsm.sweep.executor.Executor`, or a
            function returning a context manager of one (opened only if a point is left).
        workers: LocalCluster size (default: the CPU count).
        artifacts: ``"metrics"``, ``"log"`` or ``"full"`` (see ``ARTIFACT_LEVELS``).
        progress: Show a tqdm bar over points.
        faults: Test hook only: point id -> fault (see :mod:`hrsm.sweep.point`).

    Returns:
        The rows of results.csv and what ran.

    Raises:
        SpecError: the spec or an argument is invalid.
        ScenarioError: a point's scenario data is invalid (nothing was run).
        SweepFolderError: ``out`` holds a different campaign.
    """
    if artifacts not in ARTIFACT_LEVELS:
        raise SpecError(
            "run_sweep", "artifacts", f"{artifacts!r}: expected one of {list(ARTIFACT_LEVELS)}"
        )
    parsed, text = _spec_and_text(spec)
    plan = expand(parsed)
    if out is None:
        stem = Path(parsed.source).stem if parsed.source != "<spec>" else "spec"
        out = Path("runs") / f"sweep_{stem}"
    out = Path(out)
    prepare_folder(out, plan, text)
    records = {point.id: point.record() for point in plan.points}
    todo = [point for point in plan.points if not is_done(out, point.id)]
    campaign = uuid.uuid4().hex[:12]
    tasks = [
        PointTask(campaign, p.id, p.scenario_toml, artifacts, (faults or {}).get(p.id))
        for p in todo
    ]
    scenario_of = {p.id: p.scenario_toml for p in todo}
    outcomes: dict[str, PointOutcome] = {}
    description = "none (every point was done)"
    if tasks:
        bar = _progress(len(tasks), progress)

        def on_outcome(outcome: PointOutcome) -> None:
            write_point(out, outcome, records[outcome.point], scenario_of[outcome.point])
            outcome.files = {}  # on disk now: a campaign never holds its logs in memory
            outcomes[outcome.point] = outcome
            bar.update(1)
            counts = Counter(o.status for o in outcomes.values())
            bar.set_postfix_str(
                ", ".join(f"{k} {v}" for k, v in sorted(counts.items())), refresh=False
            )

        try:
            with choose_executor(executor, workers) as chosen:
                description = chosen.description
                chosen.run(tasks, on_outcome)
        finally:
            bar.close()
    rows = []
    for point in plan.points:
        info, metrics = read_point(out, point.id)
        outcome = outcomes.get(point.id)
        if metrics is not None and info is not None:
            status, worker, wall, error = (
                metrics.get("status", info["status"]),
                info["worker"],
                info["wall_time_s"],
                info.get("error"),
            )
        elif outcome is not None:
            status, worker, wall, error = "failed", outcome.worker, None, outcome.error
        else:
            status, worker, wall, error = "failed", "", None, "not run"
        rows.append(
            make_row(
                point.id,
                point.columns(),
                parsed.swept_keys,
                point.seed,
                status=status,
                worker=worker,
                wall_time_s=wall,
                metrics=metrics,
                error=error,
            )
        )
    write_results(out, rows)
    title = f"{parsed.scenario}, {len(plan.points)} points"
    write_summary(out, rows, parsed.swept_keys, title, description)
    return SweepResult(out, rows, [task.point for task in tasks], description)
