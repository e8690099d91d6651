"""What the impedance study measured, held where it is cheap to hold (docs/impedance-study.md).

The full study (``hrsm study impedance``, both scenarios) found the tuned impedance of
``scenario1_tuned.toml`` to leave the training conditions' contacts as no impedance does
(objective 1.99985 against 2; at the truss 2 cm closer, link 14's peak 24.0 N in both arms,
6 transitions each): the first test replays that training condition up to just after its
first contact (6.45 s) with the tuned file, with and without impedance, on the same noise.

In scenario 2 it found the force law, not the impedance, to settle the grasp: position
control alone had 1.3-1.9x hybrid control's transitions and 1.7-3.4x its link-24 peak in
every condition, the paper's impedance the same as none. The second test holds that on the
nominal grasp's first 6 s (wrap closed at 5 s): measured 50 / 43 / 43 transitions and
16.3 / 7.8 / 7.8 N for position only / hybrid / hybrid + impedance, seed 1.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from hrsm.study import study_conditions
from hrsm.study.impedance import APPROACH
from hrsm.sweep import run_sweep


def test_the_tuned_impedance_leaves_a_training_contact_as_no_impedance_does(
    tmp_path: Path,
) -> None:
    closer = next(c for c in study_conditions("scenario1") if c.name == "normal_-2cm")
    spec = {
        "scenario": "scenario1_tuned",
        "duration": 7.0,
        "seeds": [1],
        "cases": [
            {"name": "tuned", "controller.impedance": True, **closer.overrides},
            {"name": "hybrid", "controller.impedance": False, **closer.overrides},
        ],
        "grid": {key: [value] for key, value in APPROACH["scenario1"].items()},
    }
    rows = {row["case"]: row for row in run_sweep(spec, tmp_path, executor="serial").rows}
    tuned, hybrid = rows["tuned"], rows["hybrid"]
    assert tuned["status"] == hybrid["status"] == "completed"
    assert hybrid["force_link_first_contact_s"] == pytest.approx(6.45, abs=0.05)
    assert hybrid["peak_normal_force_N"] > 15.0, "the first contact is in the window"
    assert tuned["peak_normal_force_N"] == pytest.approx(hybrid["peak_normal_force_N"], rel=0.02)
    assert abs(tuned["contact_transitions"] - hybrid["contact_transitions"]) <= 1


def test_in_scenario_2_the_force_law_settles_the_grasp_and_the_impedance_changes_nothing(
    tmp_path: Path,
) -> None:
    spec = {
        "scenario": "scenario2",
        "duration": 6.0,
        "seeds": [1],
        "cases": [
            {"name": "position_only", "controller.force_control": False},
            {"name": "hybrid", "controller.impedance": False},
            {"name": "impedance", "controller.impedance": True},
        ],
        "grid": {key: [value] for key, value in APPROACH["scenario2"].items()},
    }
    rows = {row["case"]: row for row in run_sweep(spec, tmp_path, executor="serial").rows}
    position_only, hybrid, impedance = rows["position_only"], rows["hybrid"], rows["impedance"]
    assert {row["status"] for row in rows.values()} == {"completed"}
    assert hybrid["peak_normal_force_N"] > 3.0, "link 24 pressed on the object"
    assert hybrid["peak_normal_force_N"] < 0.75 * position_only["peak_normal_force_N"]
    assert hybrid["contact_transitions"] < position_only["contact_transitions"]
    assert impedance["peak_normal_force_N"] == pytest.approx(
        hybrid["peak_normal_force_N"], rel=0.02
    )
    assert abs(impedance["contact_transitions"] - hybrid["contact_transitions"]) <= 2
