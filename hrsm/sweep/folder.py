"""The campaign folder: ``sweep.toml``, ``points.jsonl``, ``points/<id>/``; resume.

Layout::

    DIR/sweep.toml            the spec, as given
    DIR/points.jsonl          one line per point: id, overrides, seed, scenario_sha256
    DIR/points/<id>/          scenario.toml, point.json, run.json, metrics.json (last),
                              log.npz (--artifacts log), figures/ report.md replay.html (full)
    DIR/results.csv           one row per point (see hrsm.sweep.aggregate)
    DIR/summary.md            metrics table and one figure per swept key (figures/)

A point is done when ``points/<id>/metrics.json`` exists: it is written last, atomically,
so a campaign interrupted at any moment resumes by running exactly the points without it.
A failed point leaves ``points/<id>/point.json`` (with the error) and no metrics.json, so a
resumed campaign tries it again; a diverged point has metrics.json and is not rerun.
"""

from __future__ import annotations

import json
import shutil
import tomllib
from pathlib import Path
from typing import Any

from hrsm.sim.log import atomic_write
from hrsm.sweep.errors import SweepFolderError
from hrsm.sweep.point import PointOutcome
from hrsm.sweep.spec import SweepPlan

__all__ = [
    "METRICS_FILE",
    "POINTS_FILE",
    "POINT_FILE",
    "SPEC_FILE",
    "folder_size",
    "is_done",
    "point_folder",
    "prepare_folder",
    "read_point",
    "write_point",
]

SPEC_FILE = "sweep.toml"
POINTS_FILE = "points.jsonl"
METRICS_FILE = "metrics.json"
POINT_FILE = "point.json"


def _write_bytes(path: Path, data: bytes) -> None:
    atomic_write(path, lambda stream: stream.write(data), path.suffix or ".tmp")


def _points_text(plan: SweepPlan) -> str:
    return "".join(json.dumps(point.record(), sort_keys=True) + "\n" for point in plan.points)


def prepare_folder(out: Path, plan: SweepPlan, spec_text: str) -> None:
    """Create the folder, or check that it holds this very campaign (resume).

    Raises:
        SweepFolderError: the folder holds a different spec or points, or other files.
    """
    points_text = _points_text(plan)
    spec_file, points_file = out / SPEC_FILE, out / POINTS_FILE
    if out.exists() and any(out.iterdir()):
        if not spec_file.is_file() or not points_file.is_file():
            raise SweepFolderError(
                str(out), f"exists and is not a sweep folder (no {SPEC_FILE}); choose another --out"
            )
        try:
            old = tomllib.loads(spec_file.read_text(encoding="utf-8"))
        except (OSError, tomllib.TOMLDecodeError) as error:
            raise SweepFolderError(str(out), f"{SPEC_FILE} cannot be read: {error}") from None
        if old != dict(plan.spec.data):
            changed = sorted(
                key
                for key in set(old) | set(plan.spec.data)
                if old.get(key) != plan.spec.data.get(key)
            )
            raise SweepFolderError(
                str(out),
                f"holds a different spec (changed: {', '.join(changed)}); resume only reruns "
                "the same spec: choose another --out, or delete the folder",
            )
        if points_file.read_text(encoding="utf-8") != points_text:
            raise SweepFolderError(
                str(out),
                f"{POINTS_FILE} differs from this spec's points (the scenario file changed?); "
                "choose another --out, or delete the folder",
            )
        return
    (out / "points").mkdir(parents=True, exist_ok=True)
    _write_bytes(spec_file, spec_text.encode("utf-8"))
    _write_bytes(points_file, points_text.encode("utf-8"))


def point_folder(out: Path, point: str) -> Path:
    """``DIR/points/<id>``."""
    return out / "points" / point


def is_done(out: Path, point: str) -> bool:
    """Whether the point has its metrics.json (completed or diverged)."""
    return (point_folder(out, point) / METRICS_FILE).is_file()


def write_point(
    out: Path, outcome: PointOutcome, record: dict[str, Any], scenario_toml: str
) -> None:
    """Write ``points/<id>/``: scenario.toml, point.json, the files, metrics.json last.

    Args:
        out: The campaign folder.
        outcome: What the worker returned.
        record: The point's line of points.jsonl (id, overrides, seed).
        scenario_toml: The point's scenario file.
    """
    folder = point_folder(out, outcome.point)
    if folder.exists():
        shutil.rmtree(folder)  # a failed or interrupted earlier attempt
    folder.mkdir(parents=True)
    _write_bytes(folder / "scenario.toml", scenario_toml.encode("utf-8"))
    info = {
        "point": outcome.point,
        **({"case": record["case"]} if "case" in record else {}),
        "overrides": record["overrides"],
        "seed": record["seed"],
        "status": outcome.status,
        "worker": outcome.worker,
        "wall_time_s": outcome.wall_time_s,
        "attempts": outcome.attempts,
        "error": outcome.error,
    }
    _write_bytes(folder / POINT_FILE, json.dumps(info, indent=2).encode("utf-8"))
    for name, data in outcome.files.items():
        if name == METRICS_FILE:
            continue
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        _write_bytes(path, data)
    if METRICS_FILE in outcome.files:
        _write_bytes(folder / METRICS_FILE, outcome.files[METRICS_FILE])


def read_point(out: Path, point: str) -> tuple[dict[str, Any] | None, dict[str, Any] | None]:
    """(point.json, metrics.json) of a point, each None when absent."""
    folder = point_folder(out, point)
    info = metrics = None
    if (folder / POINT_FILE).is_file():
        info = json.loads((folder / POINT_FILE).read_text(encoding="utf-8"))
    if (folder / METRICS_FILE).is_file():
        metrics = json.loads((folder / METRICS_FILE).read_text(encoding="utf-8"))
    return info, metrics


def folder_size(path: Path) -> int:
    """Bytes of every file below ``path``."""
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file()) if path.exists() else 0
