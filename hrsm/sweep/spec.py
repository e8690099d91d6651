"""The sweep spec (TOML): parse, check, and expand it into validated points.

A spec names a scenario and the scenario keys to vary::

    scenario = "scenario1"            # a shipped name or a path (relative to the spec)
    duration = 0.5                    # optional: overrides [simulation].duration [s]
    controller = "paper"              # optional: paper | qp
    seeds = [1, 2, 3]                 # optional: every point once per seed
    seed = 7                          # optional: base of the derived seeds (default: the file's)
    [grid]                            # Cartesian product, first key slowest
    "controller.impedance" = [true, false]
    [random]                          # optional: n seeded draws, combined with the grid
    n = 20
    seed = 3
    "object.mass" = { dist = "normal", mean = 100.0, std = 10.0 }
    [[cases]]                         # optional: named sets of overrides (conditions)
    name = "nominal"
    [[cases]]
    name = "truss_2cm_off"
    "obstacles[0].center" = [-0.29, 1.68, 0.0]

Choices the issue leaves open, made here:

* **Grid and random combine as a product**: every grid combination is run with the same n
  draws (common random numbers), so two grid values are compared on the same draws.
* **Cases** are conditions that no single key describes (a moved target *and* a shorter
  plan): each ``[[cases]]`` table is a ``name`` and the scenario keys it sets. Cases are the
  outermost loop of the product (case × grid × draws × seeds); a key may be set by cases or
  swept by grid/random, not both; ``results.csv`` gains a ``case`` column (the name), and
  ``points.jsonl`` records it beside the overrides. Derived seeds restart in every case
  (point k of each case gets the same one), so cases are compared on the same noise.
* **Draw order**: one ``numpy.random.default_rng(random.seed)`` draws the n values of each
  random key in the order the keys appear in the spec.
* **Derived seeds**: without ``seeds``, point k (in grid x draw order) runs with seed
  ``SeedSequence([base, k]).generate_state(1)[0]``, base the spec's ``seed`` or the
  scenario's ``simulation.seed``; with ``seeds``, every combination runs once per listed
  seed (seed innermost). Either way a point's numbers depend only on its definition.
* ``duration`` and ``controller`` are written into the point's scenario data
  (``simulation.duration``, ``controller.kind``), so ``points/<id>/scenario.toml`` alone
  reproduces the point with ``hrsm run``. (A scenario file references no other file, see
  :mod:`hrsm.scenarios.loader`, so the written copy is self-contained wherever it lands;
  a relative ``scenario`` path in the spec is resolved against the spec's folder.)

Every point's scenario data is validated with the scenario schema while the spec is expanded,
before anything runs; a bad key or value raises :class:`hrsm.errors.ScenarioError` naming the
key in the schema's own format.
"""

from __future__ import annotations

import hashlib
import itertools
import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from hrsm.errors import ScenarioError
from hrsm.scenarios.loader import PACKAGED_SCENARIOS, packaged_scenario_path, parse_scenario
from hrsm.scenarios.overrides import apply_overrides, parse_key
from hrsm.sweep.errors import SpecError

__all__ = [
    "DISTRIBUTIONS",
    "Distribution",
    "PointPlan",
    "SweepPlan",
    "SweepSpec",
    "derived_seed",
    "expand",
    "load_spec",
    "parse_spec",
]

#: Distributions of ``[random]`` keys and their parameters.
DISTRIBUTIONS: dict[str, tuple[str, ...]] = {
    "uniform": ("low", "high"),
    "normal": ("mean", "std"),
    "loguniform": ("low", "high"),
    "choice": ("values",),
}

_TOP_KEYS = (
    "scenario",
    "duration",
    "controller",
    "seeds",
    "seed",
    "grid",
    "random",
    "cases",
)
#: Keys the spec sets through its own fields; sweeping them directly would be ambiguous.
_RESERVED = {"simulation.seed": "seeds (or seed)"}


