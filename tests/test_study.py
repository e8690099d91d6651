"""``hrsm study impedance``: arms × conditions × seeds, the tuned arm, verdicts, report."""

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
from hrsm.scenarios.loader import packaged_scenario_path
from hrsm.study import (
    ARMS,
    ImpedanceStudy,
    StudyCell,
    interval95,
    mean_metrics,
    planned_contact_normal,
    report_impedance_study,
    run_impedance_study,
    study_conditions,
)
from hrsm.study.report import verdicts


def test_interval95_is_students_t() -> None:
    mean, low, high, n = interval95([1.0, 2.0, 3.0])
    half = 4.302652729911275 / math.sqrt(3.0)  # t_0.975(2) · s / √n, s = 1
    assert (mean, n) == (2.0, 3)
    assert math.isclose(low, 2.0 - half) and math.isclose(high, 2.0 + half)
    assert interval95([5.0])[:1] == (5.0,) and math.isnan(interval95([5.0])[1])
    assert interval95([])[3] == 0


def test_mean_metrics_averages_leaves_and_lists() -> None:
    runs = [
        {"a": 1.0, "b": None, "p": [{"m": 2.0}], "s": "completed", "flag": True},
        {"a": 3.0, "b": 4.0, "p": [{"m": 4.0}, {"m": 10.0}], "s": "completed", "flag": False},
    ]
    assert mean_metrics(runs) == {
        "a": 2.0,
        "b": 4.0,
        "p": [{"m": 3.0}, {"m": 10.0}],
        "s": "completed",
        "flag": True,
    }
    assert mean_metrics([]) == {}


def _segment_midpoint_distance(scenario: str, link: int, centre: np.ndarray, t: float) -> float:
    """Distance of ``link``'s planned midpoint from a cylinder axis through ``centre`` (z)."""
    from hrsm.scenarios.builder import build_scenario
    from hrsm.scenarios.context import BuildContext
    from hrsm.scenarios.loader import load_scenario
    from hrsm.scenarios.references import build_joint_motion

    file = load_scenario(packaged_scenario_path(scenario))
    setup = build_scenario(file, scenario)
    robot = setup.world.robot
    angles = np.zeros(robot.n_links)
    for joint, degrees in file.initial.joint_angles_deg.items():
        angles[int(joint) - 1] = math.radians(degrees)
    planned = (
        build_joint_motion(BuildContext(scenario), file.reference, angles).evaluate(t).position
    )
    transforms = robot.link_transforms_world(robot.configuration(planned))
    midpoint = 0.5 * (transforms[link - 1].translation + transforms[link].translation)
    return float(np.linalg.norm((midpoint - centre)[:2]))


def test_normal_offsets_move_the_truss_that_far_from_link_14s_plan() -> None:
    data = tomllib.loads(packaged_scenario_path("scenario1").read_text(encoding="utf-8"))
    centre = np.asarray(data["obstacles"][0]["center"], dtype=float)
    nominal = _segment_midpoint_distance("scenario1", 14, centre, 8.0)
    by_name = {c.name: c for c in study_conditions("scenario1")}
    for name, offset in (("normal_+2cm", 0.02), ("normal_-2cm", -0.02), ("normal_+5cm", 0.05)):
        moved = np.asarray(by_name[name].overrides["obstacles[0].center"], dtype=float)
        distance = _segment_midpoint_distance("scenario1", 14, moved, 8.0)
        assert distance - nominal == pytest.approx(offset, abs=1e-9), name
    tangent = np.asarray(by_name["tangent_+2cm"].overrides["obstacles[0].center"], dtype=float)
    assert np.linalg.norm(tangent - centre) == pytest.approx(0.02, abs=1e-12)
    normal = planned_contact_normal("scenario1", 14, "truss", 8.0)
    assert (tangent - centre) @ normal == pytest.approx(0.0, abs=1e-12)
    assert {c.name for c in study_conditions("scenario1") if c.training} == {
        "nominal",
        "normal_-2cm",
        "normal_+2cm",
    }
    wrap = by_name["wrap_2s"].overrides
    assert wrap["reference.bumps[1].t1"] == wrap["reference.bumps[2].t1"] == 3.0


