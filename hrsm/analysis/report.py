"""Markdown reports: ``report.md`` for one run, ``comparison.md`` for two runs side by side.

Numbers are printed with four significant digits; a metric that does not apply (None, NaN)
reads "n/a". Figures are embedded with paths relative to the Markdown file, so a run folder
can be moved or published as it is.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hrsm.analysis.claims import ClaimResult
from hrsm.analysis.figures import CAPTION_WITH, CAPTION_WITHOUT, figure_titles
from hrsm.analysis.metrics import MetricsSpec
from hrsm.sim.log import RUN_FILE

__all__ = ["COMPARISON_FILE", "REPORT_FILE", "format_value", "write_comparison", "write_report"]

REPORT_FILE = "report.md"
COMPARISON_FILE = "comparison.md"

_PHASE_COLUMNS = ("t0 [s]", "t1 [s]", "target_N", "mean_N", "rmse_N")
_PHASE_KEYS = ("t0", "t1", "target_N", "mean_N", "rmse_N")


def format_value(value: Any) -> str:
    """A metric as table text: None and NaN -> "n/a", floats to four significant digits."""
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "n/a"
        return f"{value:.4g}"
    if isinstance(value, str):
        return _cell(value)
    try:
        return format_value(value.item())  # numpy scalar
    except (AttributeError, ValueError):
        return _cell(json.dumps(value, default=str))


def _cell(text: str) -> str:
    return str(text).replace("|", "\\|").replace("\n", " ")


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def _bullets(items: Sequence[str]) -> list[str]:
    return [f"- {item}" for item in items] if items else ["- none"]


def _figures(base: Path, figures: Mapping[str, Path], caption: str | None = None) -> list[str]:
    titles = figure_titles()
    lines: list[str] = []
    for name, path in figures.items():
        title = titles.get(name, name)
        relative = Path(os.path.relpath(Path(path).resolve(), base.resolve())).as_posix()
        lines += [f"### {title}", ""]
        if caption:
            lines += [caption, ""]
        lines += [f"![{title}]({relative})", ""]
    return lines or ["No figure: the run has none of the figures' channels.", ""]


def _read_info(run_dir: Path) -> dict[str, Any]:
    path = run_dir / RUN_FILE
    if not path.exists():
        return {}
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _name_and_summary(info: Mapping[str, Any], fallback: str) -> tuple[str, str]:
    description = info.get("description")
    if isinstance(description, Mapping):
        name = description.get("name") or description.get("scenario") or fallback
        summary = description.get("description") or description.get("summary") or ""
        return str(name), str(summary)
    if isinstance(description, str) and description:
        return fallback, description
    return fallback, ""


def _links(links: Sequence[int]) -> str:
    ordered = sorted(int(n) for n in links)
    if not ordered:
        return "none"
    if ordered == list(range(ordered[0], ordered[-1] + 1)) and len(ordered) > 2:
        return f"{ordered[0]}–{ordered[-1]}"
    return ", ".join(str(n) for n in ordered)


def _interval(interval: Sequence[float] | None) -> str:
    return "n/a" if interval is None else f"[{interval[0]:g}, {interval[1]:g}] s"


def _spec_lines(spec: MetricsSpec) -> list[str]:
    phases = ", ".join(f"{p.target:g} N on [{p.t0:g}, {p.t1:g}) s" for p in spec.force_phases)
    rows = [
        ("impedance links (contact events counted)", _links(spec.impedance_links)),
        ("force link", str(spec.force_link)),
        ("F_d schedule", phases or "n/a"),
        ("tracking interval", _interval(spec.tracking_interval)),
        ("carrying interval", _interval(spec.carrying_interval)),
        ("grip from", "n/a" if spec.grip_start is None else f"{spec.grip_start:g} s"),
        ("obstacles (distance reported)", ", ".join(spec.obstacles) or "none"),
    ]
    return _table(("what the metrics refer to", "value"), [(a, _cell(b)) for a, b in rows])


def _phase_rows(phases: Any) -> list[list[str]]:
    if not phases:
        return []
    return [[format_value(phase.get(key)) for key in _PHASE_KEYS] for phase in phases]


def write_report(
    run_dir: Path,
    metrics: Mapping[str, Any],
    spec: MetricsSpec,
    figures: Mapping[str, Path],
    choices: Sequence[str],
    notes: Sequence[str],
) -> Path:
    """Write ``<run_dir>/report.md`` for one run.

    Args:
        run_dir: The run folder (its ``run.json`` gives status, duration, wall time, RTF and
            the scenario's name and description from ``info["description"]``).
        metrics: Output of :func:`hrsm.analysis.compute_metrics` (keys carry SI units).
        spec: What the metrics refer to.
        figures: Figure name -> PNG path (output of :func:`hrsm.analysis.figures.make_figures`).
        choices: Modelling choices (where the paper is silent), one sentence each.
        notes: Deviations from the paper and other notes, one sentence each.

    Returns:
        The path of ``report.md``.
    """
    run_dir = Path(run_dir)
    info = _read_info(run_dir)
    name, summary = _name_and_summary(info, run_dir.name)
    lines = [f"# Run report: {_cell(name)}", ""]
    if summary:
        lines += [summary, ""]
    run_rows = [
        ("status", info.get("status")),
        ("duration requested [s]", info.get("duration_s")),
        ("simulated time [s]", info.get("simulated_time_s")),
        ("wall time [s]", info.get("wall_time_s", metrics.get("wall_time_s"))),
        ("real-time factor [-]", info.get("realtime_factor", metrics.get("realtime_factor"))),
        ("controller", info.get("controller")),
        ("seed", info.get("seed")),
    ]
    if info.get("failure_cause") is not None:
        run_rows += [
            ("failure time [s]", info.get("failure_time_s")),
            ("failure cause", info.get("failure_cause")),
        ]
    lines += ["## Run", ""]
    lines += _table(("quantity", "value"), [(a, format_value(b)) for a, b in run_rows])
    lines += ["", "## Metrics", ""]
    lines += _spec_lines(spec)
    lines += [""]
    lines += _table(
        ("metric", "value"),
        [
            (key, format_value(value))
            for key, value in metrics.items()
            # force phases have their own table; a controller's events are in metrics.json
            if key != "force_phases" and not isinstance(value, list)
        ],
    )
    lines += ["", "### Force phases (force link, last 5 s of each phase)", ""]
    phase_rows = _phase_rows(metrics.get("force_phases"))
    lines += _table(_PHASE_COLUMNS, phase_rows) if phase_rows else ["n/a"]
    lines += ["", "## Figures", ""]
    lines += _figures(run_dir, figures)
    lines += ["## Modelling choices", ""]
    lines += _bullets(choices)
    lines += ["", "## Deviations and notes", ""]
    lines += _bullets(notes)
    path = run_dir / REPORT_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _ratio(a: Any, b: Any) -> str:
    """The quotient b / a when both are numbers and a > 0, else "n/a"."""
    numbers = all(
        isinstance(x, int | float) and not isinstance(x, bool) and math.isfinite(x) for x in (a, b)
    )
    if not numbers or a <= 0 or b < 0:
        return "n/a"
    return f"{b / a:.3g}"


def _met(value: bool | None) -> str:
    return "n.a." if value is None else ("yes" if value else "no")


def _claim_row(result: ClaimResult) -> tuple[str, str, str, str]:
    figure = "—" if result.figure is None else _cell(result.figure)
    return (_cell(result.claim), _met(result.met), _cell(result.evidence), figure)


def write_comparison(
    out_dir: Path,
    metrics_a: Mapping[str, Any],
    metrics_b: Mapping[str, Any],
    figures: Mapping[str, Path],
    title: str,
    claims: Sequence[ClaimResult | tuple[str, bool | None, str]],
    captions: tuple[str, str] = (CAPTION_WITHOUT, CAPTION_WITH),
) -> Path:
    """Write ``<out_dir>/comparison.md``: run (a) against run (b), e.g. without/with impedance.

    Args:
        out_dir: Where ``comparison.md`` goes (figure paths are made relative to it).
        metrics_a: :func:`hrsm.analysis.compute_metrics` of run (a) (e.g. without impedance).
        metrics_b: The same for run (b) (e.g. with impedance).
        figures: Figure name -> side-by-side PNG (output of ``make_comparison_figures``).
        title: Heading of the document.
        claims: The checked claims (:func:`hrsm.analysis.claims.evaluate_claims`), or
            (claim, met: True / False / None = not assessed, measured evidence) tuples.
        captions: Column captions of runs (a) and (b) (default without / with impedance;
            ``hrsm compare --controllers`` puts the paper controller against the QP).

    Returns:
        The path of ``comparison.md``.
    """
    out_dir = Path(out_dir)
    keys = list(metrics_a) + [k for k in metrics_b if k not in metrics_a]
    rows = [
        (
            key,
            format_value(metrics_a.get(key)),
            format_value(metrics_b.get(key)),
            _ratio(metrics_a.get(key), metrics_b.get(key)),
        )
        for key in keys
        # force phases have their own table; a controller's events are in metrics.json
        if key != "force_phases" and not isinstance(metrics_a.get(key, metrics_b.get(key)), list)
    ]
    lines = [f"# {_cell(title)}", ""]
    lines += ["## Metrics", ""]
    lines += _table(("metric", captions[0], captions[1], "ratio (b)/(a)"), rows)
    phases_a = metrics_a.get("force_phases") or []
    phases_b = metrics_b.get("force_phases") or []
    lines += ["", "### Force phases (force link, last 5 s of each phase)", ""]
    if phases_a or phases_b:
        phase_rows = []
        for index in range(max(len(phases_a), len(phases_b))):
            a = phases_a[index] if index < len(phases_a) else {}
            b = phases_b[index] if index < len(phases_b) else {}
            span = a or b
            phase_rows.append(
                [
                    f"[{format_value(span.get('t0'))}, {format_value(span.get('t1'))})",
                    format_value(span.get("target_N")),
                    format_value(a.get("mean_N")),
                    format_value(b.get("mean_N")),
                    format_value(a.get("rmse_N")),
                    format_value(b.get("rmse_N")),
                ]
            )
        lines += _table(
            ("phase [s]", "target_N", "mean_N (a)", "mean_N (b)", "rmse_N (a)", "rmse_N (b)"),
            phase_rows,
        )
    else:
        lines += ["n/a"]
    lines += ["", "## Figures", ""]
    lines += _figures(out_dir, figures, f"Left: {captions[0]}; right: {captions[1]}.")
    lines += ["## Paper's claims", ""]
    claim_rows = [_claim_row(ClaimResult(*claim)) for claim in claims]
    header = ("claim", "met", "measured evidence", "paper")
    lines += _table(header, claim_rows) if claim_rows else ["none"]
    path = out_dir / COMPARISON_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path