@dataclass(frozen=True)
class Distribution:
    """One ``[random]`` key: ``dist`` and its parameters."""

    kind: str
    params: Mapping[str, Any]

    def draw(self, rng: np.random.Generator, n: int) -> list[Any]:
        """``n`` values as Python scalars (TOML-writable)."""
        p = self.params
        if self.kind == "uniform":
            return [float(x) for x in rng.uniform(p["low"], p["high"], n)]
        if self.kind == "normal":
            return [float(x) for x in rng.normal(p["mean"], p["std"], n)]
        if self.kind == "loguniform":
            low, high = math.log(p["low"]), math.log(p["high"])
            return [float(math.exp(x)) for x in rng.uniform(low, high, n)]
        values = list(p["values"])
        return [values[int(i)] for i in rng.integers(0, len(values), n)]


@dataclass(frozen=True)
class SweepSpec:
    """A parsed, checked spec (see the module docstring for the format).

    Attributes:
        source: The spec file, for messages.
        data: The spec's TOML data as read (compared on resume).
        scenario: ``scenario`` as written.
        scenario_path: The scenario file it resolves to.
        duration: Simulated time [s], or None for the file's.
        controller: ``"paper"``, ``"qp"`` or None for the file's.
        seeds: The listed seeds, or None.
        seed: Base of the derived seeds, or None for the scenario's.
        grid: Swept key -> its values, in spec order.
        random_n: Number of random draws (0 without ``[random]``).
        random_seed: Seed of the draws.
        random: Random key -> its distribution, in spec order.
        cases: (name, scenario key -> value) of each ``[[cases]]`` table, in spec order.
    """

    source: str
    data: Mapping[str, Any]
    scenario: str
    scenario_path: Path
    duration: float | None = None
    controller: str | None = None
    seeds: tuple[int, ...] | None = None
    seed: int | None = None
    grid: Mapping[str, tuple[Any, ...]] = field(default_factory=dict)
    random_n: int = 0
    random_seed: int = 0
    random: Mapping[str, Distribution] = field(default_factory=dict)
    cases: tuple[tuple[str, Mapping[str, Any]], ...] = ()

    @property
    def swept_keys(self) -> tuple[str, ...]:
        """``case`` (with cases), grid keys, random keys: results.csv's columns after ``point``."""
        return ("case", *self.grid, *self.random) if self.cases else (*self.grid, *self.random)


@dataclass(frozen=True)
class PointPlan:
    """One run of the campaign, validated.

    Attributes:
        index: 0-based position in the campaign.
        id: Zero-padded index, the folder name under ``points/``.
        overrides: Swept key -> value of this point.
        seed: The run's seed.
        scenario_toml: The point's whole scenario file (overrides, duration, controller and
            seed applied), already validated.
        case: The ``[[cases]]`` name of the point, or None for a spec without cases.
    """

    index: int
    id: str
    overrides: Mapping[str, Any]
    seed: int
    scenario_toml: str
    case: str | None = None

    def record(self) -> dict[str, Any]:
        """The point's line of ``points.jsonl``."""
        digest = hashlib.sha256(self.scenario_toml.encode("utf-8")).hexdigest()
        record: dict[str, Any] = {"point": self.id}
        if self.case is not None:
            record["case"] = self.case
        record.update(
            {"overrides": dict(self.overrides), "seed": self.seed, "scenario_sha256": digest}
        )
        return record

    def columns(self) -> dict[str, Any]:
        """The swept values of ``results.csv``'s row: ``case`` (if any) and the overrides."""
        return dict(self.overrides) if self.case is None else {"case": self.case, **self.overrides}


@dataclass(frozen=True)
class SweepPlan:
    """A spec expanded into its points."""

    spec: SweepSpec
    points: tuple[PointPlan, ...]


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _is_number(value: object) -> bool:
    return (_is_int(value) or isinstance(value, float)) and math.isfinite(value)  # type: ignore[arg-type]


