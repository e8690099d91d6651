"""The benchmark suite runs in --quick mode (a smoke test: no timing is asserted)."""

from __future__ import annotations

import json
from pathlib import Path

from benchmarks.__main__ import main


def test_quick_benchmarks_write_results(tmp_path: Path) -> None:
    summary = main(["--quick", "--out", str(tmp_path)])
    for name in ("summary.json", "dynamics.json", "README.md"):
        assert (tmp_path / name).exists(), f"{name} was not written"
    written = json.loads((tmp_path / "summary.json").read_text())
    assert written["machine"]["cores"] >= 1
    assert summary["pinocchio_over_kane_speedup"] > 1.0, "Pinocchio should beat plain numpy"
    for key in ("physics_step_us", "contact_scaling_exponent", "qp_cascade_tick_us"):
        assert key in written
