"""The gentle scenarios' claims, measured on their full runs against the hybrid arm.

`hrsm compare scenario1_gentle` and `scenario2_gentle` run each file's own two arms (its
[compare] table: the gentle law as written, and the hybrid law without impedance), 100 s of
simulated time in all, once per test session in two processes. Each file states only the
claims the study met on its condition (docs/gentle-contact.md); every one must hold, and be
reported in comparison.md with its numbers.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hrsm.analysis.claims import evaluate_claims
from hrsm.scenarios import build_claims, load_scenario

SCENARIOS = ("scenario1_gentle", "scenario2_gentle")


@pytest.fixture(scope="session")
def compared(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("gentle")
    processes = {
        name: subprocess.Popen(
            [sys.executable, "-m", "hrsm", "compare", name, "--quiet", "--out", str(root / name)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for name in SCENARIOS
    }
    for name, process in processes.items():
        _, stderr = process.communicate(timeout=1500)
        assert process.returncode == 0, f"hrsm compare {name} failed: {stderr[-2000:]}"
    return {name: root / name for name in processes}


def _metrics(folder: Path, arm: str) -> dict:
    return json.loads((folder / arm / "metrics.json").read_text())


@pytest.mark.parametrize("scenario", SCENARIOS)
def test_every_claim_of_the_gentle_files_holds_and_is_reported(
    compared: dict[str, Path], scenario: str
) -> None:
    runs = {arm: _metrics(compared[scenario], arm) for arm in ("gentle", "hybrid")}
    for arm, metrics in runs.items():
        assert metrics["status"] == "completed", (arm, metrics["failure"])
    claims = build_claims(load_scenario(scenario))
    results = evaluate_claims(claims, runs)
    assert len(results) == len(claims) >= 6
    comparison = (compared[scenario] / "comparison.md").read_text()
    for result in results:
        assert result.met is True, result
        assert result.evidence in comparison, result


def test_the_gentle_law_lowers_the_link_14_peak_and_holds_10_newtons(
    compared: dict[str, Path],
) -> None:
    gentle = _metrics(compared["scenario1_gentle"], "gentle")
    hybrid = _metrics(compared["scenario1_gentle"], "hybrid")
    assert gentle["peak_normal_force_N"] < hybrid["peak_normal_force_N"] / 3.0
    phase = gentle["force_phases"][-1]
    assert abs(phase["mean_N"] - 10.0) <= 1.0 and phase["rmse_N"] < 1.0
    with np.load(compared["scenario1_gentle"] / "gentle" / "log.npz") as log:
        rho, mass = log["ctrl_sec1_decoupling_ratio"], log["ctrl_sec1_effective_mass"]
    active = mass > 0.0  # logged once the force task runs
    assert active.any()
    assert np.all((mass[active] > 5.0) & (mass[active] < 40.0)), "Λ of link 14 [kg]"
    assert np.median(rho[active]) > 1.2, "the block projector leaves the arm coupled (ρ > 1)"
