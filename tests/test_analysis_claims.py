"""Claims as data: the scenario files' ``[[claims]]`` give the verdicts the code gave before.

``_old_paper_claims`` and ``_old_qp_claims`` are the functions ``hrsm/scenarios/runner.py`` had
before the claims moved into the scenario files (copied as the reference, branching on the
scenario's name). Both are fed the same metrics dicts as the generic evaluation of the shipped
files' claims: the measured numbers of the README's tables, then seeded random variations
around every bound, so that each claim is met in some and missed in others.
"""

from __future__ import annotations

import copy
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pydantic import TypeAdapter

from hrsm.analysis.claims import Claim, ClaimResult, evaluate_claims, metric_value
from hrsm.analysis.report import write_comparison
from hrsm.errors import InvalidParameterError, ScenarioError
from hrsm.scenarios import build_claims, load_scenario, packaged_scenario_path, parse_scenario
from hrsm.scenarios.schema import ClaimSection


# --------------------------------------------------------------------------------------------
# the reference: the code before the claims were data
# --------------------------------------------------------------------------------------------
def _old_paper_claims(
    scenario: str, without: dict[str, Any], with_: dict[str, Any]
) -> list[tuple[str, bool | None, str]]:
    def ratio(key: str) -> float | None:
        a, b = without.get(key), with_.get(key)
        if a in (None, 0) or b is None:
            return None
        return b / a

    claims: list[tuple[str, bool | None, str]] = []
    transitions = ratio("contact_transitions")
    claims.append(
        (
            "At most half the contact transitions with impedance",
            None if transitions is None else transitions <= 0.5,
            f"{with_.get('contact_transitions'):.3g} vs {without.get('contact_transitions'):.3g} "
            f"(ratio {transitions:.2f})"
            if transitions is not None
            else "n/a",
        )
    )
    peak = ratio("peak_normal_force_N")
    claims.append(
        (
            "At most a third of the unfiltered peak force with impedance",
            None if peak is None else peak <= 1.0 / 3.0,
            f"{with_.get('peak_normal_force_N', 0):.1f} N vs "
            f"{without.get('peak_normal_force_N', 0):.1f} N (ratio {peak:.2f})"
            if peak is not None
            else "n/a",
        )
    )
    if scenario == "scenario1":
        phases = with_.get("force_phases") or []
        if phases and phases[-1].get("mean_N") is not None:
            mean = phases[-1]["mean_N"]
            claims.append(
                (
                    "Link-14 force mean within 10 ± 1 N over the last 5 s (noise on)",
                    abs(mean - phases[-1]["target_N"]) <= 1.0,
                    f"{mean:.2f} N",
                )
            )
        for key, label, unit in (
            ("ee_position_rmse_m", "Lower end-effector position RMSE with impedance", "m"),
            ("ee_velocity_rmse_mps", "Lower end-effector velocity RMSE with impedance", "m/s"),
        ):
            a, b = without.get(key), with_.get(key)
            evidence = (
                "n/a"
                if a is None or b is None
                else f"{b:.5g} {unit} vs {a:.5g} {unit} (difference {b - a:.2g} {unit})"
            )
            claims.append((label, None if a is None or b is None else b < a, evidence))
    if scenario == "scenario2":
        phases = with_.get("force_phases") or []
        for phase in phases:
            if phase.get("target_N") and phase.get("mean_N") is not None:
                error = abs(phase["mean_N"] - phase["target_N"]) / phase["target_N"]
                claims.append(
                    (
                        f"End-effector force within 15 % of {phase['target_N']:g} N over the "
                        f"last 5 s of [{phase['t0']:g}, {phase['t1']:g}) s",
                        error <= 0.15,
                        f"{phase['mean_N']:.2f} N",
                    )
                )
        checks = (
            ("grip_contact_fraction", "Object held by >= 2 links (fraction >= 0.95)", 0.95, True),
            ("object_position_error_final_m", "Final object position error < 0.05 m", 0.05, False),
            ("object_position_error_max_m", "Max object position error < 0.15 m", 0.15, False),
            ("min_obstacle_distance_m", "Min distance to further obstacles > 0", 0.0, True),
            ("min_self_distance_m", "Min self distance > 0", 0.0, True),
            ("base_attitude_max_deg", "Base attitude deviation < 1 deg", 1.0, False),
        )
        for key, label, bound, above in checks:
            value = with_.get(key)
            met = None if value is None else (value >= bound if above else value < bound)
            claims.append((label, met, "n/a" if value is None else f"{value:.4g}"))
    penetration = with_.get("max_penetration_m")
    claims.append(
        (
            "Penetration below 5 mm with impedance",
            None if penetration is None else penetration < 5e-3,
            f"{penetration * 1e3:.2f} mm" if penetration is not None else "n/a",
        )
    )
    return claims


