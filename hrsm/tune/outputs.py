"""``DIR/trials.csv`` and ``DIR/best.toml``.

``trials.csv`` has one row per trial, in trial-number order. Columns: ``number``; one per
``[space]`` key, named exactly as the key; one per objective metric (then any constraint
metric not among them), aggregated over the seeds as the objective is
(:mod:`hrsm.tune.objective`); ``objective``; ``feasible`` (scored, every constraint
satisfied); ``status`` (the worst run status of the trial: completed, diverged or failed);
``state`` (Optuna's: COMPLETE, FAIL, RUNNING); ``error``.

``best.toml`` is a complete scenario file: the scenario with the spec's ``duration`` and
``controller``, the best feasible trial's gains and the first of the spec's seeds, exactly
the run of that trial on that seed (``hrsm run DIR/best.toml`` reproduces it; ``--duration``
runs it longer). A comment at its top says where it came from.
"""

from __future__ import annotations

import csv
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hrsm.tune.spec import TuneSpec, trial_points

__all__ = [
    "BEST_FILE",
    "TRIALS_FILE",
    "best_row",
    "best_scenario",
    "trial_columns",
    "trial_rows",
    "write_best",
    "write_trials",
]

TRIALS_FILE = "trials.csv"
BEST_FILE = "best.toml"


def trial_columns(spec: TuneSpec) -> list[str]:
    """The columns of trials.csv (see the module docstring)."""
    return [
        "number",
        *spec.space,
        *spec.metrics,
        "objective",
        "feasible",
        "status",
        "state",
        "error",
    ]


def trial_rows(spec: TuneSpec, study: Any) -> list[dict[str, Any]]:
    """One row per trial of ``study``, in trial-number order."""
    rows = []
    for trial in sorted(study.get_trials(deepcopy=False), key=lambda t: t.number):
        attrs = trial.user_attrs
        metrics = attrs.get("metrics") or {}
        row: dict[str, Any] = {"number": trial.number}
        row.update({key: trial.params.get(key) for key in spec.space})
        row.update({name: metrics.get(name) for name in spec.metrics})
        row["objective"] = trial.value if trial.state.name == "COMPLETE" else None
        row["feasible"] = bool(attrs.get("feasible", False))
        row["status"] = attrs.get("status", "running" if trial.state.name == "RUNNING" else "")
        row["state"] = trial.state.name
        row["error"] = attrs.get("error")
        rows.append(row)
    return rows


def best_row(rows: Sequence[Mapping[str, Any]]) -> dict[str, Any] | None:
    """The feasible completed trial with the lowest objective (the lowest number on a tie)."""
    candidates = [r for r in rows if r["state"] == "COMPLETE" and r["feasible"]]
    if not candidates:
        return None
    return dict(min(candidates, key=lambda r: (r["objective"], r["number"])))


def write_trials(out: Path, spec: TuneSpec, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Write ``out/trials.csv``."""
    path = out / TRIALS_FILE
    columns = trial_columns(spec)
    with path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in rows:
            writer.writerow(["" if row.get(c) is None else row.get(c) for c in columns])
    return path


def best_scenario(spec: TuneSpec, best: Mapping[str, Any], journal: Path) -> str:
    """The text of best.toml for the trial row ``best`` of ``journal`` (comment, scenario)."""
    params = {key: best[key] for key in spec.space}
    plan = trial_points(spec, params)[0]
    where = spec.scenario if spec.scenario in ("scenario1", "scenario2") else spec.scenario_path
    duration = "the scenario's" if spec.duration is None else f"{spec.duration:g} s"
    lines = [
        f"# Tuned by `hrsm tune {spec.source}`: trial {best['number']} of {journal},",
        f"# the best feasible one (objective {best['objective']:.6g}, minimised; the",
        f"# baseline's own metrics score {sum(spec.objective.values()):g}).",
        f"# Scenario {where}, sampler {spec.sampler} (seed {spec.seed}), seeds "
        f"{list(spec.seeds)} ({spec.aggregate}),",
        f"# tuned with duration {duration}; this file runs trial {best['number']} on seed "
        f"{plan.seed}" + ("." if plan.case is None else f", case {plan.case!r} (the first)."),
        "# Tuned values:",
        *(f"#   {key} = {value!r}" for key, value in params.items()),
        "",
    ]
    return "\n".join(lines) + plan.scenario_toml


def write_best(out: Path, spec: TuneSpec, best: Mapping[str, Any] | None) -> Path | None:
    """Write ``out/best.toml`` (nothing when no trial is feasible); return its path."""
    if best is None:
        return None
    path = out / BEST_FILE
    path.write_text(best_scenario(spec, best, out / "study.journal"), encoding="utf-8")
    return path