def _distribution(source: str, key: str, value: object) -> Distribution:
    where = f"random.{key}"
    if not isinstance(value, dict) or "dist" not in value:
        raise SpecError(
            source, where, f"{value!r}: expected a table such as {{ dist = 'uniform', ... }}"
        )
    kind = value["dist"]
    if kind not in DISTRIBUTIONS:
        raise SpecError(source, where, f"dist = {kind!r}: expected one of {list(DISTRIBUTIONS)}")
    params = {k: v for k, v in value.items() if k != "dist"}
    wanted = DISTRIBUTIONS[kind]
    if set(params) != set(wanted):
        raise SpecError(
            source, where, f"a {kind!r} draw takes {', '.join(wanted)}; got {sorted(params)}"
        )
    if kind == "choice":
        if not isinstance(params["values"], list) or not params["values"]:
            raise SpecError(source, f"{where}.values", "expected a non-empty list")
        return Distribution(kind, params)
    for name, number in params.items():
        if not _is_number(number):
            raise SpecError(source, f"{where}.{name}", f"{number!r}: expected a finite number")
    if kind == "normal" and params["std"] < 0:
        raise SpecError(source, f"{where}.std", f"{params['std']!r}: expected >= 0")
    if kind in ("uniform", "loguniform") and params["high"] < params["low"]:
        raise SpecError(source, f"{where}.high", f"{params['high']!r}: expected >= low")
    if kind == "loguniform" and params["low"] <= 0:
        raise SpecError(source, f"{where}.low", f"{params['low']!r}: expected > 0")
    return Distribution(kind, params)


def _swept_key(source: str, section: str, key: str) -> None:
    try:
        parse_key(key)
    except ScenarioError as error:
        raise SpecError(source, f"{section}.{key}", error.problem) from None
    if key in _RESERVED:
        raise SpecError(source, f"{section}.{key}", f"set it with {_RESERVED[key]}")


def _resolve_scenario(source: str, base_dir: Path, scenario: object) -> Path:
    if not isinstance(scenario, str) or not scenario:
        raise SpecError(
            source, "scenario", f"{scenario!r}: expected {PACKAGED_SCENARIOS} or a path"
        )
    if scenario in PACKAGED_SCENARIOS:
        return packaged_scenario_path(scenario)
    path = Path(scenario)
    return path if path.is_absolute() else base_dir / path


