"""The benchmark suite runs in --quick mode (a smoke test: no timing is asserted)."""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.__main__ import main


def test_quick_benchmarks_write_results(tmp_path: Path) -> None:
    summary = main(["--quick", "--out", str(tmp_path)])
    for name in ("summary.json", "dynamics.json", "qp.json", "accuracy.json", "README.md"):
        assert (tmp_path / name).exists(), f"{name} was not written"
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["machine"]["cores"] >= 1
    assert summary["pinocchio_over_kane_speedup"] > 1.0, "Pinocchio should beat plain numpy"
    for key in (
        "physics_step_us",
        "physics_step_over_mujoco_implicitfast",
        "contact_scaling_exponent",
        "qp_cascade_tick_us",
        "qp_over_paper_tick",
        "realtime_factor_at_equal_accuracy",
    ):
        assert key in written
    assert written["qp_cascade_tick_us"] > 0.0 and written["qp_over_paper_tick"] > 0.0
    qp = json.loads((tmp_path / "qp.json").read_text())
    for name in ("scenario1", "scenario2"):
        assert {"paper", "cascade", "weighted"} <= set(qp["qp_tick"][name])
        levels = qp["level_warm_cold"][name]
        assert levels and all({"warm", "cold"} <= set(entry) for entry in levels.values())
        for entry in qp["solver_comparison"][name].values():
            assert "proxsuite persistent (warm)" in entry["solvers"]
    assert "## QP" in (tmp_path / "README.md").read_text()
    assert "hrsm/rk4" in written["realtime_factor_at_equal_accuracy"]
    assert "## Real-time factor at equal contact accuracy" in (tmp_path / "README.md").read_text()
    assert (tmp_path / "accuracy.png").stat().st_size > 1000


def test_integrator_study_measures_errors_and_plots(tmp_path: Path) -> None:
    """A short impact (the first bounce) through the study: finite errors, one plot."""
    from benchmarks.bench_integrators import impact_case, plot, study
    from hrsm.sim import INTEGRATORS

    results = {"impact": study(impact_case(0.2), (1e-3,), 5e-4)}
    assert results["impact"]["reference"]["impulse_Ns"] > 0.0, "the capsule should hit"
    runs = results["impact"]["runs"]
    assert {run["integrator"] for run in runs} == set(INTEGRATORS)
    for run in runs:
        if run["status"] == "completed":
            assert 0.0 <= run["impulse_error"] < 1.0 and run["q_final_error_rad"] >= 0.0
    plot(results, tmp_path / "integrators.png")
    assert (tmp_path / "integrators.png").stat().st_size > 1000


def test_accuracy_case_is_posed_identically_in_hrsm_and_mujoco() -> None:
    """Same arm, truss, state and PD: both simulators touch the truss at the same step."""
    from benchmarks.bench_accuracy import hrsm_run, mujoco_run
    from benchmarks.bench_integrators import impact_setup

    setup = impact_setup()
    ours = hrsm_run(setup, "rk4", 1e-3, 0.2)
    theirs = mujoco_run(setup, "RK4", 1e-3, 0.2)
    assert ours["status"] == theirs["status"] == "completed"
    # free flight until the capsule reaches the truss 2 cm away: the same dynamics and PD
    assert ours["contact_onset_s"] is not None and theirs["contact_onset_s"] is not None
    assert abs(ours["contact_onset_s"] - theirs["contact_onset_s"]) <= 1e-3 + 1e-12
    assert ours["impulse_Ns"] > 0.0 and theirs["impulse_Ns"] > 0.0
    timed = mujoco_run(setup, "IMPLICITFAST", 1e-3, 0.05, measure=False)
    assert timed["realtime_factor"] > 0.0 and "impulse_Ns" not in timed


def test_accuracy_needed_step_requires_every_finer_step_to_pass() -> None:
    """A coarse step that passes by luck after a failing finer one is not the step needed."""
    from benchmarks.bench_accuracy import needed_step

    tolerance = {"impulse_error": 0.01}

    def run(dt: float, error: float) -> dict:
        return {"dt": dt, "status": "completed", "impulse_error": error}

    runs = [run(1e-4, 1e-3), run(2e-4, 5e-3), run(4e-4, 2e-2), run(8e-4, 1e-3)]
    assert needed_step(runs, tolerance) == 2e-4
    assert needed_step([run(1e-4, 0.5)], tolerance) is None
    diverged = {"dt": 1e-4, "status": "diverged"}
    assert needed_step([diverged, run(2e-4, 1e-3)], tolerance) is None
