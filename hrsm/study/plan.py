"""What the impedance study runs and what it measures: its data types, shared by the report.

:class:`ImpedanceStudy` (arms × conditions × seeds, the presets), the arms' scenario
overrides (:data:`ARMS`, :data:`APPROACH`), a cell of the results (:class:`StudyCell`, its
statistics :func:`interval95`, :func:`mean_metrics`, :func:`summarise`), the tuning's outcome
(:class:`Tuning`), the finished study (:class:`StudyResult`), and the plan files the runs are
made from (:func:`arm_scenario`, :func:`write_plan_file`). The orchestration is
:mod:`hrsm.study.impedance`, the report :mod:`hrsm.study.report`, the tuning
:mod:`hrsm.study.tuning`: this module imports none of them.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from hrsm.analysis.claims import metric_value
from hrsm.errors import InvalidParameterError
from hrsm.scenarios.loader import packaged_scenario_path
from hrsm.study.conditions import S1_APPROACH_SPEED, S1_WRAP_END, Condition, study_conditions
from hrsm.sweep import apply_overrides

__all__ = [
    "APPROACH",
    "ARMS",
    "ARM_LABELS",
    "CHALLENGER_ARMS",
    "SCENARIOS",
    "SEED_FREE_ARMS",
    "SKIN_DAMPING",
    "SKIN_LINKS",
    "SKIN_SENSING_OF",
    "STUDY_METRICS",
    "ImpedanceStudy",
    "StudyCell",
    "StudyResult",
    "Tuning",
    "arm_scenario",
    "interval95",
    "mean_metrics",
    "skin_table",
    "summarise",
    "write_if_changed",
    "write_plan_file",
]

_TARGET_IMPEDANCE = {
    "controller.impedance": False,
    "controller.segments[0].force.law": "target_impedance",
}

#: The arms and their scenario overrides (module docstring); ``tuned`` adds the tuned gains,
#: the arms of :data:`SKIN_SENSING_OF` the skin damping of :func:`skin_table`.
ARMS: dict[str, dict[str, Any]] = {
    "position_only": {"controller.force_control": False},
    "hybrid": {"controller.impedance": False},
    "impedance": {"controller.impedance": True},
    "tuned": {"controller.impedance": True},
    "target_impedance": _TARGET_IMPEDANCE,
    "skin": {"controller.impedance": False},
    "gentle": _TARGET_IMPEDANCE,
    "gentle_proximity": _TARGET_IMPEDANCE,
}

#: How the report names the arms.
ARM_LABELS = {
    "position_only": "(a) position only",
    "hybrid": "(b) hybrid, no impedance",
    "impedance": "(c) hybrid + impedance, paper gains",
    "tuned": "(d) hybrid + impedance, tuned gains",
    "target_impedance": "(e) target impedance",
    "skin": "(f) skin damping, contact sensing",
    "gentle": "(g) target impedance + skin, contact sensing",
    "gentle_proximity": "(h) target impedance + skin, proximity sensing",
}

#: The arms judged against (b) by the scenario's claims, in the report's order.
CHALLENGER_ARMS = ("impedance", "tuned", "target_impedance", "skin", "gentle", "gentle_proximity")

#: The arms with skin damping, and what their skin senses.
SKIN_SENSING_OF = {"skin": "contact", "gentle": "contact", "gentle_proximity": "proximity"}

#: The damped links per scenario: the links the wrap lays on its target (scenario 1 links
#: 6-15 on the truss, scenario 2 links 15-24 on the object).
SKIN_LINKS = {"scenario1": "6-15", "scenario2": "15-24"}

#: B_k [N s/m] of the skin arms: the design note's 300 (B_k ≫ m_k / T for a link of a few kg
#: and an impact of ≈ 40 ms).
SKIN_DAMPING = 300.0


def skin_table(scenario: str, sensing: str) -> dict[str, Any]:
    """The ``controller.segments[0].skin`` table of a skin arm in ``scenario``."""
    return {"links": SKIN_LINKS[scenario], "damping": SKIN_DAMPING, "sensing": sensing}


#: Arms whose runs do not depend on the noise seed (no sensor read): two seeds suffice.
SEED_FREE_ARMS = ("position_only",)

#: The bounded approach of every arm, per scenario: scenario 1 2 cm/s from 8 s (the end of
#: the planned wrap), so a plan that reaches the truss makes contact as before and one that
#: stops short is completed at 2 cm/s; scenario 2 2 cm/s from 5 s (its wrap's end).
APPROACH: dict[str, dict[str, Any]] = {
    "scenario1": {
        "controller.segments[0].force.approach_speed": S1_APPROACH_SPEED,
        "controller.segments[0].force.approach_start": S1_WRAP_END,
    },
    "scenario2": {
        "controller.segments[0].force.approach_speed": 0.02,
        "controller.segments[0].force.approach_start": 5.0,
    },
}

#: The scenarios a study can run.
SCENARIOS = tuple(APPROACH)

#: (metrics.json path, label, scale to the table's unit), per scenario (issue 19's metrics).
STUDY_METRICS: dict[str, tuple[tuple[str, str, float], ...]] = {
    "scenario1": (
        ("contact_transitions", "transitions (links 6-15)", 1.0),
        ("peak_normal_force_N", "peak link-14 force [N]", 1.0),
        ("peak_normal_force_any_link_N", "peak force, any link [N]", 1.0),
        ("force_phases[0].mean_N", "link-14 mean, last 5 s [N]", 1.0),
        ("force_phases[0].rmse_N", "link-14 RMSE to F_d, last 5 s [N]", 1.0),
        ("force_link_first_contact_s", "link-14 first contact [s]", 1.0),
        ("ee_position_rmse_m", "tip position RMSE [mm]", 1000.0),
        ("ee_velocity_rmse_mps", "tip velocity RMSE [mm/s]", 1000.0),
        ("max_penetration_m", "max penetration [mm]", 1000.0),
    ),
    "scenario2": (
        ("contact_transitions", "transitions (links 14-24)", 1.0),
        ("peak_normal_force_N", "peak link-24 force [N]", 1.0),
        ("peak_normal_force_any_link_N", "peak force, any link [N]", 1.0),
        ("force_phases[1].mean_N", "link-24 mean, 5-10 s [N]", 1.0),
        ("force_phases[1].rmse_N", "link-24 RMSE to F_d, 5-10 s [N]", 1.0),
        ("force_link_first_contact_s", "link-24 first contact [s]", 1.0),
        ("grip_contact_fraction", "grip fraction after 8 s", 1.0),
        ("object_position_error_max_m", "object error, max [mm]", 1000.0),
        ("max_penetration_m", "max penetration [mm]", 1000.0),
    ),
}


def _scenario_data(scenario: str) -> dict[str, Any]:
    return tomllib.loads(packaged_scenario_path(scenario).read_text(encoding="utf-8"))


@dataclass(frozen=True)
class ImpedanceStudy:
    """What the study runs (the presets: :meth:`full`, :meth:`reduced`, :meth:`quick`).

    Attributes:
        scenario: ``"scenario1"`` or ``"scenario2"``.
        conditions: Names of :func:`hrsm.study.conditions.study_conditions` to run (the
            nominal first); None: all of them.
        seeds: Sensor-noise seeds of every cell.
        headline_seeds: Further seeds of the nominal condition (the headline cells).
        duration: Simulated time per run [s]: scenario 1's contacts and the settling on
            F_d happen within 12 s; scenario 2's grip is judged over 5-10 s.
        arms: Names of :data:`ARMS` to run.
        trials: Tuning trials of the tuned arm (:mod:`hrsm.study.tuning`).
        tuning_seeds: Seeds every tuning trial runs on each training condition.
        tuning_objective: (metric, weight) of the tuning's objective (:mod:`hrsm.study.tuning`);
            the paper's two impedance claims by default.
    """

    scenario: str = "scenario1"
    conditions: tuple[str, ...] | None = None
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    headline_seeds: tuple[int, ...] = tuple(range(6, 21))
    duration: float = 12.0
    arms: tuple[str, ...] = tuple(ARMS)
    trials: int = 24
    tuning_seeds: tuple[int, ...] = (1,)
    tuning_objective: tuple[tuple[str, float], ...] = (
        ("peak_normal_force_N", 1.0),
        ("contact_transitions", 1.0),
    )

    def __post_init__(self) -> None:
        if self.scenario not in SCENARIOS:
            raise InvalidParameterError("study.scenario", self.scenario, f"one of {SCENARIOS}")
        unknown = [arm for arm in self.arms if arm not in ARMS]
        if unknown or not self.arms:
            raise InvalidParameterError("study.arms", list(self.arms), f"names of {list(ARMS)}")
        if len(self.seeds) < 2 or len(set(self.seeds)) != len(self.seeds):
            raise InvalidParameterError("study.seeds", list(self.seeds), "two distinct or more")
        if set(self.headline_seeds) & set(self.seeds):
            raise InvalidParameterError(
                "study.headline_seeds", list(self.headline_seeds), "seeds not in study.seeds"
            )
        if not (math.isfinite(self.duration) and self.duration > 0.0):
            raise InvalidParameterError("study.duration", self.duration, "a time > 0 [s]")
        if self.trials < 1:
            raise InvalidParameterError("study.trials", self.trials, "an integer >= 1")
        known = {c.name for c in study_conditions(self.scenario)}
        chosen = self.conditions
        if chosen is not None and (not chosen or chosen[0] != "nominal" or set(chosen) - known):
            raise InvalidParameterError(
                "study.conditions", list(chosen), f"'nominal' first, then names of {sorted(known)}"
            )

    @classmethod
    def full(cls, scenario: str = "scenario1") -> ImpedanceStudy:
        """Every condition, 5 seeds per cell, 20 on the nominal, the scenario's whole run.

        (Scenario 1 20 s, scenario 2 30 s: the gentle arms are judged on the 10 N phase and,
        in scenario 2, the transport; the first impedance study ran 12 s and 10 s.)
        """
        if scenario not in SCENARIOS:
            raise InvalidParameterError("study.scenario", scenario, f"one of {SCENARIOS}")
        duration = float(_scenario_data(scenario)["simulation"]["duration"])
        return cls(scenario=scenario, duration=duration)

    @classmethod
    def reduced(cls, scenario: str = "scenario1") -> ImpedanceStudy:
        """What fits a few hours of this 2-core machine today (documented in the report)."""
        conditions = {
            "scenario1": ("nominal", "normal_-2cm", "normal_+2cm", "normal_+5cm", "wrap_2s"),
            "scenario2": ("nominal", "object_+2cm", "mass_70pct"),
        }[scenario]
        return cls(
            scenario=scenario,
            conditions=conditions,
            seeds=(1, 2),
            headline_seeds=(3,),
            duration=12.0 if scenario == "scenario1" else 10.0,
            trials=6,
        )

    @classmethod
    def quick(cls, scenario: str = "scenario1") -> ImpedanceStudy:
        """A smoke run of every step: two conditions, two seeds, 2 trials, before any contact.

        Scenario 1 runs 0.3 s, scenario 2 1.6 s (its judged 5 N phase starts at 1.5 s).
        Nothing touches yet, so the tuning minimises the force link's RMSE to F_d (the
        contact metrics are 0 and cannot be normalised): a pipeline check, not a result.
        """
        first = {"scenario1": "normal_+2cm", "scenario2": "object_+2cm"}[scenario]
        window = {"scenario1": "force_phases[0].rmse_N", "scenario2": "force_phases[1].rmse_N"}
        return cls(
            scenario=scenario,
            conditions=("nominal", first),
            seeds=(1, 2),
            headline_seeds=(3,),
            duration=0.3 if scenario == "scenario1" else 1.6,
            trials=2,
            tuning_objective=((window[scenario], 1.0),),
        )

    def chosen_conditions(self) -> tuple[Condition, ...]:
        """The conditions run, in order (the nominal first)."""
        every = study_conditions(self.scenario)
        if self.conditions is None:
            return every
        by_name = {c.name: c for c in every}
        return tuple(by_name[name] for name in self.conditions)

    def arm_seeds(self, arm: str) -> tuple[tuple[int, ...], tuple[int, ...]]:
        """(grid seeds, headline seeds) of ``arm``."""
        if arm in SEED_FREE_ARMS:
            return self.seeds[:2], ()
        return self.seeds, self.headline_seeds


@dataclass(frozen=True)
class StudyCell:
    """One arm in one condition over the seeds: per metric (mean, low, high, n).

    Attributes:
        arm: Name in :data:`ARMS`.
        condition: The condition.
        values: metrics path -> (mean, low, high, n) in SI (:func:`interval95`).
        statuses: Every run's status.
        metrics: The mean over the completed runs of every numeric metric, nested as
            ``metrics.json`` (what the claims read, :func:`mean_metrics`).
        runs: The completed runs' ``metrics.json``, in seed order.
    """

    arm: str
    condition: Condition
    values: dict[str, tuple[float, float, float, int]] = field(default_factory=dict)
    statuses: tuple[str, ...] = ()
    metrics: dict[str, Any] = field(default_factory=dict)
    runs: tuple[dict[str, Any], ...] = ()


@dataclass(frozen=True)
class StudyResult:
    """A finished study: its cells, the tuned gains and where the report is."""

    study: ImpedanceStudy
    cells: tuple[StudyCell, ...]
    tuned: Mapping[str, Any]
    report: Path


def interval95(values: Sequence[float | None]) -> tuple[float, float, float, int]:
    """(mean, low, high, n) of a Student-t 95 % interval of the mean; NaN bounds for n < 2."""
    from scipy import stats

    data = np.asarray([v for v in values if v is not None and math.isfinite(v)], dtype=float)
    n = int(data.size)
    if n == 0:
        return (math.nan, math.nan, math.nan, 0)
    mean = float(data.mean())
    if n < 2:
        return (mean, math.nan, math.nan, 1)
    half = float(stats.t.ppf(0.975, n - 1) * data.std(ddof=1) / math.sqrt(n))
    return (mean, mean - half, mean + half, n)


def mean_metrics(runs: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """The leaf-wise mean of several ``metrics.json`` (numbers averaged, the rest from the first).

    A leaf that is None in some run is averaged over the runs that have a number; None when
    none has. Lists (``force_phases``) are averaged item by item over the runs that have
    that item.
    """
    if not runs:
        return {}

    def mean(values: list[Any]) -> Any:
        present = [v for v in values if v is not None]
        if not present:
            return None
        first = present[0]
        if isinstance(first, dict):
            return {k: mean([v.get(k) for v in present if isinstance(v, dict)]) for k in first}
        if isinstance(first, list):
            size = max(len(v) for v in present if isinstance(v, list))
            return [
                mean([v[i] for v in present if isinstance(v, list) and i < len(v)])
                for i in range(size)
            ]
        if isinstance(first, bool) or not isinstance(first, int | float):
            return first
        numbers = [float(v) for v in present if isinstance(v, int | float)]
        return math.fsum(numbers) / len(numbers)

    return mean(list(runs))


def _read_metrics(folder: Path, point: str) -> dict[str, Any] | None:
    """A point's metrics.json, without force phases that have no simulated time.

    Runs written before :func:`hrsm.analysis.metrics.compute_metrics` dropped them list a phase
    that starts at the run's last instant (scenario 2's 10 N phase at 10 s) with that one
    sample's mean; a claim on such a phase is not assessed, as in a run written now.
    """
    path = folder / "points" / point / "metrics.json"
    try:
        metrics = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    phases = metrics.get("force_phases")
    if isinstance(phases, list):
        metrics["force_phases"] = [
            phase
            for phase in phases
            if not isinstance(phase, dict) or phase.get("t1", math.inf) > phase.get("t0", 0.0)
        ]
    return metrics


def summarise(
    rows: Mapping[str, Sequence[tuple[Path, Mapping[str, Any]]]], study: ImpedanceStudy
) -> list[StudyCell]:
    """The cells (arm × condition) of the sweeps' rows, in the study's order.

    Args:
        rows: Per arm, (campaign folder, results.csv row) of every point it ran.
        study: The study.
    """
    cells = []
    metrics_of = STUDY_METRICS[study.scenario]
    for arm in study.arms:
        for condition in study.chosen_conditions():
            chosen = [(f, r) for f, r in rows.get(arm, ()) if r.get("case") == condition.name]
            chosen.sort(key=lambda item: int(item[1]["seed"]))
            runs = []
            for folder, row in chosen:
                if row.get("status") != "completed":
                    continue
                metrics = _read_metrics(folder, str(row["point"]))
                if metrics is not None:
                    runs.append(metrics)
            values = {
                path: interval95([metric_value(run, path) for run in runs])
                for path, _, _ in metrics_of
            }
            statuses = tuple(str(row.get("status")) for _, row in chosen)
            cells.append(
                StudyCell(arm, condition, values, statuses, mean_metrics(runs), tuple(runs))
            )
    return cells


@dataclass(frozen=True)
class Tuning:
    """The tuning's outcome.

    Attributes:
        params: The best feasible trial's gains (scenario key -> value); the paper's gains
            when no trial is feasible.
        result: The :class:`hrsm.tune.TuneResult`.
        spec: The spec file.
        feasible: Whether some trial met every constraint.
    """

    params: Mapping[str, Any]
    result: Any
    spec: Path
    feasible: bool


def arm_scenario(study: ImpedanceStudy, arm: str, tuned: Mapping[str, Any]) -> dict[str, Any]:
    """The scenario data every run of ``arm`` starts from (approach, the arm's overrides)."""
    overrides = {**APPROACH[study.scenario], **ARMS[arm]}
    if arm in SKIN_SENSING_OF:
        skin = skin_table(study.scenario, SKIN_SENSING_OF[arm])
        overrides["controller.segments[0].skin"] = skin
    if arm == "tuned":
        overrides.update(tuned)
    data = apply_overrides(_scenario_data(study.scenario), overrides, study.scenario)
    data["name"] = f"{study.scenario}_{arm}"
    return data


def write_plan_file(path: Path, text: str, runs: Path) -> Path:
    """Write a plan file (an arm's scenario, the tuning's spec) unless it holds ``text``.

    A plan file that ``runs`` (the folder of the runs made from it) already used is never
    rewritten with other text: the study refuses before anything changes, so a folder whose
    code or claims moved on keeps the files its runs came from.

    Raises:
        InvalidParameterError: ``path`` holds other text and ``runs`` exists.
    """
    if path.exists() and runs.exists() and path.read_text(encoding="utf-8") != text:
        raise InvalidParameterError(
            "--out",
            str(path.parent.parent if path.parent.name == "scenarios" else path.parent),
            f"a study folder made by this code ({path.name} differs from what its runs used): "
            "choose another --out, or --report-only to rewrite its report",
        )
    return write_if_changed(path, text)


def write_if_changed(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` unless it holds it already; returns ``path``.

    A resumed study keeps its files' times, so a rerun with the same plan rewrites nothing.
    """
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")
    return path
