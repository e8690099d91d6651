"""``hrsm study impedance``: three arms × offsets × seeds through the sweep, one table."""

from __future__ import annotations

import csv
import math
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hrsm.cli import app
from hrsm.errors import InvalidParameterError
from hrsm.study import ARMS, ImpedanceStudy, interval95, run_impedance_study
from hrsm.study.impedance import TRUSS_NORMAL


def test_interval95_is_students_t() -> None:
    mean, low, high, n = interval95([1.0, 2.0, 3.0])
    half = 4.302652729911275 / math.sqrt(3.0)  # t_0.975(2) · s / √n, s = 1
    assert (mean, n) == (2.0, 3)
    assert math.isclose(low, 2.0 - half) and math.isclose(high, 2.0 + half)
    assert interval95([5.0])[:1] == (5.0,) and math.isnan(interval95([5.0])[1])
    assert interval95([])[3] == 0


def test_study_rejects_what_it_cannot_run() -> None:
    with pytest.raises(InvalidParameterError, match=r"study\.arms"):
        ImpedanceStudy(arms=("impedance", "magic"))
    with pytest.raises(InvalidParameterError, match=r"study\.seeds"):
        ImpedanceStudy(seeds=(1,))


def test_a_small_study_runs_every_arm_and_writes_the_table(tmp_path: Path) -> None:
    study = ImpedanceStudy(offsets=(0.0, 0.02), seeds=(1, 2), duration=0.05)
    cells, path = run_impedance_study(tmp_path, study, executor="serial", progress=False)
    assert [(c.arm, c.offset) for c in cells] == [
        (arm, offset) for arm in ARMS for offset in (0.0, 0.02)
    ]
    assert all(c.statuses == ("completed", "completed") for c in cells)
    assert all(c.values["max_penetration_m"][3] == 2 for c in cells), "two seeds per cell"
    text = path.read_text(encoding="utf-8")
    assert text.count("\n| position_only |") == 2 and "| impedance | +2.0 |" in text
    with open(tmp_path / "cells.csv", newline="", encoding="utf-8") as handle:
        assert len(list(csv.DictReader(handle))) == 6
    position_only = tomllib.loads((tmp_path / "scenarios" / "position_only.toml").read_text())
    assert position_only["controller"]["force_control"] is False
    hybrid = tomllib.loads((tmp_path / "scenarios" / "hybrid.toml").read_text())
    assert hybrid["controller"]["impedance"] is False
    assert hybrid["controller"].get("force_control", True)
    centres = sorted(
        tuple(tomllib.loads(p.read_text())["obstacles"][0]["center"])
        for p in (tmp_path / "impedance" / "points").glob("*/scenario.toml")
    )
    moved = np.asarray(centres[0]) - np.asarray(centres[-1])
    assert np.isclose(np.linalg.norm(moved), 0.02) and np.isclose(
        abs(moved @ np.asarray(TRUSS_NORMAL)), 0.02
    ), "the offset is not 2 cm along link 14's planned normal"
    again, _ = run_impedance_study(tmp_path, study, executor="serial", progress=False)
    assert again == cells, "a finished study must resume to the same cells"


def test_cli_refuses_contradictory_executor_options(tmp_path: Path) -> None:
    result = CliRunner().invoke(
        app, ["study", "impedance", "--serial", "--scheduler", "tcp://127.0.0.1:1", "--quick"]
    )
    assert result.exit_code == 2
    assert "hrsm study impedance" in result.output
