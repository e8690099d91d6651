"""The tuning spec (TOML): parse it, check it against the scenario schema, build trial runs.

A spec names a scenario, the gains to tune and what to minimise::

    scenario = "scenario1"            # a shipped name or a path (relative to the spec)
    duration = 20.0                   # optional: overrides [simulation].duration [s]
    controller = "paper"              # optional: paper | qp
    trials = 64                       # trials in the study (a rerun continues to this number)
    batch = 8                         # trials asked together, run in parallel, told in order
    seed = 1                          # the sampler's seed
    sampler = "tpe"                   # tpe | gp | random
    seeds = [1, 2]                    # optional: noise seeds every trial (and the baseline) runs
    aggregate = "mean"                # mean | worst over the runs (cases x seeds)
    [space]                           # dotted scenario keys, as in hrsm sweep
    "controller.segments[0].impedance.inertia" = { low = 0.1, high = 400.0, log = true }
    [objective]                       # metric = weight; minimised, see hrsm.tune.objective
    peak_normal_force_N = 1.0
    [constraints]                     # metric = { max = ... } and/or { min = ... }; status
    max_penetration_m = { max = 0.005 }
    status = "completed"
    [baseline]                        # optional: overrides of the run the metrics are divided by
    "controller.impedance" = false
    [[cases]]                         # optional: conditions every trial runs (as in hrsm sweep)
    name = "nominal"
    [[cases]]
    name = "truss_2cm_off"
    "obstacles[0].center" = [-0.29, 1.68, 0.0]

Choices the issue leaves open, made here:

* **Defaults**: ``batch = 1`` (every trial sees all earlier ones: the most sample-efficient
  and the only fully sequential choice), ``seed = 0``, ``sampler = "tpe"``,
  ``aggregate = "mean"``, ``seeds`` = the scenario file's ``simulation.seed``.
* A ``[space]`` range may add ``int = true`` (integer values, ``suggest_int``) besides
  ``log``. ``low < high`` strictly; a ``log`` range needs ``low > 0``.
* A negative objective weight maximises that metric (``grip_contact_fraction``, say).
* ``[[cases]]`` (the sweep's, :mod:`hrsm.sweep.spec`): every trial and the baseline run
  once per case and seed, and "the seeds" below read "the runs". Tuning on several
  conditions is what keeps gains from fitting one plan; a case may not set a key that
  ``[space]`` or ``[baseline]`` sets.

Validation before anything runs, with the sweep's machinery (:mod:`hrsm.sweep.spec`): every
space key is set to its ``low`` and then its ``high`` (the other keys at their ``low``) and
the resulting scenario data is validated with the schema, as are the ``[baseline]``
overrides; a bad key or value raises :class:`~hrsm.errors.ScenarioError` naming the key
(``study.toml [space]: controller.segments[0].kp: Input should be greater than 0``).
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hrsm.errors import ScenarioError
from hrsm.scenarios.overrides import parse_key
from hrsm.sweep.errors import SpecError
from hrsm.sweep.spec import PointPlan, expand, parse_spec

__all__ = [
    "AGGREGATES",
    "SAMPLERS",
    "STATUSES",
    "Bound",
    "Range",
    "TuneSpec",
    "load_tune_spec",
    "parse_tune_spec",
    "trial_points",
]

#: Samplers of ``sampler`` (Optuna's TPESampler, GPSampler, RandomSampler).
SAMPLERS = ("tpe", "gp", "random")
#: How a trial's seeds combine into its objective (see :mod:`hrsm.tune.objective`).
AGGREGATES = ("mean", "worst")
#: Run statuses a ``status`` constraint may require.
STATUSES = ("completed", "diverged")
#: What ``sampler = "gp"`` needs besides optuna (Optuna's GPSampler imports them lazily).
GP_MODULES = ("torch", "scipy")

_TOP_KEYS = (
    "scenario",
    "duration",
    "controller",
    "trials",
    "batch",
    "seed",
    "sampler",
    "seeds",
    "aggregate",
    "space",
    "objective",
    "constraints",
    "baseline",
    "cases",
)
_RANGE_KEYS = ("low", "high", "log", "int")


@dataclass(frozen=True)
class Range:
    """One ``[space]`` key's range.

    Attributes:
        low: Lowest value (included).
        high: Highest value (included), > low.
        log: Sample on a log scale (low > 0).
        integer: Integer values only.
    """

    low: float
    high: float
    log: bool = False
    integer: bool = False

    def distribution(self) -> Any:
        """The Optuna distribution (``FloatDistribution`` or ``IntDistribution``)."""
        from optuna.distributions import FloatDistribution, IntDistribution

        if self.integer:
            return IntDistribution(int(self.low), int(self.high), log=self.log)
        return FloatDistribution(float(self.low), float(self.high), log=self.log)


@dataclass(frozen=True)
class Bound:
    """A ``[constraints]`` metric bound: feasible when ``min <= metric <= max`` on every seed.

    Attributes:
        metric: Metric name as in results.csv (e.g. ``max_penetration_m``).
        min: Lower bound, or None.
        max: Upper bound, or None.
    """

    metric: str
    min: float | None = None
    max: float | None = None


@dataclass(frozen=True)
class TuneSpec:
    """A parsed, checked tuning spec (see the module docstring for the format).

    Attributes:
        source: The spec file, for messages.
        data: The spec's TOML data as read (compared on resume, ``trials`` aside).
        scenario: ``scenario`` as written.
        scenario_path: The scenario file it resolves to.
        base_dir: Folder a relative ``scenario`` is relative to.
        duration: Simulated time of every run [s], or None for the file's.
        controller: ``"paper"``, ``"qp"`` or None for the file's.
        trials: Trials in the study.
        batch: Trials asked and run together.
        seed: The sampler's seed.
        sampler: ``"tpe"``, ``"gp"`` or ``"random"``.
        seeds: Noise seeds of every trial and of the baseline.
        aggregate: ``"mean"`` or ``"worst"``.
        space: Scenario key -> its range, in spec order.
        objective: Metric -> weight, in spec order.
        bounds: The metric constraints, in spec order.
        status: Run status every seed of a feasible trial must end with, or None.
        baseline: Overrides of the baseline run.
        cases: (name, scenario key -> value) of each ``[[cases]]`` table, or empty.
    """

    source: str
    data: Mapping[str, Any]
    scenario: str
    scenario_path: Path
    base_dir: Path
    trials: int
    seeds: tuple[int, ...]
    space: Mapping[str, Range]
    objective: Mapping[str, float]
    duration: float | None = None
    controller: str | None = None
    batch: int = 1
    seed: int = 0
    sampler: str = "tpe"
    aggregate: str = "mean"
    bounds: tuple[Bound, ...] = ()
    status: str | None = None
    baseline: Mapping[str, Any] = field(default_factory=dict)
    cases: tuple[tuple[str, Mapping[str, Any]], ...] = ()

    @property
    def metrics(self) -> tuple[str, ...]:
        """Objective metrics, then the constraints' metrics not among them."""
        extra = [b.metric for b in self.bounds if b.metric not in self.objective]
        return (*self.objective, *dict.fromkeys(extra))


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return (_is_int(value) or isinstance(value, float)) and math.isfinite(value)  # type: ignore[arg-type]


