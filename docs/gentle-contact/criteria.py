"""Issue 27's criteria per condition, from a study's ``cells.csv`` (a markdown table).

    python docs/gentle-contact/criteria.py CELLS.csv gentle,gentle_proximity scenario1

A factor is met when the arm's upper 95 % bound is at most the factor times the hybrid arm's
mean (scenario 1's violent conditions: ½ transitions, ⅓ peaks; elsewhere 1.05×; scenario 2:
½ transitions, peaks not higher); the force within 10 ± 1 N (scenario 1), penetration
below 5 mm, the tip's RMSE within 1.05× (scenario 1).
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

#: Scenario 1's conditions where the hybrid arm meets a violent unplanned impact.
VIOLENT = {"normal_+1cm", "tangent_+2cm", "wrap_4s", "wrap_2s"}
TRANSITIONS, PEAK, ANY = (
    "contact_transitions",
    "peak_normal_force_N",
    "peak_normal_force_any_link_N",
)


def value(row: dict[str, str], key: str, part: str = "mean") -> float:
    """The cell's ``part`` (mean, low, high) of metric ``key``; NaN when absent."""
    text = row.get(f"{key}_{part}", "")
    return float(text) if text else math.nan


def interval(row: dict[str, str], key: str, scale: float = 1.0) -> str:
    """``mean [low, high]`` of a metric, scaled."""
    mean, low, high = (scale * value(row, key, part) for part in ("mean", "low", "high"))
    return f"{mean:.3g}" if math.isnan(low) else f"{mean:.3g} [{low:.3g}, {high:.3g}]"


def checks(scenario: str, condition: str, arm: dict, hybrid: dict) -> list[tuple[str, bool]]:
    """(criterion, met) of one arm's cell against the hybrid arm's in one condition."""

    def at_most(key: str, factor: float) -> bool:
        return value(arm, key, "high") <= factor * value(hybrid, key)

    if scenario == "scenario1" and condition in VIOLENT:
        found = [("T<=1/2", at_most(TRANSITIONS, 0.5)), ("P14<=1/3", at_most(PEAK, 1 / 3))]
        found.append(("Pany<=1/3", at_most(ANY, 1 / 3)))
    elif scenario == "scenario1":
        found = [(f"{n}<=1.05x", at_most(k, 1.05)) for n, k in (("T", TRANSITIONS), ("P14", PEAK))]
        found.append(("Pany<=1.05x", at_most(ANY, 1.05)))
    else:
        found = [("T<=1/2", at_most(TRANSITIONS, 0.5)), ("P24<=1x", at_most(PEAK, 1.0))]
        found.append(("Pany<=1x", at_most(ANY, 1.0)))
    if scenario == "scenario1":
        found.append(("10±1N", abs(value(arm, "force_phases[0].mean_N") - 10.0) <= 1.0))
    found.append(("pen<5mm", value(arm, "max_penetration_m", "high") < 5e-3))
    if scenario == "scenario1":
        found.append(("tipP<=1.05x", at_most("ee_position_rmse_m", 1.05)))
        found.append(("tipV<=1.05x", at_most("ee_velocity_rmse_mps", 1.05)))
    return found


def table(path: Path, arms: list[str], scenario: str) -> list[str]:
    """The markdown rows: hybrid, then each arm with its verdicts, per condition."""
    with path.open(newline="", encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    cells = {(r["arm"], r["condition"]): r for r in rows}
    force = "force_phases[0].mean_N" if scenario == "scenario1" else "force_phases[1].mean_N"
    lines = [
        "| condition | arm | transitions | link peak [N] | any-link peak [N] | force mean [N] "
        "| pen. [mm] | verdicts |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for condition in dict.fromkeys(r["condition"] for r in rows):
        hybrid = cells.get(("hybrid", condition))
        if hybrid is None:
            continue
        for name in ["hybrid", *arms]:
            cell = cells.get((name, condition))
            if cell is None:
                continue
            verdicts = (
                ""
                if name == "hybrid"
                else ", ".join(
                    f"{label} {'met' if met else '**not met**'}"
                    for label, met in checks(scenario, condition, cell, hybrid)
                )
            )
            numbers = [interval(cell, key) for key in (TRANSITIONS, PEAK, ANY, force)]
            numbers.append(interval(cell, "max_penetration_m", 1000.0))
            label = "(b) hybrid" if name == "hybrid" else name
            lines.append(f"| {condition} | {label} | " + " | ".join(numbers) + f" | {verdicts} |")
    return lines


if __name__ == "__main__":
    print("\n".join(table(Path(sys.argv[1]), sys.argv[2].split(","), sys.argv[3])))
