"""The impedance study of issue 19: three arms × target offsets × seeds on scenario 1.

Arms (scenario overrides of the paper controller):

* ``position_only`` (a): ``controller.force_control = false``, the segments' PD through
  P = I: no force law, no impedance.
* ``hybrid`` (b): ``controller.impedance = false``, eq. (33) throughout (``--no-impedance``).
* ``impedance`` (c): ``controller.impedance = true``, eq. (34) from the first contact.

Every arm runs with the bounded approach of ``force.approach_speed`` (:data:`APPROACH`):
without it the force link never finds a truss moved away from the plan (0 N for the whole
run at +2 cm), so (b) and (c) would compare nothing there; arm (a) has no force law, so it
ignores it.

Target error: the truss centre moved by ``offset`` [m] along :data:`TRUSS_NORMAL`, the unit
vector from the truss centre to link 14's planned midpoint at the end of the wrap (joints
7-14 at 37.22°, joint 6 at 0°, the tail lifted; computed with
``Robot.link_transforms_world``): a positive offset moves the truss away from link 14 (a
gap the plan does not close), a negative one into it (the plan pushes into it). At −3 cm
the truss overlaps link 6's initial pose by 5.8 mm, so the run starts with a contact impulse
(about 1200 N at t = 0, measured); the peak metrics of that cell include it.

Each arm is one sweep (``<out>/<arm>/``, resumable, on any of the sweep's executors) over
``obstacles[0].center`` and the seeds; ``<out>/study.md`` is the table of every cell's mean
and 95 % interval (Student's t over the seeds) of :data:`STUDY_METRICS`, and
``<out>/cells.csv`` the same numbers.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from hrsm.errors import InvalidParameterError
from hrsm.scenarios.loader import packaged_scenario_path
from hrsm.sweep import apply_overrides, run_sweep

__all__ = [
    "APPROACH",
    "ARMS",
    "STUDY_METRICS",
    "TRUSS_NORMAL",
    "ImpedanceStudy",
    "StudyCell",
    "interval95",
    "run_impedance_study",
    "summarise",
]

#: The arms and their scenario overrides (module docstring).
ARMS: dict[str, dict[str, Any]] = {
    "position_only": {"controller.force_control": False},
    "hybrid": {"controller.impedance": False},
    "impedance": {"controller.impedance": True},
}

#: The bounded approach every arm runs with: 2 cm/s from 8 s (the end of the planned wrap),
#: so a plan that runs into the truss makes contact as before and one that stops short is
#: completed at 2 cm/s.
APPROACH: dict[str, Any] = {
    "controller.segments[0].force.approach_speed": 0.02,
    "controller.segments[0].force.approach_start": 8.0,
}

#: Truss centre → link 14's planned midpoint, unit, world (module docstring).
TRUSS_NORMAL = (0.47323038, -0.88093871, 0.0)

#: (column of results.csv, label, scale to the table's unit).
STUDY_METRICS: tuple[tuple[str, str, float], ...] = (
    ("contact_transitions", "transitions (links 6-15)", 1.0),
    ("peak_normal_force_N", "peak link-14 force [N]", 1.0),
    ("force_phases[0].mean_N", "link-14 mean force, last 5 s [N]", 1.0),
    ("force_phases[0].rmse_N", "link-14 RMSE to F_d [N]", 1.0),
    ("max_penetration_m", "max penetration [mm]", 1000.0),
)


@dataclass(frozen=True)
class ImpedanceStudy:
    """What the study runs.

    Attributes:
        offsets: Truss-centre offsets along :data:`TRUSS_NORMAL` [m].
        seeds: Sensor-noise seeds, every cell runs once per seed.
        duration: Simulated time per run [s]; the contact happens within about 10 s.
        arms: Names of :data:`ARMS` to run.
    """

    offsets: tuple[float, ...] = (-0.03, -0.02, 0.0, 0.02, 0.03)
    seeds: tuple[int, ...] = (1, 2, 3, 4, 5)
    duration: float = 14.0
    arms: tuple[str, ...] = tuple(ARMS)

    def __post_init__(self) -> None:
        unknown = [arm for arm in self.arms if arm not in ARMS]
        if unknown or not self.arms:
            raise InvalidParameterError("study.arms", list(self.arms), f"names of {list(ARMS)}")
        if not self.offsets or not all(math.isfinite(float(o)) for o in self.offsets):
            raise InvalidParameterError("study.offsets", list(self.offsets), "finite [m]")
        if len(self.seeds) < 2:
            raise InvalidParameterError("study.seeds", list(self.seeds), "two seeds or more")
        if not self.duration > 0.0:
            raise InvalidParameterError("study.duration", self.duration, "a time > 0 [s]")

    @classmethod
    def quick(cls) -> ImpedanceStudy:
        """Small enough for CI: two offsets, two seeds, 0.5 s (no contact yet: a smoke run)."""
        return cls(offsets=(0.0, 0.02), seeds=(1, 2), duration=0.5)

    def center(self, offset: float) -> list[float]:
        """The truss centre [m] moved by ``offset`` along :data:`TRUSS_NORMAL`."""
        nominal = np.array(_scenario_data()["obstacles"][0]["center"], dtype=float)
        return (nominal - float(offset) * np.asarray(TRUSS_NORMAL)).tolist()


@dataclass(frozen=True)
class StudyCell:
    """One arm at one offset over the seeds: per metric (mean, low, high, n)."""

    arm: str
    offset: float
    values: dict[str, tuple[float, float, float, int]] = field(default_factory=dict)
    statuses: tuple[str, ...] = ()


def _scenario_data() -> dict[str, Any]:
    return tomllib.loads(packaged_scenario_path("scenario1").read_text(encoding="utf-8"))


def interval95(values: Sequence[float]) -> tuple[float, float, float, int]:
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


def summarise(
    rows_by_arm: Mapping[str, Sequence[Mapping[str, Any]]], study: ImpedanceStudy
) -> list[StudyCell]:
    """The cells (arm × offset) of the sweeps' rows, in the study's order."""
    cells = []
    for arm in study.arms:
        rows = rows_by_arm[arm]
        for offset in study.offsets:
            center = study.center(offset)
            chosen = [
                row
                for row in rows
                if np.allclose(np.asarray(row["obstacles[0].center"], dtype=float), center)
            ]
            values = {}
            for key, _, scale in STUDY_METRICS:
                samples = [
                    scale * float(row[key])
                    for row in chosen
                    if row.get(key) is not None and row.get("status") == "completed"
                ]
                values[key] = interval95(samples)
            statuses = tuple(str(row.get("status")) for row in chosen)
            cells.append(StudyCell(arm, float(offset), values, statuses))
    return cells


def _format(value: tuple[float, float, float, int]) -> str:
    mean, low, high, n = value
    if n == 0:
        return "–"
    if n == 1 or not math.isfinite(low):
        return f"{mean:.3g}"
    return f"{mean:.3g} [{low:.3g}, {high:.3g}]"


def write_table(out: Path, cells: Sequence[StudyCell], study: ImpedanceStudy) -> Path:
    """``study.md`` and ``cells.csv`` in ``out``; returns the markdown's path."""
    lines = [
        "# Impedance study (scenario 1)",
        "",
        f"{len(study.seeds)} seeds ({', '.join(map(str, study.seeds))}) per cell, "
        f"{study.duration:g} s simulated per run; truss centre moved along link 14's planned "
        f"contact normal {list(TRUSS_NORMAL)} (+: away from link 14). Each cell: mean "
        "[95 % interval of the mean, Student's t] over the completed runs.",
        "",
        "| arm | offset [cm] | runs | " + " | ".join(label for _, label, _ in STUDY_METRICS) + " |",
        "| --- | ---: | --- | " + " | ".join("---:" for _ in STUDY_METRICS) + " |",
    ]
    csv = [
        "arm,offset_m,runs_completed,runs,"
        + ",".join(
            f"{key}_{part}" for key, _, _ in STUDY_METRICS for part in ("mean", "low", "high")
        )
    ]
    for cell in cells:
        done = sum(status == "completed" for status in cell.statuses)
        runs = f"{done}/{len(cell.statuses)}"
        values = [_format(cell.values[key]) for key, _, _ in STUDY_METRICS]
        lines.append(
            f"| {cell.arm} | {100 * cell.offset:+.1f} | {runs} | " + " | ".join(values) + " |"
        )
        numbers = [f"{x:.6g}" for key, _, _ in STUDY_METRICS for x in cell.values[key][:3]]
        csv.append(f"{cell.arm},{cell.offset},{done},{len(cell.statuses)}," + ",".join(numbers))
    out.mkdir(parents=True, exist_ok=True)
    (out / "cells.csv").write_text("\n".join(csv) + "\n", encoding="utf-8")
    path = out / "study.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def run_impedance_study(
    out: str | os.PathLike[str],
    study: ImpedanceStudy | None = None,
    *,
    executor: Any = None,
    progress: bool = True,
) -> tuple[list[StudyCell], Path]:
    """Run every arm's sweep into ``out/<arm>/`` (resuming) and write the table.

    Args:
        out: The study folder.
        study: What to run (default: the full study).
        executor: As :func:`hrsm.sweep.run_sweep`'s ``executor``.
        progress: Progress bars.

    Returns:
        The cells and the path of ``study.md``.
    """
    study = ImpedanceStudy() if study is None else study
    out = Path(out)
    scenarios = out / "scenarios"
    scenarios.mkdir(parents=True, exist_ok=True)
    base = _scenario_data()
    rows_by_arm = {}
    for arm in study.arms:
        data = apply_overrides(base, {**APPROACH, **ARMS[arm]}, "scenario1")
        data["name"] = f"scenario1_{arm}"
        path = scenarios / f"{arm}.toml"
        text = tomli_w.dumps(data)
        if not path.exists() or path.read_text(encoding="utf-8") != text:
            path.write_text(text, encoding="utf-8")
        spec = {
            "scenario": str(path.resolve()),
            "duration": study.duration,
            "seeds": list(study.seeds),
            "grid": {"obstacles[0].center": [study.center(o) for o in study.offsets]},
        }
        result = run_sweep(spec, out / arm, executor=executor, progress=progress)
        rows_by_arm[arm] = result.rows
    cells = summarise(rows_by_arm, study)
    return cells, write_table(out, cells, study)