def _positive_int(source: str, data: Mapping[str, Any], key: str, default: int | None) -> int:
    value = data.get(key, default)
    if value is None:
        raise SpecError(source, key, "missing key")
    if not (_is_int(value) and value >= 1):
        raise SpecError(source, key, f"{value!r}: expected an integer >= 1")
    return int(value)


def _choice(source: str, data: Mapping[str, Any], key: str, allowed: Sequence[str]) -> str:
    value = data.get(key, allowed[0])
    if value not in allowed:
        raise SpecError(source, key, f"{value!r}: expected one of {list(allowed)}")
    return str(value)


def _table(source: str, data: Mapping[str, Any], key: str, required: bool) -> dict[str, Any]:
    value = data.get(key)
    if value is None:
        if required:
            raise SpecError(source, key, "missing table")
        return {}
    if not isinstance(value, dict):
        raise SpecError(source, key, f"{value!r}: expected a table")
    if required and not value:
        raise SpecError(source, key, "empty table: name at least one key")
    return value


def _range(source: str, key: str, value: object) -> Range:
    where = f"space.{key}"
    try:
        parse_key(key)
    except ScenarioError as error:
        raise SpecError(source, where, error.problem) from None
    if not isinstance(value, dict):
        raise SpecError(source, where, f"{value!r}: expected {{ low = ..., high = ... }}")
    unknown = [name for name in value if name not in _RANGE_KEYS]
    if unknown:
        raise SpecError(
            source, f"{where}.{unknown[0]}", f"unknown key; a range has {', '.join(_RANGE_KEYS)}"
        )
    for name in ("low", "high"):
        if name not in value:
            raise SpecError(source, f"{where}.{name}", "missing key")
        if not _is_number(value[name]):
            raise SpecError(source, f"{where}.{name}", f"{value[name]!r}: expected a number")
    for name in ("log", "int"):
        if not isinstance(value.get(name, False), bool):
            raise SpecError(source, f"{where}.{name}", f"{value[name]!r}: expected true or false")
    low, high = value["low"], value["high"]
    log, integer = value.get("log", False), value.get("int", False)
    if not low < high:
        raise SpecError(source, f"{where}.high", f"{high!r}: expected > low ({low!r})")
    if log and low <= 0:
        raise SpecError(source, f"{where}.low", f"{low!r}: a log range needs low > 0")
    if integer and not (_is_int(low) and _is_int(high)):
        raise SpecError(source, where, f"int = true needs integer bounds (got {low!r}, {high!r})")
    return Range(low, high, log, integer)