def test_scenario2_object_offsets_are_along_link_24s_planned_normal() -> None:
    data = tomllib.loads(packaged_scenario_path("scenario2").read_text(encoding="utf-8"))
    centre = np.asarray(data["object"]["center"], dtype=float)
    normal = planned_contact_normal("scenario2", 24, "object", 5.0)
    assert np.linalg.norm(normal) == pytest.approx(1.0) and normal[2] == pytest.approx(0.0)
    by_name = {c.name: c for c in study_conditions("scenario2")}
    moved = np.asarray(by_name["object_+2cm"].overrides["object.center"], dtype=float)
    assert moved - centre == pytest.approx(-0.02 * normal, abs=1e-12)
    assert by_name["mass_130pct"].overrides == {"object.mass": 130.0}


def test_study_rejects_what_it_cannot_run() -> None:
    with pytest.raises(InvalidParameterError, match=r"study\.arms"):
        ImpedanceStudy(arms=("impedance", "magic"))
    with pytest.raises(InvalidParameterError, match=r"study\.seeds"):
        ImpedanceStudy(seeds=(1,))
    with pytest.raises(InvalidParameterError, match=r"study\.headline_seeds"):
        ImpedanceStudy(seeds=(1, 2), headline_seeds=(2, 3))
    with pytest.raises(InvalidParameterError, match=r"study\.conditions"):
        ImpedanceStudy(conditions=("normal_+2cm",))
    with pytest.raises(InvalidParameterError, match=r"study\.scenario"):
        ImpedanceStudy(scenario="scenario3")


def _cell(arm: str, condition: object, runs: list[dict]) -> StudyCell:
    return StudyCell(
        arm, condition, {}, ("completed",) * len(runs), mean_metrics(runs), tuple(runs)
    )


def _metrics(transitions: int, peak: float, mean: float) -> dict:
    return {
        "contact_transitions": transitions,
        "peak_normal_force_N": peak,
        "force_phases": [{"target_N": 10.0, "mean_N": mean}],
        "ee_position_rmse_m": 0.1,
        "ee_velocity_rmse_mps": 0.01,
        "max_penetration_m": 0.001,
    }


def test_verdicts_judge_the_cell_means_and_count_the_paired_seeds() -> None:
    study = ImpedanceStudy(conditions=("nominal",), seeds=(1, 2), headline_seeds=())
    nominal = study.chosen_conditions()[0]
    cells = [
        _cell("hybrid", nominal, [_metrics(14, 60.0, 10.0), _metrics(14, 30.0, 10.0)]),
        # peaks 15 and 12: mean 13.5 vs 45 (ratio 0.3, met), per seed 0.25 (met), 0.4 (not)
        _cell("impedance", nominal, [_metrics(6, 15.0, 10.2), _metrics(8, 12.0, 10.4)]),
    ]
    rows = {(r.claim, r.arm): r for r in verdicts(study, cells)}
    peak = rows[("At most a third of the unfiltered peak force with impedance", "impedance")]
    assert peak.met is True and (peak.seeds_met, peak.seeds) == (1, 2)
    assert "13.5 N vs 45.0 N" in peak.evidence
    transitions = rows[("At most half the contact transitions with impedance", "impedance")]
    assert transitions.met is True and (transitions.seeds_met, transitions.seeds) == (1, 2)
    force = rows[("Link-14 force mean within 10 ± 1 N over the last 5 s (noise on)", "impedance")]
    assert force.met is True
    assert not any(r.arm == "tuned" for r in rows.values())  # not run: no verdict


