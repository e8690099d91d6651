"""The paper's claims, measured on the full runs of both scenarios, with and without impedance.

The four runs (100 s of simulated time) are made once per test session by two `hrsm compare`
processes in parallel, exactly as a user would run them. The claims are the scenario files'
``[[claims]]``; those our model meets are asserted here; the ones it does not meet with the
paper's gains (see the README's "Reproduction" section) are measured and reported in each
comparison.md, and the test below checks that they are reported, with their numbers.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hrsm.analysis.claims import evaluate_claims
from hrsm.scenarios import build_claims, load_scenario


@pytest.fixture(scope="session")
def compared(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("compare")
    processes = {
        name: subprocess.Popen(
            [sys.executable, "-m", "hrsm", "compare", name, "--quiet", "--out", str(root / name)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("scenario1", "scenario2")
    }
    for name, process in processes.items():
        _, stderr = process.communicate(timeout=1500)
        assert process.returncode == 0, f"hrsm compare {name} failed: {stderr[-2000:]}"
    return {name: root / name for name in processes}


def _metrics(folder: Path, run: str) -> dict:
    return json.loads((folder / run / "metrics.json").read_text())


@pytest.mark.parametrize("run", ["impedance", "no_impedance"])
@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_runs_complete(compared: dict[str, Path], scenario: str, run: str) -> None:
    metrics = _metrics(compared[scenario], run)
    assert metrics["status"] == "completed", metrics["failure"]


def test_scenario1_force_settles_on_10_newtons(compared: dict[str, Path]) -> None:
    metrics = _metrics(compared["scenario1"], "impedance")
    phase = metrics["force_phases"][-1]
    assert phase["t1"] == 20.0 and phase["target_N"] == 10.0
    assert abs(phase["mean_N"] - 10.0) <= 1.0, f"link-14 mean over 15-20 s: {phase['mean_N']}"
    assert metrics["max_penetration_m"] < 5e-3


def test_scenario1_no_impedance_peak_is_reported(compared: dict[str, Path]) -> None:
    metrics = _metrics(compared["scenario1"], "no_impedance")
    assert metrics["peak_normal_force_N"] > 10.0
    comparison = (compared["scenario1"] / "comparison.md").read_text()
    assert "peak_normal_force_N" in comparison and "Paper's claims" in comparison


def test_scenario2_grip_carry_avoid(compared: dict[str, Path]) -> None:
    metrics = _metrics(compared["scenario2"], "impedance")
    assert metrics["grip_contact_fraction"] >= 0.95
    for phase, window in zip(metrics["force_phases"][1:], ("5-10 s", "25-30 s"), strict=True):
        error = abs(phase["mean_N"] - phase["target_N"]) / phase["target_N"]
        assert error <= 0.15, f"end-effector force over {window}: {phase}"
    assert metrics["object_position_error_final_m"] < 0.05
    assert metrics["object_position_error_max_m"] < 0.15
    assert metrics["min_obstacle_distance_m"] > 0.0
    assert metrics["min_self_distance_m"] > 0.0
    assert metrics["base_attitude_max_deg"] < 1.0
    assert metrics["max_penetration_m"] < 5e-3


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_every_claim_is_reported_with_its_numbers(compared: dict[str, Path], scenario: str) -> None:
    comparison = (compared[scenario] / "comparison.md").read_text()
    for claim in ("contact transitions", "peak force", "Penetration"):
        assert claim in comparison, claim
    assert "n.a." not in comparison.split("Paper's claims")[1].split("\n\n")[0]


# the file's claims our model meets, checked by the generic evaluation (hrsm.analysis.claims)
MET = {
    "scenario1": {
        "Link-14 force mean within 10 ± 1 N over the last 5 s (noise on)",
        "Penetration below 5 mm with impedance",
    },
    "scenario2": {
        "End-effector force within 15 % of 5 N over the last 5 s of [1.5, 10) s",
        "End-effector force within 15 % of 10 N over the last 5 s of [10, 30) s",
        "Object held by >= 2 links (fraction >= 0.95)",
        "Final object position error < 0.05 m",
        "Max object position error < 0.15 m",
        "Min distance to further obstacles > 0",
        "Min self distance > 0",
        "Base attitude deviation < 1 deg",
        "Penetration below 5 mm with impedance",
    },
}


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_the_files_claims_are_met_and_reported(compared: dict[str, Path], scenario: str) -> None:
    runs = {run: _metrics(compared[scenario], run) for run in ("no_impedance", "impedance")}
    claims = build_claims(load_scenario(scenario))
    results = {r.claim: r for r in evaluate_claims(claims, runs)}
    assert MET[scenario] <= set(results), MET[scenario] - set(results)
    for label in MET[scenario]:
        assert results[label].met is True, results[label]
    comparison = (compared[scenario] / "comparison.md").read_text()
    for result in results.values():
        assert result.met is not None, result
        assert result.evidence in comparison, result
