"""What the impedance study measured, held where it is cheap to hold (docs/impedance-study.md).

The study (``hrsm study impedance --preset reduced``) found the tuned impedance of
``scenario1_tuned.toml`` to leave the training conditions' contacts as no impedance does
(objective 1.9999 against 2; at the truss 2 cm closer, link 14's peak 23.5 N in both arms,
6 transitions each): the test replays that training condition up to just after its first
contact (6.45 s) with the tuned file, with and without impedance, on the same noise.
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
