"""The CLI contract of `hrsm run` and `hrsm compare` on short runs: exit codes, files, keys."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

METRIC_KEYS = {
    "contact_transitions",
    "peak_normal_force_N",
    "force_phases",
    "ee_position_rmse_m",
    "ee_velocity_rmse_mps",
    "object_position_error_final_m",
    "object_position_error_max_m",
    "grip_contact_fraction",
    "min_obstacle_distance_m",
    "min_self_distance_m",
    "max_penetration_m",
    "base_attitude_max_deg",
    "wall_time_s",
    "realtime_factor",
}


def _hrsm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hrsm", *args], capture_output=True, text=True, timeout=600
    )


@pytest.mark.parametrize("scenario", ["scenario1", "scenario2"])
def test_run_writes_every_output(tmp_path: Path, scenario: str) -> None:
    out = tmp_path / scenario
    result = _hrsm("run", scenario, "--duration", "0.3", "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr
    for name in ("log.npz", "run.json", "metrics.json", "report.md"):
        assert (out / name).exists(), f"{name} missing"
    metrics = json.loads((out / "metrics.json").read_text())
    assert set(metrics) >= METRIC_KEYS, METRIC_KEYS - set(metrics)
    assert metrics["status"] == "completed" and metrics["realtime_factor"] > 0
    with np.load(out / "log.npz", allow_pickle=False) as log:
        assert log["time"][-1] == pytest.approx(0.3, abs=1e-9)
    info = json.loads((out / "run.json").read_text())
    assert info["description"]["scenario"] == scenario
    assert info["description"]["scenario_file"]["name"] == scenario
    report = (out / "report.md").read_text()
    assert "Modelling choices" in report and "contact_transitions" in report
    assert list((out / "figures").glob("*.png")), "no figure written"


def test_no_impedance_flag_and_seed(tmp_path: Path) -> None:
    out = tmp_path / "run"
    result = _hrsm(
        "run",
        "scenario1",
        "--no-impedance",
        "--seed",
        "7",
        "--duration",
        "0.2",
        "--quiet",
        "--out",
        str(out),
    )
    assert result.returncode == 0, result.stderr
    metrics = json.loads((out / "metrics.json").read_text())
    info = json.loads((out / "run.json").read_text())
    assert metrics["impedance"] is False and info["seed"] == 7


def test_compare_writes_both_runs_and_the_comparison(tmp_path: Path) -> None:
    result = _hrsm("compare", "scenario1", "--duration", "0.2", "--quiet", "--out", str(tmp_path))
    assert result.returncode == 0, result.stderr
    for sub in ("impedance", "no_impedance"):
        assert (tmp_path / sub / "metrics.json").exists()
    comparison = (tmp_path / "comparison.md").read_text()
    assert "(a) without impedance" in comparison and "(b) with impedance" in comparison
    # the file's claims, checked on the two arms, with the paper's figure they come from
    assert "| At most half the contact transitions with impedance |" in comparison
    assert "| Fig. 10 |" in comparison


def test_unknown_scenario_and_controller(tmp_path: Path) -> None:
    result = _hrsm("run", "scenario9", "--quiet", "--out", str(tmp_path))
    assert result.returncode == 2 and "scenario9" in result.stderr
    assert "Traceback" not in result.stderr
    result = _hrsm("run", "scenario1", "--controller", "magic", "--quiet", "--out", str(tmp_path))
    assert result.returncode == 2 and "--controller" in result.stderr


def test_compare_controllers_writes_paper_and_qp_runs(tmp_path: Path) -> None:
    result = _hrsm(
        "compare",
        "scenario2",
        "--controllers",
        "--duration",
        "0.2",
        "--quiet",
        "--out",
        str(tmp_path),
    )
    assert result.returncode == 0, result.stderr
    paper = json.loads((tmp_path / "paper" / "metrics.json").read_text())
    qp = json.loads((tmp_path / "qp" / "metrics.json").read_text())
    assert paper["controller"] == "paper" and "qp_failures" not in paper
    assert qp["controller"] == "qp" and qp["qp_failures"] == 0 and qp["qp_holds"] == 0
    # each controller's summary() under its kind: the paper controller's latches
    assert isinstance(paper["paper_arm_contact_latched"], bool)
    assert paper["paper_object_grip_link"] is None  # transport starts at 12 s
    assert qp["qp_warm_retries"] >= 0 and isinstance(qp["qp_events"], list)
    assert set(qp) >= METRIC_KEYS, METRIC_KEYS - set(qp)
    comparison = (tmp_path / "comparison.md").read_text()
    assert "(a) paper controller" in comparison and "(b) task-priority QP" in comparison
    assert "No QP failure" in comparison
    with np.load(tmp_path / "qp" / "log.npz", allow_pickle=False) as log:
        assert log["ctrl_qp_status"].shape[1] == 2  # two levels in scenario2.toml


@pytest.mark.parametrize(
    ("arguments", "command"),
    [([], "make bench"), (["--quick", "--out", "b"], "python -m benchmarks --quick --out b")],
)
def test_bench_names_the_command_that_runs_the_suite(arguments: list[str], command: str) -> None:
    """The suite is not in the package: ``hrsm bench`` prints the command and runs nothing."""
    from typer.testing import CliRunner

    from hrsm.cli import app

    before = list(sys.path)
    result = CliRunner().invoke(app, ["bench", *arguments])
    assert result.exit_code == 2, result.output
    assert f"`{command}`" in result.output
    assert sys.path == before
