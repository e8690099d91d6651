"""The composed paper controller (eq. 64) in closed loop: scenario 1's approach, made short.

The shipped scenario 1 file with its wrap compressed into 0.5-2.5 s and a 3.5 s run: the
links reach the truss, the first contact switches eq. (33) to (34), and link 14 settles on
the desired 10 N without exceeding the penetration bound.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hrsm.scenarios import packaged_scenario_path, run_scenario
from hrsm.sim import load_run


def _fast_approach(tmp_path: Path) -> Path:
    text = packaged_scenario_path("scenario1").read_text()
    text = text.replace("duration = 20.0", "duration = 3.5", 1)
    text = text.replace(
        "t0 = 0.0\nt1 = 3.0\njoints = [15, 16]", "t0 = 0.0\nt1 = 1.0\njoints = [15, 16]"
    )
    for joints in ("[6]", '"7-14"'):
        old = f"t0 = 1.0\nt1 = 8.0\njoints = {joints}"
        assert old in text, old
        text = text.replace(old, f"t0 = 0.5\nt1 = 2.5\njoints = {joints}")
    path = tmp_path / "fast_approach.toml"
    path.write_text(text)
    return path


def test_short_approach_is_stable_and_makes_contact(tmp_path: Path) -> None:
    outcome = run_scenario(
        _fast_approach(tmp_path), tmp_path / "run", progress=False, figures=False
    )
    assert outcome.status == "completed", outcome.failure
    log = load_run(tmp_path / "run").log
    time = log["time"]
    force = log["link_normal_force"][:, 13]
    assert log["ctrl_sec1_contact_active"][-1], "the first contact should have been declared"
    touching = np.flatnonzero(log["link_in_contact"][-1]) + 1
    assert 14 in touching and touching.size >= 3, f"links in contact at the end: {touching}"
    last = time >= 3.0
    assert abs(force[last].mean() - 10.0) < 2.0, f"link-14 force over 3-3.5 s: {force[last].mean()}"
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["max_penetration_m"] < 5e-3
    settled = time >= 3.0
    assert np.max(np.abs(log["tau_applied"][settled])) < 100.0, "settled torques stay moderate"
