"""The impedance study's report: ``study.md``, ``cells.csv``, ``verdicts.csv``, ``figures/``.

Verdicts: the scenario file's ``[[claims]]`` (the paper's, :mod:`hrsm.analysis.claims`)
are evaluated on each condition's cell means, with arm (c) or (d) as ``impedance`` and arm
(b) as ``no_impedance`` (the paper's comparison: hybrid control with and without the
impedance); a two-arm claim is also checked seed by seed (run k of one arm against run k of
the other: the same noise) and the report gives on how many seeds it holds. Claims on arms
the study does not run (``qp``) are left out.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NamedTuple

from hrsm.analysis.claims import ClaimResult, evaluate_claims
from hrsm.scenarios.builder import build_claims
from hrsm.scenarios.loader import load_scenario, packaged_scenario_path
from hrsm.study.conditions import GROUPS
from hrsm.study.plan import (
    ARM_LABELS,
    CHALLENGER_ARMS,
    STUDY_METRICS,
    ImpedanceStudy,
    StudyCell,
    Tuning,
)

__all__ = ["Verdict", "verdicts", "write_report"]


class Verdict(NamedTuple):
    """One claim in one condition for one impedance arm.

    Attributes:
        claim: The claim's label.
        figure: The paper's figure, or None.
        condition: The condition's name.
        arm: One of :data:`~hrsm.study.plan.CHALLENGER_ARMS` (in the place of the claims'
            ``"impedance"`` run), against arm (b).
        met: On the cell means: True, False or None (not assessed).
        evidence: The measured evidence.
        seeds_met: Seeds on which it holds (paired runs), or None.
        seeds: Seeds judged, or None.
    """

    claim: str
    figure: str | None
    condition: str
    arm: str
    met: bool | None
    evidence: str
    seeds_met: int | None
    seeds: int | None


def verdicts(study: ImpedanceStudy, cells: Sequence[StudyCell]) -> list[Verdict]:
    """Every claim × condition × impedance arm the study ran (module docstring)."""
    claims = build_claims(load_scenario(packaged_scenario_path(study.scenario)))
    by = {(c.arm, c.condition.name): c for c in cells}
    rows: list[Verdict] = []
    for condition in study.chosen_conditions():
        baseline = by.get(("hybrid", condition.name))
        if baseline is None or not baseline.runs:
            continue
        for arm in CHALLENGER_ARMS:
            cell = by.get((arm, condition.name))
            if cell is None or not cell.runs:
                continue
            means = evaluate_claims(
                claims, {"impedance": cell.metrics, "no_impedance": baseline.metrics}
            )
            pairs = list(zip(cell.runs, baseline.runs, strict=False))
            per_seed: list[list[ClaimResult]] = [
                evaluate_claims(claims, {"impedance": a, "no_impedance": b}) for a, b in pairs
            ]
            for index, result in enumerate(means):
                seen = [results[index].met for results in per_seed if index < len(results)]
                counted = [m for m in seen if m is not None]
                rows.append(
                    Verdict(
                        result.claim,
                        result.figure,
                        condition.name,
                        arm,
                        result.met,
                        result.evidence,
                        sum(bool(m) for m in counted) if counted else None,
                        len(counted) if counted else None,
                    )
                )
    return rows


def _mark(met: bool | None) -> str:
    return {True: "met", False: "**not met**", None: "n/a"}[met]


def _verdict_text(row: Verdict | None) -> str:
    if row is None:
        return "–"
    if row.met is None:
        return "n/a (the runs do not reach it)"
    seeds = "" if row.seeds is None else f" ({row.seeds_met}/{row.seeds} seeds)"
    return f"{_mark(row.met)}: {row.evidence}{seeds}"


def _format(value: tuple[float, float, float, int], scale: float) -> str:
    mean, low, high, n = value
    if n == 0:
        return "–"
    if n == 1 or not math.isfinite(low):
        return f"{scale * mean:.3g}"
    return f"{scale * mean:.3g} [{scale * low:.3g}, {scale * high:.3g}]"


def _verdict_table(study: ImpedanceStudy, rows: Sequence[Verdict]) -> list[str]:
    conditions = study.chosen_conditions()
    held_out = [c.name for c in conditions if not c.training]
    training = [c.name for c in conditions if c.training and c.name != "nominal"]
    index = {(r.claim, r.condition, r.arm): r for r in rows}
    claims = list(dict.fromkeys(r.claim for r in rows))
    figures = {r.claim: r.figure for r in rows}
    arms = [arm for arm in CHALLENGER_ARMS if any(r.arm == arm for r in rows)]
    lines = [
        "| claim | paper | arm (vs b) | nominal | training conditions | held-out conditions |",
        "| --- | --- | --- | --- | --- | --- |",
    ]

    def count(claim: str, names: Sequence[str], arm: str) -> str:
        found = [index.get((claim, name, arm)) for name in names]
        judged = [r for r in found if r is not None and r.met is not None]
        if not judged:
            return "–"
        met = [r.condition for r in judged if r.met]
        return f"met in {len(met)} of {len(judged)}" + (f" ({', '.join(met)})" if met else "")

    for claim in claims:
        for arm in arms:
            lines.append(
                f"| {claim} | {figures[claim] or 'this project'} | {ARM_LABELS[arm]} | "
                f"{_verdict_text(index.get((claim, 'nominal', arm)))} | "
                f"{count(claim, training, arm)} | {count(claim, held_out, arm)} |"
            )
    return lines


def _cell_tables(study: ImpedanceStudy, cells: Sequence[StudyCell]) -> list[str]:
    metrics = STUDY_METRICS[study.scenario]
    lines: list[str] = []
    for condition in study.chosen_conditions():
        chosen = [c for c in cells if c.condition.name == condition.name]
        flag = " (training)" if condition.training else ""
        lines += [
            f"### {condition.name}: {condition.label}{flag}",
            "",
            "| arm | runs | " + " | ".join(label for _, label, _ in metrics) + " |",
            "| --- | --- | " + " | ".join("---:" for _ in metrics) + " |",
        ]
        for cell in chosen:
            done = sum(s == "completed" for s in cell.statuses)
            values = [_format(cell.values[path], scale) for path, _, scale in metrics]
            runs = f"{done}/{len(cell.statuses)}"
            lines.append(f"| {ARM_LABELS[cell.arm]} | {runs} | " + " | ".join(values) + " |")
        lines.append("")
    return lines


def _tuning_lines(tuning: Tuning | None) -> list[str]:
    if tuning is None:
        return ["The tuned arm was not run."]
    from hrsm.tune import pareto_front

    result = tuning.result
    spec = result.spec
    rows = [r for r in result.rows if r.get("objective") is not None]
    feasible = [r for r in rows if r.get("feasible")]
    gains = ", ".join(f"`{k}` = {v:.4g}" for k, v in tuning.params.items())
    lines = [
        f"`hrsm tune {tuning.spec}`: {len(result.rows)} trials (TPE), each on the training "
        f"conditions {[name for name, _ in spec.cases]} × seeds {list(spec.seeds)}; objective "
        f"{dict(spec.objective)} normalised by arm (b) on the same runs (arm b scores "
        f"{sum(spec.objective.values()):g}); {len(feasible)} feasible.",
        "",
        f"Tuned gains ({'best feasible trial' if tuning.feasible else 'none feasible: paper'}"
        f"): {gains}.",
        "",
    ]
    names = list(spec.objective)
    front = pareto_front(feasible, dict(spec.objective)) if feasible else []
    keys = list(spec.space)
    lines += [
        "Every scored trial (★: on the Pareto front of the feasible trials over the "
        "objective's metrics):",
        "",
        "| trial | "
        + " | ".join(k.rsplit(".", 1)[-1] for k in keys)
        + " | "
        + " | ".join(names)
        + " | objective | feasible |",
        "| ---: | "
        + " | ".join("---:" for _ in keys)
        + " | "
        + " | ".join("---:" for _ in names)
        + " | ---: | --- |",
    ]
    front_ids = {r["number"] for r in front}
    for row in sorted(rows, key=lambda r: r["objective"]):
        star = " ★" if row["number"] in front_ids else ""
        lines.append(
            f"| {row['number']}{star} | "
            + " | ".join(f"{row[k]:.4g}" for k in keys)
            + " | "
            + " | ".join(f"{row[n]:.4g}" for n in names)
            + f" | {row['objective']:.4g} | {'yes' if row.get('feasible') else 'no'} |"
        )
    return lines


def _figures(out: Path, study: ImpedanceStudy, cells: Sequence[StudyCell]) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder = out / "figures"
    folder.mkdir(parents=True, exist_ok=True)
    conditions = study.chosen_conditions()
    nominal_value = {"normal": 0.0, "tangent": 0.0, "wrap": 7.0, "object_offset": 0.0}
    nominal_value["object_mass"] = 100.0
    shown = ("peak_normal_force_N", "peak_normal_force_any_link_N", "contact_transitions")
    labels = {path: (label, scale) for path, label, scale in STUDY_METRICS[study.scenario]}
    paths = []
    for group, axis_label in GROUPS.items():
        members = [c for c in conditions if c.group == group]
        if not members or group == "nominal":
            continue
        figure, axes = plt.subplots(1, len(shown), figsize=(4.2 * len(shown), 3.6))
        for ax, metric in zip(axes, shown, strict=True):
            label, scale = labels[metric]
            for arm in study.arms:
                points = []
                for condition in [conditions[0], *members]:
                    cell = next(
                        (c for c in cells if c.arm == arm and c.condition == condition), None
                    )
                    if cell is None or cell.values[metric][3] == 0:
                        continue
                    x = nominal_value[group] if condition.group == "nominal" else condition.value
                    mean, low, high, _ = cell.values[metric]
                    spread = (0.0, 0.0) if not math.isfinite(low) else (mean - low, high - mean)
                    points.append((x, scale * mean, scale * spread[0], scale * spread[1]))
                points.sort()
                if points:
                    xs, ys, below, above = zip(*points, strict=True)
                    ax.errorbar(
                        xs, ys, yerr=[below, above], marker="o", capsize=3, label=ARM_LABELS[arm]
                    )
            ax.set_xlabel(axis_label, fontsize=8)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        axes[0].legend(fontsize=7)
        figure.suptitle(f"{study.scenario}: mean and 95 % interval over the seeds", fontsize=9)
        figure.tight_layout()
        path = folder / f"{study.scenario}_{group}.png"
        figure.savefig(path, dpi=110)
        plt.close(figure)
        paths.append(path)
    return paths


def _write_csv(path: Path, header: Sequence[str], rows: Sequence[Sequence[Any]]) -> None:
    with path.open("w", newline="", encoding="utf-8") as stream:
        writer = csv.writer(stream)
        writer.writerow(header)
        writer.writerows(rows)


def write_report(
    out: Path, study: ImpedanceStudy, cells: Sequence[StudyCell], tuning: Tuning | None
) -> Path:
    """Write study.md, cells.csv, verdicts.csv and figures/ into ``out``; return study.md."""
    rows = verdicts(study, cells)
    figures = _figures(out, study, cells)
    metrics = STUDY_METRICS[study.scenario]
    _write_csv(
        out / "cells.csv",
        [
            "arm",
            "condition",
            "runs_completed",
            "runs",
            *(f"{p}_{part}" for p, _, _ in metrics for part in ("mean", "low", "high", "n")),
        ],
        [
            [
                c.arm,
                c.condition.name,
                sum(s == "completed" for s in c.statuses),
                len(c.statuses),
                *(f"{x:.6g}" for p, _, _ in metrics for x in c.values[p]),
            ]
            for c in cells
        ],
    )
    _write_csv(
        out / "verdicts.csv",
        ["claim", "figure", "condition", "arm", "met", "evidence", "seeds_met", "seeds"],
        [list(r) for r in rows],
    )
    conditions = study.chosen_conditions()
    lines = [
        f"# Impedance study ({study.scenario})",
        "",
        f"Arms: {', '.join(ARM_LABELS[a] for a in study.arms)}. Conditions: "
        f"{', '.join(c.name for c in conditions)} (training: "
        f"{', '.join(c.name for c in conditions if c.training)}). Seeds {list(study.seeds)} "
        f"per cell, plus {list(study.headline_seeds)} on the nominal condition (arm (a) reads no "
        f"sensor and runs the first two only); {study.duration:g} s simulated per run. Each "
        "cell: mean [95 % interval of the mean, Student's t] over the completed runs.",
        "",
        "## The paper's claims",
        "",
        *_verdict_table(study, rows),
        "",
        "## Tuning (arm d)",
        "",
        *_tuning_lines(tuning),
        "",
        "## Every cell",
        "",
        *_cell_tables(study, cells),
        "## Figures",
        "",
        *(f"![{p.stem}](figures/{p.name})" for p in figures),
        "",
    ]
    path = out / "study.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
