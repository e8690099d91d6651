"""``results.csv`` (and ``results.parquet``): one row per point.

Columns, in order: ``point``; one per swept key, named exactly as the key (e.g.
``controller.segments[0].impedance.damping``); ``seed``, ``status`` (completed / diverged /
failed), ``worker`` (the Dask worker's name, or ``serial``), ``wall_time_s``; then every
scalar of metrics.json, nested values flattened with the scenario-key syntax
(``force_phases[0].mean_N``, ``qp_events[3].level``).

Two names of metrics.json meet a sweep column: ``status`` (the same value) and
``wall_time_s``, where the column holds the point's whole wall time on the worker (build,
simulation, metrics, artifacts); the simulation loop's own time is in metrics.json and
``realtime_factor``. A failed point's error is in the ``failure`` column, where a diverged
point's cause is.
"""

from __future__ import annotations

import csv
import importlib.util
import json
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = [
    "FIXED_COLUMNS",
    "TIMING_COLUMNS",
    "flatten",
    "make_row",
    "result_columns",
    "write_results",
]

#: Columns after ``point`` and the swept keys.
FIXED_COLUMNS = ("seed", "status", "worker", "wall_time_s")
#: Columns that measure time, not the run: they differ between identical runs.
TIMING_COLUMNS = ("wall_time_s", "realtime_factor")


def flatten(value: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts and lists -> ``{"a.b[0].c": scalar}``; an empty list keeps its key."""
    if isinstance(value, Mapping):
        items: dict[str, Any] = {}
        for key, item in value.items():
            items.update(flatten(item, f"{prefix}.{key}" if prefix else str(key)))
        return items
    if isinstance(value, list | tuple):
        if not value:
            return {prefix: None}
        items = {}
        for index, item in enumerate(value):
            items.update(flatten(item, f"{prefix}[{index}]"))
        return items
    return {prefix: value}


def make_row(
    point: str,
    overrides: Mapping[str, Any],
    swept_keys: Sequence[str],
    seed: int,
    *,
    status: str,
    worker: str,
    wall_time_s: float | None,
    metrics: Mapping[str, Any] | None,
    error: str | None = None,
) -> dict[str, Any]:
    """One row of results.csv (see the module docstring for the columns)."""
    row: dict[str, Any] = {"point": point}
    row.update({key: overrides.get(key) for key in swept_keys})
    row.update({"seed": seed, "status": status, "worker": worker, "wall_time_s": wall_time_s})
    for key, value in flatten(dict(metrics or {})).items():
        if key not in row:
            row[key] = value
    if metrics is None:
        row["failure"] = error
    return row


def result_columns(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Every column, in first-seen order."""
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    return list(columns)


def _cell(value: Any) -> Any:
    if value is None:
        return ""
    if isinstance(value, list | dict):
        return json.dumps(value)
    return value


def write_results(out: Path, rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """Write ``results.csv`` and, when pyarrow is installed, ``results.parquet``."""
    columns = result_columns(rows)
    path = out / "results.csv"
    with path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_cell(row.get(column)) for column in columns])
    written = [path]
    if importlib.util.find_spec("pyarrow") is not None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = {column: [_parquet_cell(row.get(column)) for row in rows] for column in columns}
        try:
            pq.write_table(pa.table(table), out / "results.parquet")
        except (pa.ArrowInvalid, pa.ArrowTypeError):  # mixed types in a column: as text
            text = {c: [None if v is None else str(v) for v in vs] for c, vs in table.items()}
            pq.write_table(pa.table(text), out / "results.parquet")
        written.append(out / "results.parquet")
    return written


def _parquet_cell(value: Any) -> Any:
    return json.dumps(value) if isinstance(value, list | dict) else value