def test_the_quick_study_runs_every_step_and_resumes(tmp_path: Path) -> None:
    study = ImpedanceStudy.quick()
    result = run_impedance_study(tmp_path, study, executor="serial", progress=False)
    assert [(c.arm, c.condition.name) for c in result.cells] == [
        (arm, name) for arm in ARMS for name in ("nominal", "normal_+2cm")
    ]
    by = {(c.arm, c.condition.name): c for c in result.cells}
    assert by[("position_only", "nominal")].statuses == ("completed",) * 2  # seed-free arm
    assert by[("hybrid", "nominal")].statuses == ("completed",) * 3  # + the headline seed
    assert by[("hybrid", "normal_+2cm")].statuses == ("completed",) * 2
    spec = tomllib.loads((tmp_path / "tune" / "spec.toml").read_text(encoding="utf-8"))
    assert [case["name"] for case in spec["cases"]] == ["nominal", "normal_+2cm"]
    assert spec["baseline"] == {"controller.impedance": False}
    assert (tmp_path / "tune" / "trials.csv").exists()
    assert set(result.tuned) == {
        "controller.segments[0].impedance.inertia",
        "controller.segments[0].impedance.damping",
    }
    tuned = tomllib.loads((tmp_path / "scenarios" / "tuned.toml").read_text(encoding="utf-8"))
    impedance = tuned["controller"]["segments"][0]["impedance"]
    assert impedance["inertia"] == result.tuned["controller.segments[0].impedance.inertia"]
    position_only = tomllib.loads((tmp_path / "scenarios" / "position_only.toml").read_text())
    assert position_only["controller"]["force_control"] is False
    gentle = tomllib.loads((tmp_path / "scenarios" / "gentle.toml").read_text())
    force_segment = gentle["controller"]["segments"][0]
    assert force_segment["force"]["law"] == "target_impedance"
    assert force_segment["skin"] == {"links": "6-15", "damping": 300.0, "sensing": "contact"}
    proximity = tomllib.loads((tmp_path / "scenarios" / "gentle_proximity.toml").read_text())
    assert proximity["controller"]["segments"][0]["skin"]["sensing"] == "proximity"
    text = result.report.read_text(encoding="utf-8")
    assert "## The paper's claims" in text and "Fig. 11" in text and "## Tuning (arm d)" in text
    with open(tmp_path / "cells.csv", newline="", encoding="utf-8") as handle:
        assert len(list(csv.DictReader(handle))) == 2 * len(ARMS)
    assert (tmp_path / "figures" / "scenario1_normal.png").stat().st_size > 1000
    again = run_impedance_study(tmp_path, study, executor="serial", progress=False)
    assert again.cells == result.cells, "a finished study must resume to the same cells"

    # --report-only rewrites the report from the runs alone: the same cells and text
    result.report.unlink()
    rewritten = report_impedance_study(tmp_path, study)
    assert rewritten.cells == result.cells and rewritten.tuned == result.tuned
    assert rewritten.report.read_text(encoding="utf-8") == text

    # a folder whose plan files no longer match this code is refused, and left as it was
    hybrid = tmp_path / "scenarios" / "hybrid.toml"
    edited = hybrid.read_text(encoding="utf-8") + "# made by other code\n"
    hybrid.write_text(edited, encoding="utf-8")
    with pytest.raises(InvalidParameterError, match="--report-only"):
        run_impedance_study(tmp_path, study, executor="serial", progress=False)
    assert hybrid.read_text(encoding="utf-8") == edited
    assert report_impedance_study(tmp_path, study).cells == result.cells


def test_report_only_refuses_a_folder_without_the_runs(tmp_path: Path) -> None:
    with pytest.raises(InvalidParameterError, match=r"position_only/grid/results\.csv"):
        report_impedance_study(tmp_path, ImpedanceStudy.quick())


def test_cli_refuses_contradictory_options(tmp_path: Path) -> None:
    runner = CliRunner()
    result = runner.invoke(
        app, ["study", "impedance", "--serial", "--scheduler", "tcp://127.0.0.1:1", "--quick"]
    )
    assert result.exit_code == 2
    assert "hrsm study impedance" in result.output
    result = runner.invoke(app, ["study", "impedance", "--preset", "huge", "--serial"])
    assert result.exit_code == 2 and "--preset" in result.output
    result = runner.invoke(app, ["study", "impedance", "--scenario", "s3", "--quick"])
    assert result.exit_code == 2 and "--scenario" in result.output


def test_the_tuned_scenario_differs_from_the_shipped_one_only_in_the_tuned_keys() -> None:
    from hrsm.study.tuning import SPACE, tuned_scenario_text
    from hrsm.sweep import apply_overrides

    params = dict(zip(SPACE, (12.5, 345.0), strict=True))
    text = tuned_scenario_text("scenario1", params, "Tuned by the study\nsecond line")
    shipped = tomllib.loads(packaged_scenario_path("scenario1").read_text(encoding="utf-8"))
    tuned = tomllib.loads(text)
    assert tuned["name"] == "scenario1_tuned" and text.startswith("# Tuned by the study\n")
    expected = apply_overrides(shipped, params)
    for data in (tuned, expected):
        data.pop("name"), data.pop("description")
    assert tuned == expected
    assert tuned["controller"]["segments"][1].get("impedance") is None  # sec2 untouched
    with pytest.raises(InvalidParameterError, match="params"):
        tuned_scenario_text("scenario1", {"controller.segments[0].kp": 3.0}, "x")
