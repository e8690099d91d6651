"""``DIR/summary.md``: counts, a table of the main metrics per point, one figure per swept key.

Each figure (``DIR/figures/<key>.png``) plots the main metrics against one swept key; when
another swept key is boolean (impedance on/off, say), its two groups get their own colour,
so a with/without comparison reads off one plot. Diverged points are drawn as crosses,
failed ones are left out (they have no metrics).
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["MAIN_METRICS", "main_metrics", "write_summary"]

#: Metrics shown in summary.md and its figures, when the scenario reports them.
MAIN_METRICS = (
    "peak_normal_force_N",
    "contact_transitions",
    "force_phases[0].mean_N",
    "max_penetration_m",
    "ee_position_rmse_m",
    "object_position_error_final_m",
    "grip_contact_fraction",
    "min_obstacle_distance_m",
    "base_attitude_max_deg",
)


def _number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def main_metrics(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """The :data:`MAIN_METRICS` with a number in at least one row."""
    return [key for key in MAIN_METRICS if any(_number(row.get(key)) for row in rows)]


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value).replace("|", "\\|").replace("\n", " ")


def _file_name(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", key).strip("_") + ".png"


def _plot_key(
    path: Path, key: str, rows: Sequence[Mapping[str, Any]], metrics: list[str], group: str | None
) -> None:
    from matplotlib.figure import Figure

    shown = [row for row in rows if row.get("status") in ("completed", "diverged")]
    values = [row.get(key) for row in shown]
    numeric = all(_number(v) for v in values)
    categories = [] if numeric else sorted({str(v) for v in values})
    columns = min(3, max(1, len(metrics)))
    lines = math.ceil(len(metrics) / columns) or 1
    figure = Figure(figsize=(4.2 * columns, 3.2 * lines), layout="constrained")
    axes = figure.subplots(lines, columns, squeeze=False).ravel()
    groups = [None] if group is None else [False, True]
    colours = {None: "C0", False: "C1", True: "C0"}
    for axis, metric in zip(axes, metrics, strict=False):
        for value in groups:
            for status, marker in (("completed", "o"), ("diverged", "x")):
                chosen = [
                    row
                    for row in shown
                    if row.get("status") == status
                    and (group is None or row.get(group) is value)
                    and _number(row.get(metric))
                ]
                if not chosen:
                    continue
                x = [row[key] if numeric else categories.index(str(row[key])) for row in chosen]
                label = status if group is None else f"{group} = {str(value).lower()}"
                if status == "diverged" and group is not None:
                    label += " (diverged)"
                axis.scatter(
                    x,
                    [row[metric] for row in chosen],
                    marker=marker,
                    color=colours[value],
                    label=label,
                    alpha=0.8,
                )
        if not numeric:
            axis.set_xticks(range(len(categories)), categories)
            axis.set_xlim(-0.5, len(categories) - 0.5)
        axis.set_xlabel(key)
        axis.set_ylabel(metric)
        axis.grid(alpha=0.3)
        if axis.get_legend_handles_labels()[0]:
            axis.legend(fontsize=7)
    for axis in axes[len(metrics) :]:
        axis.set_visible(False)
    figure.suptitle(f"main metrics against {key}")
    figure.savefig(path, dpi=90)


def write_summary(
    out: Path,
    rows: Sequence[Mapping[str, Any]],
    swept_keys: Sequence[str],
    title: str,
    executor: str,
) -> Path:
    """Write ``out/summary.md`` and ``out/figures/<key>.png``; return the summary's path."""
    metrics = main_metrics(rows)
    counts = Counter(row.get("status") for row in rows)
    lines = [
        f"# Sweep: {title}",
        "",
        f"{len(rows)} points: {counts['completed']} completed, {counts['diverged']} diverged, "
        f"{counts['failed']} failed (executor: {executor}). Every column is in results.csv.",
        "",
    ]
    booleans = [
        key for key in swept_keys if rows and all(isinstance(r.get(key), bool) for r in rows)
    ]
    figures = out / "figures"
    if metrics and swept_keys:
        figures.mkdir(exist_ok=True)
        lines += ["## Main metrics against each swept key", ""]
        for key in swept_keys:
            group = next((b for b in booleans if b != key), None)
            name = _file_name(key)
            _plot_key(figures / name, key, rows, metrics, group)
            lines += [f"![{key}](figures/{name})", ""]
    header = ["point", *swept_keys, "seed", "status", *metrics, "wall_time_s"]
    lines += ["## Points", "", "| " + " | ".join(header) + " |"]
    lines.append("|" + " --- |" * len(header))
    for row in rows:
        lines.append("| " + " | ".join(_text(row.get(column)) for column in header) + " |")
    failures = [row for row in rows if row.get("status") != "completed" and row.get("failure")]
    if failures:
        lines += ["", "## Diverged and failed points", ""]
        lines += [
            f"- {row['point']} ({row['status']}): {_text(row['failure'])}" for row in failures
        ]
    path = out / "summary.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
