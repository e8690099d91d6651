"""One point of a campaign, run where a Dask worker (or the serial loop) calls it.

The payload (:class:`PointTask`) holds only plain data: the point's validated scenario file
as TOML text and how much to keep. ``Robot``, ``World`` and the controllers hold
``pin.GeometryData``, which does not pickle, so everything is built on the worker
(:func:`run_point` writes the text to a temporary folder and calls
:func:`hrsm.scenarios.runner.run_scenario` on it). The files to keep travel back in the
:class:`PointOutcome`, and the client writes ``points/<id>/``: workers need no shared
filesystem.

Test hook: ``PointTask.fault`` makes a point misbehave on purpose (used only by the tests,
set through ``run_sweep(..., faults=...)``): ``("raise", "")`` raises every time,
``("raise-once", marker)`` raises when the file ``marker`` does not exist yet (and creates
it), ``("exit", "")`` kills the worker process with ``os._exit``.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrsm.errors import ScenarioError

__all__ = [
    "ARTIFACT_LEVELS",
    "MAX_ATTEMPTS",
    "PointOutcome",
    "PointTask",
    "run_point",
]

#: ``--artifacts`` levels: what a point keeps besides ``scenario.toml`` and ``point.json``.
ARTIFACT_LEVELS: dict[str, str] = {
    "metrics": "metrics.json, run.json",
    "log": "metrics.json, run.json, log.npz",
    "full": "metrics.json, run.json, log.npz, figures/, report.md, replay.html",
}
#: Starts of a point before it is a ``failed`` row: the first and one retry.
MAX_ATTEMPTS = 2
#: BLAS threads per point: a worker is one core.
BLAS_THREADS = 1


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to run one point (plain data: it pickles).

    Attributes:
        campaign: Token of this invocation of the sweep (keys the start counter).
        point: The point's id.
        scenario_toml: The point's scenario file, validated, seed included.
        artifacts: ``"metrics"``, ``"log"`` or ``"full"`` (see :data:`ARTIFACT_LEVELS`).
        fault: Test hook (see the module docstring), or None.
    """

    campaign: str
    point: str
    scenario_toml: str
    artifacts: str = "metrics"
    fault: tuple[str, str] | None = None


@dataclass
class PointOutcome:
    """What came back from one point.

    Attributes:
        point: The point's id.
        status: ``completed``, ``diverged`` or ``failed``.
        worker: The Dask worker's name, or ``"serial"``.
        wall_time_s: Wall time of the point on the worker (build, run, metrics, artifacts) [s].
        metrics: ``metrics.json``'s contents, or None for a failed point.
        error: The divergence or the error, or None.
        files: Relative path -> bytes of the files to keep in ``points/<id>/``.
        attempts: How many times the point was started.
    """

    point: str
    status: str
    worker: str
    wall_time_s: float
    metrics: dict[str, Any] | None
    error: str | None = None
    files: dict[str, bytes] = field(default_factory=dict)
    attempts: int = 1


def _worker() -> Any:
    try:
        from distributed import get_worker

        return get_worker()
    except (ImportError, ValueError):
        return None


def _count_start(task: PointTask) -> int | None:
    """Count this start on the scheduler (None outside a Dask worker).

    Dask re-runs a task whose worker died (up to ``distributed.scheduler.allowed-failures``
    times); the counter lives on the scheduler so a point is started at most
    :data:`MAX_ATTEMPTS` times whatever that setting is.
    """
    if _worker() is None:
        return None
    from distributed import get_client

    client = get_client()
    key = ["hrsm-sweep", task.campaign, task.point]
    starts = int(client.get_metadata(key, default=0)) + 1
    client.set_metadata(key, starts)
    return starts


def _inject_fault(task: PointTask) -> None:
    if task.fault is None:
        return
    kind, marker = task.fault
    if kind == "exit":
        os._exit(13)
    if kind == "raise":
        raise RuntimeError(f"test fault in point {task.point}")
    if kind == "raise-once" and not Path(marker).exists():
        Path(marker).touch()
        raise RuntimeError(f"test fault in point {task.point} (first attempt)")


def _collect(folder: Path, artifacts: str) -> dict[str, bytes]:
    if artifacts == "full":
        names = sorted(p.relative_to(folder).as_posix() for p in folder.rglob("*") if p.is_file())
    else:
        names = ["metrics.json", "run.json"] + (["log.npz"] if artifacts == "log" else [])
    return {name: (folder / name).read_bytes() for name in names if (folder / name).is_file()}


def run_point(task: PointTask) -> PointOutcome:
    """Build and run one point with one BLAS thread; return its metrics and files.

    Raises:
        Exception: whatever the run raised (the executor retries once); a
            :class:`~hrsm.errors.ScenarioError` from the builder is returned as a ``failed``
            outcome instead, since it would fail again.
    """
    from threadpoolctl import threadpool_limits

    from hrsm.scenarios.runner import run_scenario

    worker = _worker()
    name = "serial" if worker is None else str(worker.name)
    starts = _count_start(task)
    if starts is not None and starts > MAX_ATTEMPTS:
        return PointOutcome(
            task.point,
            "failed",
            name,
            0.0,
            None,
            f"the worker running it died during {MAX_ATTEMPTS} attempts",
            attempts=MAX_ATTEMPTS,
        )
    _inject_fault(task)
    start = time.perf_counter()
    with (
        threadpool_limits(limits=BLAS_THREADS),
        tempfile.TemporaryDirectory(prefix=f"hrsm-point-{task.point}-") as tmp,
    ):
        folder = Path(tmp)
        scenario = folder / "scenario.toml"
        scenario.write_text(task.scenario_toml, encoding="utf-8")
        try:
            outcome = run_scenario(
                scenario, folder / "run", progress=False, figures=task.artifacts == "full"
            )
        except ScenarioError as error:
            return PointOutcome(
                task.point, "failed", name, time.perf_counter() - start, None, str(error)
            )
        files = _collect(folder / "run", task.artifacts)
    return PointOutcome(
        task.point,
        outcome.status,
        name,
        time.perf_counter() - start,
        outcome.metrics,
        outcome.failure,
        files,
        attempts=starts or 1,
    )
