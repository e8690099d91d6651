"""A trial's objective and constraints from its runs' metrics, normalised by the baseline.

With weights ``w_i`` of ``[objective]``, the baseline's metric ``b_i`` (its mean over the
seeds) and a trial's metric ``m_i,s`` on seed ``s``, the trial's objective on that seed is

    J_s = Σ_i w_i · m_i,s / |b_i|

and the trial's objective is ``mean_s J_s`` (``aggregate = "mean"``) or ``max_s J_s``
(``"worst"``); it is minimised. With ``[[cases]]``, s runs over every (case, seed) run and
``b_i`` is the baseline's mean over all of its runs (one normaliser per metric, so a case
with larger forces weighs more: the objective is then the trial's total over the
conditions relative to the baseline's total). The baseline itself scores ``Σ_i w_i`` (sign
aside), so an objective below that beats the baseline. Choices made here:

* The metric columns of ``trials.csv`` hold the mean over seeds (``mean``) or the worst
  seed's values (``worst``), so that the objective is the same formula of the columns.
* A constraint holds on every seed: ``max`` is checked against the largest value over the
  seeds, ``min`` against the smallest, ``status`` against each seed's status. Optuna's
  convention: a constraint value ``<= 0`` is satisfied (``metric - max``, ``min - metric``,
  and 0 or 1 for the status).
* A trial with a seed that failed (no metrics) or lacks an objective or constraint metric is
  an Optuna ``FAIL`` (the sampler ignores it; no value is made up for it). A diverged run
  has the metrics of what it simulated and is scored when they are all there, so
  ``status = "completed"`` is what keeps diverging gains out of the best trial; a run that
  diverged before a metric's interval (``ee_position_rmse_m`` is measured over
  ``metrics.tracking_interval``) is a ``FAIL`` whose ``status`` says ``diverged``.
* A baseline metric that is 0 (or missing) cannot normalise: the study stops before any
  trial with an error naming it (a short run may have no contact at all, say).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from hrsm.sweep.aggregate import flatten
from hrsm.tune.errors import TuneError
from hrsm.tune.spec import TuneSpec

__all__ = ["Evaluation", "RunMetrics", "baseline_scales", "evaluate", "metric_value"]


@dataclass(frozen=True)
class RunMetrics:
    """What one run (one seed) of a trial or of the baseline gave.

    Attributes:
        seed: The noise seed.
        status: ``completed``, ``diverged`` or ``failed``.
        metrics: The spec's metrics (None where the run has no number), or None if failed.
        error: The divergence or the error, or None.
        worker: Where it ran.
        case: The spec's ``[[cases]]`` name of the run, or None without cases.
    """

    seed: int
    status: str
    metrics: Mapping[str, float | None] | None
    error: str | None = None
    worker: str = ""
    case: str | None = None

    @property
    def label(self) -> str:
        """``seed 3`` or ``case nominal, seed 3``, for messages."""
        return f"seed {self.seed}" if self.case is None else f"case {self.case}, seed {self.seed}"

    def record(self) -> dict[str, Any]:
        """JSON-able form (stored with the trial in the journal)."""
        metrics = None if self.metrics is None else dict(self.metrics)
        return {
            **({} if self.case is None else {"case": self.case}),
            "seed": self.seed,
            "status": self.status,
            "metrics": metrics,
            "error": self.error,
            "worker": self.worker,
        }


@dataclass(frozen=True)
class Evaluation:
    """A trial's score.

    Attributes:
        status: The worst status of its runs (failed > diverged > completed).
        metrics: Aggregated metric values (see the module docstring), spec order.
        objective: The objective, or None for a failed trial.
        constraints: Optuna constraint values (``<= 0`` satisfied) by name, in spec order:
            ``<metric>.max``, ``<metric>.min``, then ``status``.
        error: Why the trial failed, or the first run's divergence, or None.
        runs: The runs it was scored from, one per seed.
    """

    status: str
    metrics: Mapping[str, float | None]
    objective: float | None
    constraints: Mapping[str, float] = field(default_factory=dict)
    error: str | None = None
    runs: tuple[RunMetrics, ...] = field(default_factory=tuple)

    @property
    def feasible(self) -> bool:
        """Scored and every constraint satisfied."""
        return self.objective is not None and all(c <= 0.0 for c in self.constraints.values())


def metric_value(metrics: Mapping[str, Any] | None, name: str) -> float | None:
    """``name`` (flattened as in results.csv) from metrics.json data, if a finite number."""
    value = flatten(dict(metrics or {})).get(name)
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def _available(metrics: Mapping[str, Any] | None) -> list[str]:
    flat = flatten(dict(metrics or {}))
    return sorted(k for k in flat if metric_value(flat, k) is not None)


def baseline_scales(
    spec: TuneSpec, runs: Sequence[RunMetrics], raw: Sequence[Mapping[str, Any] | None]
) -> dict[str, float]:
    """Each objective metric's normaliser: ``|mean over seeds|`` of the baseline's.

    Args:
        spec: The tuning spec.
        runs: The baseline's runs, one per seed.
        raw: Their whole metrics.json data (for naming the metrics that exist).

    Raises:
        TuneError: a baseline run did not complete, or an objective or constraint metric
            is missing or (objective) 0 in it.
    """
    for run in runs:
        if run.status != "completed":
            raise TuneError(
                spec.source,
                f"the baseline run ({run.label}) {run.status}: {run.error}; the objective "
                "is normalised by it (change [baseline], duration or the scenario)",
            )
    scales = {}
    for name in spec.metrics:
        values = [run.metrics.get(name) if run.metrics else None for run in runs]
        if any(v is None for v in values):
            raise TuneError(
                spec.source,
                f"{name}: the baseline run has no such number (with this duration); its "
                f"metrics are {', '.join(_available(raw[0]))}",
            )
        if name not in spec.objective:
            continue
        scale = abs(math.fsum(values) / len(values))  # type: ignore[arg-type]
        if scale == 0.0:
            raise TuneError(
                spec.source,
                f"objective.{name}: is 0 in the baseline run, so it cannot normalise the "
                "objective; run longer (duration), change [baseline] or drop the metric",
            )
        scales[name] = scale
    return scales


def _worst_status(runs: Sequence[RunMetrics]) -> str:
    statuses = {run.status for run in runs}
    return next(s for s in ("failed", "diverged", "completed") if s in statuses)


def evaluate(spec: TuneSpec, scales: Mapping[str, float], runs: Sequence[RunMetrics]) -> Evaluation:
    """Score a trial from its runs (one per seed), see the module docstring."""
    status = _worst_status(runs)
    error = next((run.error for run in runs if run.error), None)
    empty = dict.fromkeys(spec.metrics)
    if status == "failed":
        return Evaluation(status, empty, None, {}, error, tuple(runs))
    missing = [
        (run.label, name)
        for run in runs
        for name in spec.metrics
        if run.metrics is None or run.metrics.get(name) is None
    ]
    if missing:
        where, name = missing[0]
        problem = f"{name} has no finite value on {where}" + (f" ({error})" if error else "")
        return Evaluation(status, empty, None, {}, problem, tuple(runs))
    values = [{name: float(run.metrics[name]) for name in spec.metrics} for run in runs]  # type: ignore[index, arg-type]
    scores = [
        math.fsum(w * v[name] / scales[name] for name, w in spec.objective.items()) for v in values
    ]
    if spec.aggregate == "mean":
        objective = math.fsum(scores) / len(scores)
        metrics = {name: math.fsum(v[name] for v in values) / len(values) for name in spec.metrics}
    else:
        worst = max(range(len(scores)), key=lambda i: scores[i])
        objective, metrics = scores[worst], dict(values[worst])
    constraints = {}
    for bound in spec.bounds:
        seen = [v[bound.metric] for v in values]
        if bound.max is not None:
            constraints[f"{bound.metric}.max"] = max(seen) - bound.max
        if bound.min is not None:
            constraints[f"{bound.metric}.min"] = bound.min - min(seen)
    if spec.status is not None:
        same = all(run.status == spec.status for run in runs)
        constraints["status"] = 0.0 if same else 1.0
    return Evaluation(status, metrics, objective, constraints, error, tuple(runs))