def _metric_name(source: str, section: str, name: str) -> None:
    try:
        parse_key(name)
    except ScenarioError:
        raise SpecError(
            source,
            f"{section}.{name}",
            "not a metric name: use the names of metrics.json / results.csv, e.g. "
            "peak_normal_force_N or force_phases[0].rmse_N",
        ) from None


def _objective(source: str, table: Mapping[str, Any]) -> dict[str, float]:
    weights = {}
    for name, weight in table.items():
        _metric_name(source, "objective", name)
        if not _is_number(weight) or weight == 0:
            raise SpecError(
                source, f"objective.{name}", f"{weight!r}: expected a weight, a number != 0"
            )
        weights[name] = float(weight)
    return weights


def _constraints(source: str, table: Mapping[str, Any]) -> tuple[tuple[Bound, ...], str | None]:
    bounds = []
    status = None
    for name, value in table.items():
        where = f"constraints.{name}"
        if name == "status":
            if value not in STATUSES:
                raise SpecError(source, where, f"{value!r}: expected one of {list(STATUSES)}")
            status = value
            continue
        _metric_name(source, "constraints", name)
        if not isinstance(value, dict) or not value or set(value) - {"min", "max"}:
            raise SpecError(
                source, where, f"{value!r}: expected {{ max = ... }}, {{ min = ... }} or both"
            )
        for side, limit in value.items():
            if not _is_number(limit):
                raise SpecError(source, f"{where}.{side}", f"{limit!r}: expected a number")
        if "min" in value and "max" in value and value["min"] > value["max"]:
            raise SpecError(source, f"{where}.max", f"{value['max']!r}: expected >= min")
        bounds.append(Bound(name, value.get("min"), value.get("max")))
    return tuple(bounds), status


def _check_sampler(source: str, sampler: str) -> None:
    if sampler != "gp":
        return
    missing = [name for name in GP_MODULES if importlib.util.find_spec(name) is None]
    if missing:
        raise SpecError(
            source,
            "sampler",
            f"'gp' is Optuna's GPSampler, which needs {' and '.join(GP_MODULES)}; "
            f"{', '.join(missing)} is not installed: pip install {' '.join(missing)} "
            "(or use sampler = 'tpe')",
        )


def _relabel(error: SpecError | ScenarioError, source: str, section: str) -> Exception:
    """Name the tune spec's section instead of the sweep's ``grid`` and ``point``."""
    if isinstance(error, SpecError):
        key = error.key.removeprefix("grid.")
        return SpecError(source, f"{section}.{key}" if key != error.key else key, error.problem)
    if " point " in error.source:
        return ScenarioError(f"{source} [{section}]", error.key, error.problem)
    return error


def sweep_points(spec: TuneSpec, overrides: Mapping[str, Any], section: str) -> list[PointPlan]:
    """The validated runs (case × seed) of ``overrides``, by :func:`hrsm.sweep.spec.expand`.

    Args:
        spec: The tuning spec.
        overrides: Scenario key -> value.
        section: ``"space"`` or ``"baseline"``, for messages.

    Raises:
        SpecError: a key cannot be set (reserved, or set by ``duration``/``controller``).
        ScenarioError: the data with ``overrides`` is invalid (the key is named).
    """
    data: dict[str, Any] = {"scenario": spec.scenario, "seeds": list(spec.seeds)}
    if spec.duration is not None:
        data["duration"] = spec.duration
    if spec.controller is not None:
        data["controller"] = spec.controller
    if overrides:
        data["grid"] = {key: [value] for key, value in overrides.items()}
    if spec.cases:
        data["cases"] = [{"name": name, **keys} for name, keys in spec.cases]
    try:
        return list(expand(parse_spec(data, spec.source, spec.base_dir)).points)
    except (SpecError, ScenarioError) as error:
        raise _relabel(error, spec.source, section) from None