def _old_qp_claims(
    scenario: str, paper: dict[str, Any], qp: dict[str, Any], safety_distance: float | None
) -> list[tuple[str, bool | None, str]]:
    claims = [c for c in _old_paper_claims(scenario, paper, qp) if "impedance" not in c[0].lower()]
    claims.append(
        (
            "No QP failure (every level solved, none relaxed or held)",
            qp.get("qp_failures") == 0 and qp.get("qp_holds") == 0,
            f"{qp.get('qp_failures')} failures, {qp.get('qp_holds')} holds",
        )
    )
    distance = qp.get("min_obstacle_distance_m")
    if safety_distance is not None and distance is not None:
        claims.append(
            (
                f"Min obstacle distance >= d_safe - 1 mm ({safety_distance - 1e-3:.3f} m)",
                distance >= safety_distance - 1e-3,
                f"{distance:.4f} m",
            )
        )
    penetration = qp.get("max_penetration_m")
    claims.append(
        (
            "Penetration below 5 mm",
            None if penetration is None else penetration < 5e-3,
            "n/a" if penetration is None else f"{penetration * 1e3:.2f} mm",
        )
    )
    return claims


def _old_safety_distance(name: str) -> float | None:
    section = load_scenario(name).controller.qp
    obstacle = (
        [] if section is None else [b.safety_distance for b in section.barriers if b.obstacles]
    )
    return min(obstacle) if obstacle else None


# --------------------------------------------------------------------------------------------
# recorded metrics: the README's tables (shipped files, seeds 1 and 2)
# --------------------------------------------------------------------------------------------
def _phase(t0: float, t1: float, target: float, mean: float) -> dict[str, float]:
    return {"t0": t0, "t1": t1, "target_N": target, "mean_N": mean, "rmse_N": 0.5}


def _scenario1(transitions: int, peak: float, mean: float, rmse: tuple[float, float]) -> dict:
    return {
        "scenario": "scenario1",
        "status": "completed",
        "contact_transitions": transitions,
        "peak_normal_force_N": peak,
        "force_phases": [_phase(0.0, 20.0, 10.0, mean)],
        "ee_position_rmse_m": rmse[0],
        "ee_velocity_rmse_mps": rmse[1],
        "object_position_error_final_m": None,
        "object_position_error_max_m": None,
        "grip_contact_fraction": None,
        "min_obstacle_distance_m": None,  # metrics.obstacles = []: never measured
        "min_self_distance_m": -0.0005,
        "max_penetration_m": 0.00078,
        "base_attitude_max_deg": None,
    }


def _scenario2(transitions: int, peak: float, means: tuple[float, float], **values: float) -> dict:
    metrics = {
        "scenario": "scenario2",
        "status": "completed",
        "contact_transitions": transitions,
        "peak_normal_force_N": peak,
        "force_phases": [
            _phase(0.0, 1.5, 0.0, 0.0),
            _phase(1.5, 10.0, 5.0, means[0]),
            _phase(10.0, 30.0, 10.0, means[1]),
        ],
        "ee_position_rmse_m": None,
        "ee_velocity_rmse_mps": None,
        "object_position_error_final_m": 0.030,
        "object_position_error_max_m": 0.034,
        "grip_contact_fraction": 1.0,
        "min_obstacle_distance_m": 0.039,
        "min_self_distance_m": 0.055,
        "max_penetration_m": 0.00106,
        "base_attitude_max_deg": 0.73,
    }
    metrics.update(values)
    return metrics


RECORDED = {
    "scenario1": {
        "no_impedance": _scenario1(14, 69.2, 10.02, (0.100, 0.0104)),
        "impedance": _scenario1(14, 69.7, 10.02, (0.100, 0.0103)),
        "qp": {
            **_scenario1(16, 64.4, 10.01, (0.096, 0.0136)),
            "max_penetration_m": 0.00074,
            "qp_failures": 0,
            "qp_holds": 0,
            "qp_warm_retries": 0,
            "qp_events": [],
        },
    },
    "scenario2": {
        "no_impedance": _scenario2(45, 13.9, (5.02, 10.01)),
        "impedance": _scenario2(45, 13.9, (5.02, 10.01)),
        "qp": {
            **_scenario2(
                37,
                12.8,
                (5.00, 10.01),
                object_position_error_final_m=0.042,
                object_position_error_max_m=0.046,
                min_obstacle_distance_m=0.0499,
                min_self_distance_m=0.052,
                max_penetration_m=0.00061,
                base_attitude_max_deg=0.056,
            ),
            "qp_failures": 0,
            "qp_holds": 0,
            "qp_warm_retries": 0,
            "qp_events": [],
        },
    },
}

