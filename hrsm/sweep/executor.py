"""Where points run: a serial loop, or a Dask cluster (local, by address or scheduler file).

Every executor has ``run(tasks, on_outcome)``: it runs each :class:`PointTask` and calls
``on_outcome`` with its :class:`PointOutcome` as soon as it is final, in completion order.
Failures (see the issue's contract): a diverged run is an outcome like any other; an
exception, or a worker that dies, gets one retry, then a ``failed`` outcome carrying the
error. The campaign always finishes.

Which executor (:func:`open_executor`, what ``hrsm sweep`` uses): ``serial``, else a
scheduler address, else a scheduler file, else ``DASK_SCHEDULER_ADDRESS``, else a
``LocalCluster`` of ``n_workers`` processes with one thread each, bound to 127.0.0.1, with
no dashboard unless asked. Nanny-started workers get one BLAS thread through
``OMP_NUM_THREADS``/``OPENBLAS_NUM_THREADS``/``MKL_NUM_THREADS`` (set before the worker
process imports numpy); every point also runs inside ``threadpoolctl.threadpool_limits(1)``,
which covers workers started without a nanny and the serial loop.
"""

from __future__ import annotations

import contextlib
import os
import traceback
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol

from hrsm.sweep.errors import SpecError
from hrsm.sweep.point import MAX_ATTEMPTS, PointOutcome, PointTask, run_point

__all__ = [
    "BLAS_ENV",
    "DaskExecutor",
    "Executor",
    "SerialExecutor",
    "check_executor_options",
    "local_cluster",
    "open_executor",
]

#: Environment of worker processes: one BLAS/OpenMP thread each.
BLAS_ENV = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}

OnOutcome = Callable[[PointOutcome], None]


class Executor(Protocol):
    """Runs point tasks and reports each final outcome."""

    description: str

    def run(self, tasks: Sequence[PointTask], on_outcome: OnOutcome) -> None:
        """Run every task; call ``on_outcome`` once per task."""


def _failed(
    task: PointTask, error: BaseException | str, worker: str, attempts: int
) -> PointOutcome:
    if isinstance(error, BaseException):
        text = "".join(traceback.format_exception_only(type(error), error)).strip()
    else:
        text = error
    return PointOutcome(task.point, "failed", worker, 0.0, None, text, attempts=attempts)


class SerialExecutor:
    """A plain loop in this process (for debugging; a worker death kills the campaign)."""

    description = "serial"

    def run(self, tasks: Sequence[PointTask], on_outcome: OnOutcome) -> None:
        """Run the tasks one after the other, each retried once after an exception."""
        for task in tasks:
            outcome = None
            for attempt in range(1, MAX_ATTEMPTS + 1):
                try:
                    outcome = run_point(task)
                except Exception as error:  # any error is a failed attempt
                    last: BaseException = error
                    continue
                outcome.attempts = attempt
                break
            on_outcome(outcome if outcome is not None else _failed(task, last, "serial", 2))


class DaskExecutor:
    """Points as Dask futures on ``client``; retried once on an exception or a dead worker.

    Args:
        client: A connected ``distributed.Client``.
        description: What it is, for messages (e.g. ``"LocalCluster(2 workers)"``).
    """

    def __init__(self, client: Any, description: str | None = None) -> None:
        self.client = client
        self.description = description or f"Dask scheduler {client.scheduler.address}"

    def _submit(self, task: PointTask, attempt: int) -> Any:
        key = f"hrsm-point-{task.campaign}-{task.point}-{attempt}"
        return self.client.submit(run_point, task, key=key, pure=False, retries=0)

    def _starts(self, task: PointTask) -> int:
        key = ["hrsm-sweep", task.campaign, task.point]
        return int(self.client.get_metadata(key, default=0))

    def run(self, tasks: Sequence[PointTask], on_outcome: OnOutcome) -> None:
        """Submit every task and collect outcomes as they complete."""
        from distributed import as_completed

        pending = {self._submit(task, 1): (task, 1) for task in tasks}
        completed = as_completed(list(pending))
        for future in completed:
            task, attempt = pending.pop(future)
            if future.status == "finished":
                outcome = future.result()
                if outcome.status != "failed":
                    outcome.attempts = max(outcome.attempts, attempt)
                on_outcome(outcome)
            else:
                error = future.exception()
                starts = self._starts(task)
                if attempt < MAX_ATTEMPTS and starts < MAX_ATTEMPTS:
                    retry = self._submit(task, attempt + 1)
                    pending[retry] = (task, attempt + 1)
                    completed.add(retry)
                else:
                    on_outcome(_failed(task, error, "", max(starts, attempt)))
            future.release()
        if tasks:  # drop this campaign's start counters from the scheduler
            self.client.set_metadata(["hrsm-sweep", tasks[0].campaign], {})


def local_cluster(n_workers: int, dashboard: bool = False) -> Any:
    """A ``LocalCluster`` of ``n_workers`` processes, one thread and one BLAS thread each.

    Bound to 127.0.0.1; the dashboard (on 127.0.0.1:8787) only with ``dashboard``.
    """
    from distributed import LocalCluster

    return LocalCluster(
        n_workers=n_workers,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address="127.0.0.1:8787" if dashboard else None,
        env=dict(BLAS_ENV),
    )


def check_executor_options(
    serial: bool,
    scheduler: str | None,
    scheduler_file: str | os.PathLike[str] | None,
    workers: int | None,
) -> None:
    """Refuse contradictory executor options (see :func:`open_executor`).

    Raises:
        SpecError: both ``scheduler`` and ``scheduler_file``, ``serial`` with either, or
            ``workers`` < 1.
    """
    if scheduler is not None and scheduler_file is not None:
        raise SpecError("hrsm sweep", "--scheduler", "give --scheduler or --scheduler-file")
    if serial and (scheduler is not None or scheduler_file is not None):
        raise SpecError("hrsm sweep", "--serial", "runs here: it takes no scheduler")
    if workers is not None and workers < 1:
        raise SpecError("hrsm sweep", "--workers", f"{workers}: expected an integer >= 1")


@contextlib.contextmanager
def open_executor(
    *,
    serial: bool = False,
    scheduler: str | None = None,
    scheduler_file: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    dashboard: bool = False,
) -> Iterator[Executor]:
    """The executor ``hrsm sweep`` uses (see the module docstring for the order).

    Raises:
        SpecError: contradictory options (:func:`check_executor_options`).
    """
    check_executor_options(serial, scheduler, scheduler_file, workers)
    if serial:
        yield SerialExecutor()
        return
    from distributed import Client

    address = scheduler or (None if scheduler_file else os.environ.get("DASK_SCHEDULER_ADDRESS"))
    if address is not None or scheduler_file is not None:
        if scheduler_file is not None:
            client = Client(scheduler_file=str(scheduler_file))
        else:
            client = Client(address)
        with client:
            yield DaskExecutor(client)
        return
    n = workers or os.cpu_count() or 1
    with local_cluster(n, dashboard) as cluster, Client(cluster) as client:
        yield DaskExecutor(client, f"LocalCluster({n} workers, 127.0.0.1)")