def trial_points(spec: TuneSpec, params: Mapping[str, Any]) -> list[PointPlan]:
    """The runs of one trial: its parameters applied, one validated scenario per case × seed."""
    return sweep_points(spec, params, "space")


def _validate_against_schema(spec: TuneSpec) -> None:
    lows = {key: r.low for key, r in spec.space.items()}
    for key, value_range in spec.space.items():
        for value in (value_range.low, value_range.high):
            sweep_points(spec, {**lows, key: value}, "space")
    sweep_points(spec, spec.baseline, "baseline")


def _scenario_seed(spec: TuneSpec) -> int:
    data = tomllib.loads(spec.scenario_path.read_text(encoding="utf-8"))
    return int(data.get("simulation", {}).get("seed", 0))


def parse_tune_spec(
    data: Mapping[str, Any], source: str = "<spec>", base_dir: Path | None = None
) -> TuneSpec:
    """Check a tuning spec's TOML data, including its keys against the scenario schema.

    Args:
        data: The spec as read by ``tomllib``.
        source: The spec file, for messages.
        base_dir: Folder a relative ``scenario`` path is relative to (default: the cwd).

    Raises:
        SpecError: an unknown, missing or invalid key of the spec (named).
        ScenarioError: a ``[space]`` or ``[baseline]`` key or value the scenario schema
            refuses (named).
    """
    unknown = [key for key in data if key not in _TOP_KEYS]
    if unknown:
        raise SpecError(
            source,
            unknown[0],
            f"unknown key; a tuning spec has {', '.join(_TOP_KEYS)} (scenario keys go under "
            "[space] or [baseline])",
        )
    base_dir = base_dir or Path.cwd()
    sweep_keys = ("scenario", "duration", "controller", "seeds", "cases")
    sweep_data = {k: data[k] for k in sweep_keys if k in data}
    if "scenario" not in data:
        raise SpecError(source, "scenario", "missing key")
    sweep = parse_spec(sweep_data, source, base_dir)  # scenario, duration, controller, seeds, cases
    seed = data.get("seed", 0)
    if not (_is_int(seed) and seed >= 0):
        raise SpecError(source, "seed", f"{seed!r}: expected an integer >= 0")
    sampler = _choice(source, data, "sampler", SAMPLERS)
    _check_sampler(source, sampler)
    space_table = _table(source, data, "space", required=True)
    space = {key: _range(source, key, value) for key, value in space_table.items()}
    objective = _objective(source, _table(source, data, "objective", required=True))
    bounds, status = _constraints(source, _table(source, data, "constraints", required=False))
    baseline = _table(source, data, "baseline", required=False)
    for key in baseline:
        try:
            parse_key(key)
        except ScenarioError as error:
            raise SpecError(source, f"baseline.{key}", error.problem) from None
    spec = TuneSpec(
        source=source,
        data=dict(data),
        scenario=sweep.scenario,
        scenario_path=sweep.scenario_path,
        base_dir=base_dir,
        duration=sweep.duration,
        controller=sweep.controller,
        trials=_positive_int(source, data, "trials", None),
        batch=_positive_int(source, data, "batch", 1),
        seed=int(seed),
        sampler=sampler,
        seeds=sweep.seeds or (0,),
        aggregate=_choice(source, data, "aggregate", AGGREGATES),
        space=space,
        objective=objective,
        bounds=bounds,
        status=status,
        baseline=dict(baseline),
        cases=sweep.cases,
    )
    sweep_points(spec, {}, "scenario")  # the scenario file itself, reported as for hrsm run
    if sweep.seeds is None:
        spec = dataclasses.replace(spec, seeds=(_scenario_seed(spec),))
    _validate_against_schema(spec)
    return spec


def load_tune_spec(path: str | os.PathLike[str]) -> TuneSpec:
    """Read and check a tuning spec file (a relative ``scenario`` is relative to the file).

    Raises:
        SpecError: the file cannot be read, is not TOML, or has an invalid key.
        ScenarioError: a ``[space]`` or ``[baseline]`` key the scenario schema refuses.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise SpecError(str(path), "", f"cannot be read ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise SpecError(str(path), "", f"TOML syntax error: {error}") from None
    return parse_tune_spec(data, str(path), path.resolve().parent)