# every number the claims read, with a spread that crosses its bound
_SPREAD = {
    "contact_transitions": (0, 40),
    "peak_normal_force_N": (0.0, 800.0),
    "ee_position_rmse_m": (0.05, 0.15),
    "ee_velocity_rmse_mps": (0.005, 0.015),
    "object_position_error_final_m": (0.0, 0.1),
    "object_position_error_max_m": (0.0, 0.3),
    "grip_contact_fraction": (0.9, 1.0),
    "min_obstacle_distance_m": (-0.01, 0.06),
    "min_self_distance_m": (-0.01, 0.06),
    "max_penetration_m": (0.0, 0.01),
    "base_attitude_max_deg": (0.0, 2.0),
    "qp_failures": (0, 2),
    "qp_holds": (0, 2),
}


def _varied(metrics: dict, rng: np.random.Generator) -> dict:
    varied = copy.deepcopy(metrics)
    for key, (low, high) in _SPREAD.items():
        if varied.get(key) is None:
            continue
        if isinstance(low, int):
            varied[key] = int(rng.integers(low, high + 1))
        else:
            varied[key] = float(rng.uniform(low, high))
    for phase in varied["force_phases"]:
        if phase["target_N"]:
            phase["mean_N"] = float(phase["target_N"] * rng.uniform(0.7, 1.3))
    return varied


def _cases(name: str) -> list[dict[str, dict]]:
    rng = np.random.default_rng(14)
    cases = [RECORDED[name]]
    for _ in range(60):
        cases.append({arm: _varied(metrics, rng) for arm, metrics in RECORDED[name].items()})
    zero = copy.deepcopy(RECORDED[name])  # a zero denominator: the ratio is not assessed
    zero["no_impedance"]["contact_transitions"] = 0
    zero["no_impedance"]["peak_normal_force_N"] = 0.0
    cases.append(zero)
    return cases


def _rows(results: list[ClaimResult]) -> list[tuple[str, bool | None, str]]:
    return [(r.claim, r.met, r.evidence) for r in results]


@pytest.mark.parametrize("name", ["scenario1", "scenario2"])
def test_file_claims_give_the_old_verdicts_and_evidence_for_the_impedance_comparison(
    name: str,
) -> None:
    claims = build_claims(load_scenario(name))
    verdicts = set()
    for case in _cases(name):
        old = _old_paper_claims(name, case["no_impedance"], case["impedance"])
        runs = {arm: case[arm] for arm in ("no_impedance", "impedance")}
        new = _rows(evaluate_claims(claims, runs))
        assert new == old
        verdicts.update((label, met) for label, met, _ in new)
    labels = {label for label, _ in verdicts}
    for label in labels:  # the cases put every claim on both sides of its bound
        assert {(label, True), (label, False)} <= verdicts, label


@pytest.mark.parametrize("name", ["scenario1", "scenario2"])
def test_file_claims_give_the_old_verdicts_and_evidence_for_the_controller_comparison(
    name: str,
) -> None:
    claims = build_claims(load_scenario(name))
    safety = _old_safety_distance(name)
    verdicts = set()
    for case in _cases(name):
        old = _old_qp_claims(name, case["impedance"], case["qp"], safety)
        new = _rows(evaluate_claims(claims, {"paper": case["impedance"], "qp": case["qp"]}))
        assert new == old
        verdicts.update((label, met) for label, met, _ in new)
    for label in {label for label, _ in verdicts}:
        assert {(label, True), (label, False)} <= verdicts, label


def test_recorded_runs_meet_the_claims_the_readme_reports() -> None:
    claims = build_claims(load_scenario("scenario2"))
    results = evaluate_claims(
        claims, {"paper": RECORDED["scenario2"]["impedance"], **RECORDED["scenario2"]}
    )
    by_label = {r.claim: r for r in results}
    assert by_label["Min obstacle distance >= d_safe - 1 mm (0.049 m)"].met is True
    assert by_label["Min obstacle distance >= d_safe - 1 mm (0.049 m)"].evidence == "0.0499 m"
    assert by_label["At most half the contact transitions with impedance"].met is False
    assert by_label["Base attitude deviation < 1 deg (impedance)"].figure == "Fig. 24"