def parse_spec(
    data: Mapping[str, Any], source: str = "<spec>", base_dir: Path | None = None
) -> SweepSpec:
    """Check a spec's TOML data.

    Args:
        data: The spec as read by ``tomllib``.
        source: The spec file, for messages.
        base_dir: Folder a relative ``scenario`` path is relative to (default: the cwd).

    Raises:
        SpecError: an unknown, missing or invalid key (named).
    """
    unknown = [key for key in data if key not in _TOP_KEYS]
    if unknown:
        raise SpecError(
            source,
            unknown[0],
            f"unknown key; a spec has {', '.join(_TOP_KEYS)} (scenario keys go under [grid] "
            "or [random])",
        )
    if "scenario" not in data:
        raise SpecError(source, "scenario", "missing key")
    scenario_path = _resolve_scenario(source, base_dir or Path.cwd(), data["scenario"])
    duration = data.get("duration")
    if duration is not None and not (_is_number(duration) and duration > 0):
        raise SpecError(source, "duration", f"{duration!r}: expected a time > 0 [s]")
    controller = data.get("controller")
    if controller not in (None, "paper", "qp"):
        raise SpecError(source, "controller", f"{controller!r}: expected 'paper' or 'qp'")
    seeds = data.get("seeds")
    if seeds is not None:
        if not isinstance(seeds, list) or not seeds or not all(_is_int(s) for s in seeds):
            raise SpecError(source, "seeds", f"{seeds!r}: expected a non-empty list of integers")
        if any(s < 0 for s in seeds) or len(set(seeds)) != len(seeds):
            raise SpecError(source, "seeds", f"{seeds!r}: expected distinct integers >= 0")
    seed = data.get("seed")
    if seed is not None and not (_is_int(seed) and seed >= 0):
        raise SpecError(source, "seed", f"{seed!r}: expected an integer >= 0")
    grid_data = data.get("grid", {})
    if not isinstance(grid_data, dict):
        raise SpecError(source, "grid", "expected a table of key = [values]")
    grid: dict[str, tuple[Any, ...]] = {}
    for key, values in grid_data.items():
        _swept_key(source, "grid", key)
        if not isinstance(values, list) or not values:
            raise SpecError(source, f"grid.{key}", f"{values!r}: expected a non-empty list")
        grid[key] = tuple(values)
    random_data = data.get("random")
    random: dict[str, Distribution] = {}
    n, random_seed = 0, 0
    if random_data is not None:
        if not isinstance(random_data, dict):
            raise SpecError(source, "random", "expected a table")
        n = random_data.get("n")
        if not (_is_int(n) and n >= 1):
            raise SpecError(source, "random.n", f"{n!r}: expected an integer >= 1")
        random_seed = random_data.get("seed", 0)
        if not (_is_int(random_seed) and random_seed >= 0):
            raise SpecError(source, "random.seed", f"{random_seed!r}: expected an integer >= 0")
        for key, value in random_data.items():
            if key in ("n", "seed"):
                continue
            _swept_key(source, "random", key)
            if key in grid:
                raise SpecError(source, f"random.{key}", "is also in [grid]; sweep it in one")
            random[key] = _distribution(source, key, value)
        if not random:
            raise SpecError(source, "random", "no key to draw (only n and seed)")
    cases = _cases(source, data.get("cases"), (*grid, *random))
    case_keys = [(f"cases[{i}]", key) for i, (_, keys) in enumerate(cases) for key in keys]
    for section, key in [
        *(("grid", k) for k in grid),
        *(("random", k) for k in random),
        *case_keys,
    ]:
        if key == "simulation.duration" and duration is not None:
            raise SpecError(source, f"{section}.{key}", "swept and also set by duration")
        if key == "controller.kind" and controller is not None:
            raise SpecError(source, f"{section}.{key}", "swept and also set by controller")
    return SweepSpec(
        source=source,
        data=dict(data),
        scenario=data["scenario"],
        scenario_path=scenario_path,
        duration=None if duration is None else float(duration),
        controller=controller,
        seeds=None if seeds is None else tuple(seeds),
        seed=seed,
        grid=grid,
        random_n=n,
        random_seed=random_seed,
        random=random,
        cases=cases,
    )


def _cases(
    source: str, data: object, swept: tuple[str, ...]
) -> tuple[tuple[str, Mapping[str, Any]], ...]:
    """The checked ``[[cases]]`` tables: (name, key -> value) each, in spec order."""
    if data is None:
        return ()
    if not isinstance(data, list) or not data or not all(isinstance(c, dict) for c in data):
        raise SpecError(source, "cases", "expected [[cases]] tables, each a name and its keys")
    cases: list[tuple[str, Mapping[str, Any]]] = []
    for index, table in enumerate(data):
        where = f"cases[{index}]"
        name = table.get("name")
        if not isinstance(name, str) or not name.strip():
            raise SpecError(source, f"{where}.name", f"{name!r}: expected a non-empty string")
        if name in (other for other, _ in cases):
            raise SpecError(source, f"{where}.name", f"{name!r}: a case of that name exists")
        keys = {key: value for key, value in table.items() if key != "name"}
        for key in keys:
            _swept_key(source, where, key)
            if key in swept:
                raise SpecError(source, f"{where}.{key}", "is also swept; set it in one place")
        cases.append((name, keys))
    return tuple(cases)


