"""``DIR/summary.md``: the best trial, the optimisation history, importances, Pareto front.

Figures (matplotlib's object API, no display needed) go to ``DIR/figures/``:

* ``history.png``: every scored trial's objective against its number (feasible as dots,
  infeasible as crosses), the best feasible objective so far as a step line, and the
  baseline's level (``Σ weights``).
* ``pareto.png`` (two objective metrics or more): the raw aggregated metrics of the scored
  trials, pair by pair, with the feasible trials that no other feasible trial beats on every
  metric (the Pareto front, each metric minimised when its weight is positive, maximised
  when negative) highlighted, and the baseline as a star.

Parameter importances are Optuna's PED-ANOVA (``PedAnovaImportanceEvaluator``: how much each
parameter's distribution among the best 10 % of the completed trials differs from the
whole; no scikit-learn needed, unlike fANOVA) on the completed trials' objectives; with
fewer than :data:`MIN_IMPORTANCE_TRIALS` completed trials they would be noise, and the
summary says so instead.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from hrsm.tune.spec import TuneSpec

__all__ = ["MIN_IMPORTANCE_TRIALS", "importances", "pareto_front", "write_summary"]

#: Completed trials below which no parameter importance is computed.
MIN_IMPORTANCE_TRIALS = 4


def _text(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value).replace("|", "\\|").replace("\n", " ")


def _scored(rows: Sequence[Mapping[str, Any]]) -> list[Mapping[str, Any]]:
    return [r for r in rows if r["state"] == "COMPLETE" and r["objective"] is not None]


def pareto_front(
    rows: Sequence[Mapping[str, Any]], weights: Mapping[str, float]
) -> list[Mapping[str, Any]]:
    """The rows no other row dominates on the ``weights``' metrics.

    A metric is minimised when its weight is positive and maximised when it is negative; a
    row dominates another when it is at least as good on every metric and better on one.
    """
    signs = {name: math.copysign(1.0, w) for name, w in weights.items()}

    def cost(row: Mapping[str, Any]) -> tuple[float, ...]:
        return tuple(signs[name] * row[name] for name in weights)

    costs = [cost(row) for row in rows]
    front = []
    for row, mine in zip(rows, costs, strict=True):
        beaten = any(
            all(o <= m for o, m in zip(other, mine, strict=True)) and other != mine
            for other in costs
        )
        if not beaten:
            front.append(row)
    return front


def importances(spec: TuneSpec, study: Any) -> tuple[dict[str, float] | None, str]:
    """The PED-ANOVA importances of the space keys, or None and why not."""
    import optuna

    completed = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    if len(completed) < MIN_IMPORTANCE_TRIALS:
        return None, (
            f"Too few completed trials ({len(completed)}) for parameter importances: they "
            f"need at least {MIN_IMPORTANCE_TRIALS}; rerun with more trials."
        )
    evaluator = optuna.importance.PedAnovaImportanceEvaluator()
    try:
        values = optuna.importance.get_param_importances(study, evaluator=evaluator)
    except (ValueError, RuntimeError) as error:
        return None, f"Parameter importances could not be computed: {error}"
    return dict(values), (
        "Optuna's PED-ANOVA on the completed trials' objectives (best 10 % against all; "
        "they sum to 1)."
    )


def _plot_history(path: Path, spec: TuneSpec, rows: Sequence[Mapping[str, Any]]) -> None:
    from matplotlib.figure import Figure
    from matplotlib.ticker import MaxNLocator

    figure = Figure(figsize=(6.4, 3.8), layout="constrained")
    axis = figure.subplots()
    scored = _scored(rows)
    for feasible, marker, label in ((True, "o", "feasible"), (False, "x", "infeasible")):
        chosen = [r for r in scored if r["feasible"] is feasible]
        if chosen:
            axis.scatter(
                [r["number"] for r in chosen],
                [r["objective"] for r in chosen],
                marker=marker,
                color="C0" if feasible else "C3",
                label=label,
            )
    best, steps = math.inf, []
    for row in sorted(scored, key=lambda r: r["number"]):
        if row["feasible"]:
            best = min(best, row["objective"])
        steps.append((row["number"], best))
    if any(math.isfinite(b) for _, b in steps):
        axis.step(*zip(*steps, strict=True), where="post", color="C2", label="best so far")
    axis.axhline(sum(spec.objective.values()), color="0.5", ls="--", lw=1, label="baseline")
    axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    axis.set_xlabel("trial")
    axis.set_ylabel("objective (minimised)")
    axis.grid(alpha=0.3)
    axis.legend(fontsize=8)
    figure.suptitle("optimisation history")
    figure.savefig(path, dpi=90)


def _plot_pareto(
    path: Path,
    spec: TuneSpec,
    rows: Sequence[Mapping[str, Any]],
    front: Sequence[Mapping[str, Any]],
    baseline: Mapping[str, float] | None,
) -> None:
    from matplotlib.figure import Figure

    names = list(spec.objective)
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1 :]]
    columns = min(3, len(pairs))
    lines = math.ceil(len(pairs) / columns)
    figure = Figure(figsize=(4.2 * columns, 3.6 * lines), layout="constrained")
    axes = figure.subplots(lines, columns, squeeze=False).ravel()
    on_front = {row["number"] for row in front}
    for axis, (x, y) in zip(axes, pairs, strict=False):
        groups = (
            ([r for r in rows if not r["feasible"]], "x", "C3", "infeasible", 2),
            ([r for r in rows if r["feasible"] and r["number"] not in on_front], "o", "C0", "", 2),
            (list(front), "o", "C1", "Pareto front", 3),
        )
        for chosen, marker, colour, label, order in groups:
            if chosen:
                axis.scatter(
                    [r[x] for r in chosen],
                    [r[y] for r in chosen],
                    marker=marker,
                    color=colour,
                    label=label or "feasible",
                    zorder=order,
                )
        if baseline is not None:  # hollow and below, so that a trial on it stays visible
            axis.scatter(
                [baseline[x]],
                [baseline[y]],
                marker="*",
                s=220,
                facecolors="none",
                edgecolors="k",
                label="baseline",
                zorder=4,
            )
        axis.set_xlabel(x)
        axis.set_ylabel(y)
        axis.grid(alpha=0.3)
        axis.legend(fontsize=7)
    for axis in axes[len(pairs) :]:
        axis.set_visible(False)
    figure.suptitle("objective metrics of the scored trials")
    figure.savefig(path, dpi=90)


def _baseline_metrics(spec: TuneSpec, study: Any) -> dict[str, float] | None:
    stored = study.user_attrs.get("baseline")
    if not stored:
        return None
    runs = [run["metrics"] for run in stored["runs"]]
    return {name: math.fsum(m[name] for m in runs) / len(runs) for name in spec.metrics}


def write_summary(
    out: Path,
    spec: TuneSpec,
    study: Any,
    rows: Sequence[Mapping[str, Any]],
    best: Mapping[str, Any] | None,
    executor: str,
) -> Path:
    """Write ``out/summary.md`` and its figures; return the summary's path."""
    scored = _scored(rows)
    feasible = [r for r in scored if r["feasible"]]
    failed = [r for r in rows if r["state"] == "FAIL"]
    baseline = _baseline_metrics(spec, study)
    lines = [
        f"# Tuning: {spec.scenario}, {len(rows)} trials",
        "",
        f"Sampler {spec.sampler} (seed {spec.seed}), batches of {spec.batch}, seeds "
        f"{list(spec.seeds)} ({spec.aggregate}), duration "
        f"{'of the scenario' if spec.duration is None else f'{spec.duration:g} s'}; "
        f"executor: {executor}. {len(scored)} scored, {len(feasible)} feasible, "
        f"{len(failed)} failed. Every trial is in trials.csv; the study is study.journal.",
        "",
        "Objective (minimised): "
        + " + ".join(f"{w:g} × {name} / baseline" for name, w in spec.objective.items())
        + f"; the baseline's own metrics score {sum(spec.objective.values()):g}.",
        "",
    ]
    header = ["", *spec.space, *spec.metrics, "objective"]
    lines += ["## Best trial", ""]
    if best is None:
        lines += ["No trial is feasible yet: no best.toml was written.", ""]
    else:
        lines += [
            f"Trial {best['number']}: objective {best['objective']:.4g} (best.toml).",
            "",
            "| " + " | ".join(header) + " |",
            "|" + " --- |" * len(header),
        ]
        if baseline is not None:
            cells = ["baseline", *([""] * len(spec.space))]
            cells += [_text(baseline[n]) for n in spec.metrics]
            cells.append(_text(float(sum(spec.objective.values()))))
            lines.append("| " + " | ".join(cells) + " |")
        cells = [f"trial {best['number']}", *(_text(best[c]) for c in header[1:])]
        lines += ["| " + " | ".join(cells) + " |", ""]
    figures = out / "figures"
    figures.mkdir(exist_ok=True)
    _plot_history(figures / "history.png", spec, rows)
    lines += ["## Optimisation history", "", "![history](figures/history.png)", ""]
    if failed:
        lines += [f"{len(failed)} failed trial(s) have no objective and are not drawn.", ""]
    values, note = importances(spec, study)
    lines += ["## Parameter importances", "", note, ""]
    if values is not None:
        lines += ["| key | importance |", "| --- | --- |"]
        lines += [f"| {key} | {value:.3f} |" for key, value in values.items()]
        lines.append("")
    if len(spec.objective) >= 2:
        front = pareto_front(feasible, spec.objective)
        _plot_pareto(figures / "pareto.png", spec, scored, front, baseline)
        lines += [
            "## Pareto front of the objective metrics",
            "",
            f"{len(front)} feasible trial(s) that no other feasible trial beats on every "
            "objective metric.",
            "",
            "![pareto](figures/pareto.png)",
            "",
            "| trial | " + " | ".join(spec.objective) + " | objective |",
            "|" + " --- |" * (len(spec.objective) + 2),
        ]
        for row in sorted(front, key=lambda r: r["objective"]):
            cells = [str(row["number"]), *(_text(row[n]) for n in spec.objective)]
            lines.append("| " + " | ".join([*cells, _text(row["objective"])]) + " |")
        lines.append("")
    if failed:
        lines += ["## Failed trials", ""]
        lines += [f"- trial {r['number']}: {_text(r['error'])}" for r in failed]
        lines.append("")
    path = out / "summary.md"
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