# --------------------------------------------------------------------------------------------
# the evaluation itself
# --------------------------------------------------------------------------------------------
def test_metric_paths_read_phases_and_miss_cleanly() -> None:
    metrics = RECORDED["scenario2"]["impedance"]
    assert metric_value(metrics, "force_phases[-1].target_N") == 10.0
    assert metric_value(metrics, "force_phases[1].mean_N") == 5.02
    assert metric_value(metrics, "force_phases[3].mean_N") is None
    assert metric_value(metrics, "ee_position_rmse_m") is None
    assert metric_value(metrics, "force_phases") is None  # a list is not a number
    assert metric_value({}, "qp_failures") is None


def test_a_missing_metric_is_not_assessed() -> None:
    claim = Claim("Penetration", ("max_penetration_m",), "<", 5e-3, arms=("impedance", "qp"))
    results = evaluate_claims([claim], {"impedance": {}, "qp": {"max_penetration_m": 1e-3}})
    assert results == [
        ClaimResult("Penetration (impedance)", None, "n/a"),
        ClaimResult("Penetration (qp)", True, "0.001"),
    ]
    assert evaluate_claims([claim], {"paper": {"max_penetration_m": 1.0}}) == []


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"test": "~"}, "test"),
        ({"quantity": "mean"}, "quantity"),
        ({"metrics": ("force_phases[x]",)}, "metric"),
        ({"metrics": ("a", "b"), "quantity": "ratio", "arms": ("x", "y")}, "metric"),
        ({"quantity": "ratio", "arms": ("impedance",)}, "arms"),
        ({"quantity": "error", "arms": ("impedance",)}, "reference"),
        ({"evidence": "{valu:.2f}"}, "evidence"),
        ({"evidence": "{value:.2q}"}, "evidence"),
        ({"bound": float("nan")}, "bound"),
        ({"scale": 0.0}, "scale"),
    ],
)
def test_bad_claims_name_the_field(kwargs: dict, field: str) -> None:
    values = {
        "label": "x",
        "metrics": ("max_penetration_m",),
        "test": "<",
        "bound": 1.0,
        "arms": ("impedance",),
        **kwargs,
    }
    with pytest.raises(InvalidParameterError, match=field):
        Claim(**values)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('metric = "contact_transitions"', 'metric = "contact_transitons"', "claims[0].metric"),
        ('quantity = "ratio"', 'quantity = "mean"', "claims[0].quantity"),
        ('test = "<="\nbound = 0.5', 'test = "<<"\nbound = 0.5', "claims[0].test"),
        ('arms = ["impedance", "no_impedance"]', 'arms = ["impedance"]', "claims[0].arms"),
        ('arms = ["impedance", "no_impedance"]', 'arms = ["with", "without"]', "claims[0].arms"),
        ("(ratio {ratio:.2f})", "(ratio {ration:.2f})", "claims[0]"),
        ('reference = "force_phases[-1].target_N"\n', "", "claims[2].reference"),
    ],
)
def test_bad_claims_in_a_file_name_the_key(old: str, new: str, key: str) -> None:
    text = packaged_scenario_path("scenario1").read_text()
    assert old in text, old
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text.replace(old, new, 1), "my.toml")
    assert f"my.toml: {key}" in str(info.value), str(info.value)


def test_the_readmes_claim_examples_are_valid_claims() -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```toml\n(.*?)```", readme, re.DOTALL)
    entries = [entry for block in blocks for entry in tomllib.loads(block).get("claims", [])]
    assert len(entries) >= 2, "the README shows claims"
    claims = [TypeAdapter(ClaimSection).validate_python(entry).claim() for entry in entries]
    shipped = build_claims(load_scenario("scenario1"))
    assert all(claim in shipped for claim in claims), "the README quotes scenario1.toml"


def test_comparison_lists_each_claims_figure(tmp_path: Path) -> None:
    claims = build_claims(load_scenario("scenario1"))
    runs = {arm: RECORDED["scenario1"][arm] for arm in ("no_impedance", "impedance")}
    results = evaluate_claims(claims, runs)
    path = write_comparison(tmp_path, runs["no_impedance"], runs["impedance"], {}, "s1", results)
    text = path.read_text(encoding="utf-8")
    assert "| claim | met | measured evidence | paper |" in text
    assert (
        "| At most half the contact transitions with impedance | no | 14 vs 14 (ratio 1.00) |"
        in text
    )
    assert "| Penetration below 5 mm with impedance | yes | 0.78 mm | — |" in text