def load_spec(path: str | os.PathLike[str]) -> SweepSpec:
    """Read and check a spec file (a relative ``scenario`` is relative to the file).

    Raises:
        SpecError: the file cannot be read, is not TOML, or has an invalid key.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as error:
        raise SpecError(str(path), "", f"cannot be read ({error.strerror})") from None
    except tomllib.TOMLDecodeError as error:
        raise SpecError(str(path), "", f"TOML syntax error: {error}") from None
    return parse_spec(data, str(path), path.resolve().parent)


def derived_seed(base: int, index: int) -> int:
    """Seed of point ``index`` when no seeds are listed: ``SeedSequence([base, index])``."""
    return int(np.random.SeedSequence([base, index]).generate_state(1)[0])


def _scenario_data(spec: SweepSpec) -> tuple[dict[str, Any], str]:
    source = spec.scenario if spec.scenario in PACKAGED_SCENARIOS else str(spec.scenario_path)
    try:
        text = spec.scenario_path.read_text(encoding="utf-8")
    except OSError as error:
        raise SpecError(
            spec.source, "scenario", f"{source} cannot be read ({error.strerror})"
        ) from None
    parse_scenario(text, source)  # the file itself must be valid, reported as for hrsm run
    return tomllib.loads(text), source


def _name_override(error: ScenarioError, overrides: Mapping[str, Any]) -> ScenarioError:
    """Report a bad value under the swept key (pydantic adds union tags to the location)."""
    for key in overrides:
        if error.key == key or error.key.startswith((f"{key}.", f"{key}[")):
            return ScenarioError(error.source, key, error.problem)
    return error


def expand(spec: SweepSpec) -> SweepPlan:
    """Every point of the campaign, each validated with the scenario schema.

    Raises:
        ScenarioError: the scenario file, or a point's overridden data, is invalid; the
            source names the spec and the point, the key is the schema's location.
        SpecError: the scenario cannot be read.
    """
    base, scenario_source = _scenario_data(spec)
    constants: dict[str, Any] = {}
    if spec.duration is not None:
        constants["simulation.duration"] = spec.duration
    if spec.controller is not None:
        constants["controller.kind"] = spec.controller
    base = apply_overrides(base, constants, scenario_source)
    base_seed = spec.seed if spec.seed is not None else base["simulation"].get("seed", 0)
    combos = list(itertools.product(*spec.grid.values())) or [()]
    rng = np.random.default_rng(spec.random_seed)
    columns = {key: dist.draw(rng, spec.random_n) for key, dist in spec.random.items()}
    draws = [{k: v[i] for k, v in columns.items()} for i in range(spec.random_n)] or [{}]
    cases: Sequence[tuple[str | None, Mapping[str, Any]]] = spec.cases or ((None, {}),)
    definitions: list[tuple[str | None, dict[str, Any], int]] = []
    for case, case_overrides in cases:  # derived seeds restart per case: common random numbers
        for combo_index, (combo, draw) in enumerate(itertools.product(combos, draws)):
            overrides = {**case_overrides, **dict(zip(spec.grid, combo, strict=True)), **draw}
            if spec.seeds is None:
                definitions.append((case, overrides, derived_seed(int(base_seed), combo_index)))
            else:
                definitions.extend((case, overrides, seed) for seed in spec.seeds)
    width = max(4, len(str(len(definitions) - 1)))
    points = []
    for index, (case, overrides, seed) in enumerate(definitions):
        point_id = f"{index:0{width}d}"
        where = f"{spec.source} point {point_id}"
        data = apply_overrides(base, overrides, where)
        data["simulation"]["seed"] = seed
        text = tomli_w.dumps(data)
        try:
            parse_scenario(text, where)
        except ScenarioError as error:
            raise _name_override(error, overrides) from None
        points.append(PointPlan(index, point_id, overrides, seed, text, case))
    return SweepPlan(spec, tuple(points))
