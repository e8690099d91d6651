"""The task-priority QP controller on the full runs of both scenarios (`--controller qp`).

Both runs are made once per session by two `hrsm run SCENARIO --controller qp` processes in
parallel, as a user would run them. Scenario 2 must meet the claims the [scenarios] issue
holds the paper's controller to; the collision barriers must keep every link at least
d_safe − 1 mm from the further obstacle; scenario 1's force claim holds as for the paper's
controller. The comparison with the paper's controller (same metrics) is in the README.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from hrsm.analysis.claims import evaluate_claims
from hrsm.scenarios import build_claims, load_scenario


@pytest.fixture(scope="session")
def qp_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, dict]:
    root = tmp_path_factory.mktemp("qp")
    processes = {
        name: subprocess.Popen(
            [
                sys.executable,
                "-m",
                "hrsm",
                "run",
                name,
                "--controller",
                "qp",
                "--quiet",
                "--out",
                str(root / name),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in ("scenario1", "scenario2")
    }
    metrics = {}
    for name, process in processes.items():
        _, stderr = process.communicate(timeout=1500)
        assert process.returncode == 0, f"hrsm run {name} --controller qp failed: {stderr[-2000:]}"
        metrics[name] = json.loads((root / name / "metrics.json").read_text())
        assert (root / name / "report.md").exists()
    return metrics


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_qp_runs_complete_without_holding(qp_runs: dict[str, dict], scenario: str) -> None:
    metrics = qp_runs[scenario]
    assert metrics["controller"] == "qp"
    assert metrics["status"] == "completed", metrics["failure"]
    # every failure is counted and reported; no tick ever held a stale command
    assert isinstance(metrics["qp_failures"], int) and metrics["qp_holds"] == 0
    assert metrics["max_penetration_m"] < 5e-3


def test_qp_scenario1_force_settles_on_10_newtons(qp_runs: dict[str, dict]) -> None:
    phase = qp_runs["scenario1"]["force_phases"][-1]
    assert phase["target_N"] == 10.0
    assert abs(phase["mean_N"] - 10.0) <= 1.0, f"link-14 mean over 15-20 s: {phase['mean_N']}"


def test_qp_scenario2_meets_the_scenario_claims(qp_runs: dict[str, dict]) -> None:
    metrics = qp_runs["scenario2"]
    assert metrics["grip_contact_fraction"] >= 0.95
    for phase, window in zip(metrics["force_phases"][1:], ("5-10 s", "25-30 s"), strict=True):
        error = abs(phase["mean_N"] - phase["target_N"]) / phase["target_N"]
        assert error <= 0.15, f"end-effector force over {window}: {phase}"
    assert metrics["object_position_error_final_m"] < 0.05
    assert metrics["object_position_error_max_m"] < 0.15
    assert metrics["min_obstacle_distance_m"] > 0.0
    assert metrics["min_self_distance_m"] > 0.0
    assert metrics["base_attitude_max_deg"] < 1.0


def test_qp_barriers_keep_the_safety_distance(qp_runs: dict[str, dict]) -> None:
    section = load_scenario("scenario2").controller.qp
    assert section is not None
    d_safe = min(b.safety_distance for b in section.barriers if b.obstacles)
    distance = qp_runs["scenario2"]["min_obstacle_distance_m"]
    assert distance >= d_safe - 1e-3, f"min distance to the post {distance} m, d_safe {d_safe} m"


# the file's claims on the QP arm (the paper controller's one-arm claims and the QP's own)
QP_MET = {
    "scenario1": {
        "Link-14 force mean within 10 ± 1 N over the last 5 s (noise on)",
        "Penetration below 5 mm",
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
        "Min obstacle distance >= d_safe - 1 mm (0.049 m)",
        "Penetration below 5 mm",
    },
}


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_qp_meets_the_files_claims(qp_runs: dict[str, dict], scenario: str) -> None:
    claims = build_claims(load_scenario(scenario))
    results = {r.claim: r for r in evaluate_claims(claims, {"qp": qp_runs[scenario]})}
    assert QP_MET[scenario] <= set(results), QP_MET[scenario] - set(results)
    for label in QP_MET[scenario]:
        assert results[label].met is True, results[label]
    # the failure count is reported (holds are asserted above), every claim is assessed
    assert "No QP failure (every level solved, none relaxed or held)" in results
    assert all(result.met is not None for result in results.values())
