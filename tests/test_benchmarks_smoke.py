"""The benchmark suite runs in --quick mode (a smoke test: no timing is asserted)."""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.__main__ import main


def test_quick_benchmarks_write_results(tmp_path: Path) -> None:
    summary = main(["--quick", "--out", str(tmp_path)])
    for name in ("summary.json", "dynamics.json", "qp.json", "README.md"):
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
