"""hrsm sweep on the serial executor: keys, expansion, seeds, validation, resume, results."""

from __future__ import annotations

import csv
import importlib.util
import json
import pickle
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hrsm.cli import app
from hrsm.errors import ScenarioError
from hrsm.scenarios.loader import packaged_scenario_path
from hrsm.sweep import (
    PointTask,
    SpecError,
    SweepFolderError,
    apply_overrides,
    expand,
    flatten,
    format_key,
    parse_key,
    parse_spec,
    plan_sweep,
    run_sweep,
)
from hrsm.sweep.aggregate import FIXED_COLUMNS, TIMING_COLUMNS
from hrsm.sweep.spec import derived_seed

RUNNER = CliRunner()
SCENARIO1 = tomllib.loads(packaged_scenario_path("scenario1").read_text(encoding="utf-8"))


def _spec(**extra: object) -> dict:
    spec = {"scenario": "scenario1", "duration": 0.05}
    spec.update(extra)
    return spec


def _write_spec(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _metrics(out: Path, point: str) -> dict:
    return json.loads((out / "points" / point / "metrics.json").read_text(encoding="utf-8"))


# dotted keys


@pytest.mark.parametrize(
    ("key", "path"),
    [
        ("object.mass", ("object", "mass")),
        ("obstacles[0].center[2]", ("obstacles", 0, "center", 2)),
        (
            "controller.segments[0].impedance.damping",
            ("controller", "segments", 0, "impedance", "damping"),
        ),
        ("initial.joint_angles_deg.6", ("initial", "joint_angles_deg", "6")),
    ],
)
def test_keys_parse_and_print_as_the_loader_does(key: str, path: tuple) -> None:
    assert parse_key(key) == path
    assert format_key(path) == key


@pytest.mark.parametrize("key", ["", "a..b", ".a", "a.", "a[x]", "a[0", "a b", "[0]"])
def test_malformed_keys_are_refused(key: str) -> None:
    with pytest.raises(ScenarioError, match="not a scenario key"):
        parse_key(key)


def test_overrides_set_list_items_and_leave_the_input_alone() -> None:
    data = apply_overrides(
        SCENARIO1,
        {"obstacles[0].center[0]": -0.29, "controller.segments[0].impedance.damping": 500.0},
    )
    assert data["obstacles"][0]["center"] == [-0.29, 1.7, 0.0]
    assert data["controller"]["segments"][0]["impedance"]["damping"] == 500.0
    assert SCENARIO1["obstacles"][0]["center"][0] == -0.3


@pytest.mark.parametrize(
    ("key", "named", "problem"),
    [
        ("obstacles[3].radius", "obstacles[3]", "no item 3: the list has 1"),
        ("controller.segments[1].impedance.damping", "controller.segments[1].impedance", "no"),
        ("object.mass", "object.mass", "no such table"),
        ("simulation.duration[0]", "simulation.duration[0]", "is not a list"),
    ],
)
def test_overrides_through_missing_tables_name_the_key(key: str, named: str, problem: str) -> None:
    with pytest.raises(ScenarioError, match=problem) as caught:
        apply_overrides(SCENARIO1, {key: 1.0})
    assert caught.value.key == (named if key != "object.mass" else "object")


# expansion and seeds


def test_grid_is_a_product_with_the_first_key_slowest() -> None:
    spec = parse_spec(
        _spec(
            grid={
                "controller.impedance": [True, False],
                "controller.segments[0].impedance.damping": [500.0, 1000.0, 2000.0],
            }
        )
    )
    plan = expand(spec)
    values = [tuple(p.overrides.values()) for p in plan.points]
    assert values == [(b, d) for b in (True, False) for d in (500.0, 1000.0, 2000.0)]
    assert [p.id for p in plan.points] == [f"{i:04d}" for i in range(6)]
    assert [p.seed for p in plan.points] == [derived_seed(1, i) for i in range(6)]  # file seed 1
    point = tomllib.loads(plan.points[4].scenario_toml)
    assert point["controller"]["impedance"] is False
    assert point["controller"]["segments"][0]["impedance"]["damping"] == 1000.0
    assert point["simulation"]["duration"] == 0.05
    assert point["simulation"]["seed"] == plan.points[4].seed


def test_derived_seeds_follow_seed_sequence_and_the_spec_seed() -> None:
    expected = int(np.random.SeedSequence([7, 3]).generate_state(1)[0])
    assert derived_seed(7, 3) == expected
    plan = expand(parse_spec(_spec(seed=7, grid={"controller.impedance": [True, False]})))
    assert [p.seed for p in plan.points] == [derived_seed(7, 0), derived_seed(7, 1)]
    assert len({derived_seed(7, i) for i in range(100)}) == 100


def test_listed_seeds_run_every_point_once_per_seed() -> None:
    plan = expand(parse_spec(_spec(seeds=[5, 9], grid={"controller.impedance": [True, False]})))
    assert [(p.overrides["controller.impedance"], p.seed) for p in plan.points] == [
        (True, 5),
        (True, 9),
        (False, 5),
        (False, 9),
    ]


def test_random_draws_are_seeded_and_shared_by_every_grid_combination() -> None:
    random = {
        "n": 3,
        "seed": 3,
        "obstacles[0].center[0]": {"dist": "uniform", "low": -0.32, "high": -0.28},
        "controller.segments[0].kp": {"dist": "normal", "mean": 10.0, "std": 1.0},
    }
    spec = parse_spec(_spec(grid={"controller.impedance": [True, False]}, random=random))
    plan = expand(spec)
    assert len(plan.points) == 6
    rng = np.random.default_rng(3)
    centers = rng.uniform(-0.32, -0.28, 3)
    gains = rng.normal(10.0, 1.0, 3)
    for k, point in enumerate(plan.points):
        assert point.overrides["obstacles[0].center[0]"] == centers[k % 3]
        assert point.overrides["controller.segments[0].kp"] == gains[k % 3]
    assert [p.record() for p in expand(spec).points] == [p.record() for p in plan.points]
    assert spec.swept_keys == (
        "controller.impedance",
        "obstacles[0].center[0]",
        "controller.segments[0].kp",
    )


def test_cases_are_the_outermost_loop_and_set_their_keys() -> None:
    cases = [
        {"name": "nominal"},
        {"name": "moved", "obstacles[0].center": [-0.29, 1.68, 0.0], "reference.bumps[2].t1": 5.0},
    ]
    spec = parse_spec(
        _spec(seeds=[1, 2], grid={"controller.impedance": [True, False]}, cases=cases)
    )
    assert spec.swept_keys == ("case", "controller.impedance")
    plan = expand(spec)
    assert [(p.case, p.overrides.get("controller.impedance"), p.seed) for p in plan.points] == [
        (case, flag, seed)
        for case in ("nominal", "moved")
        for flag in (True, False)
        for seed in (1, 2)
    ]
    moved = tomllib.loads(plan.points[5].scenario_toml)
    assert moved["obstacles"][0]["center"] == [-0.29, 1.68, 0.0]
    assert moved["reference"]["bumps"][2]["t1"] == 5.0
    nominal = tomllib.loads(plan.points[0].scenario_toml)
    assert nominal["obstacles"][0]["center"] == SCENARIO1["obstacles"][0]["center"]
    assert plan.points[5].record()["case"] == "moved"
    assert plan.points[5].columns()["case"] == "moved"
    assert "case" not in expand(parse_spec(_spec())).points[0].record()
    derived = expand(parse_spec(_spec(cases=cases, grid={"controller.impedance": [True, False]})))
    seeds = [p.seed for p in derived.points]
    assert seeds[:2] == seeds[2:] == [derived_seed(1, 0), derived_seed(1, 1)]  # common numbers


@pytest.mark.parametrize(
    ("cases", "key"),
    [
        ({"name": "x"}, "cases"),
        ([], "cases"),
        ([{"obstacles[0].radius": 0.2}], "cases[0].name"),
        ([{"name": "a"}, {"name": "a"}], "cases[1].name"),
        ([{"name": "a", "controller.impedance": False}], "cases[0].controller.impedance"),
        ([{"name": "a", "simulation.seed": 3}], "cases[0].simulation.seed"),
        ([{"name": "a", "simulation.duration": 3.0}], "cases[0].simulation.duration"),
    ],
)
def test_bad_cases_name_the_key(cases: object, key: str) -> None:
    with pytest.raises(SpecError) as caught:
        parse_spec(_spec(grid={"controller.impedance": [True]}, cases=cases))
    assert caught.value.key == key


def test_a_case_with_a_bad_value_names_its_key() -> None:
    cases = [{"name": "thin", "obstacles[0].radius": -0.1}]
    with pytest.raises(ScenarioError) as caught:
        plan_sweep(_spec(cases=cases))
    assert caught.value.key == "obstacles[0].radius"


def test_cases_give_results_a_case_column(tmp_path: Path) -> None:
    spec = _spec(duration=0.02, cases=[{"name": "a"}, {"name": "b", "obstacles[0].radius": 0.24}])
    result = run_sweep(spec, tmp_path / "out", executor="serial", progress=False)
    assert [row["case"] for row in result.rows] == ["a", "b"]
    header = (tmp_path / "out" / "results.csv").read_text().splitlines()[0].split(",")
    assert header[:2] == ["point", "case"]
    point = json.loads((tmp_path / "out" / "points" / "0001" / "point.json").read_text())
    assert point["case"] == "b"


# validation before anything runs


def test_a_bad_value_names_the_swept_key(tmp_path: Path) -> None:
    spec = _spec(grid={"controller.segments[0].impedance.damping": [500.0, -1.0]})
    with pytest.raises(ScenarioError, match="greater than 0") as caught:
        plan_sweep(spec)
    assert caught.value.key == "controller.segments[0].impedance.damping"
    assert "point 0001" in caught.value.source
    with pytest.raises(ScenarioError):
        run_sweep(spec, tmp_path / "out", executor="serial")
    assert not (tmp_path / "out").exists()  # nothing written, nothing ran


def test_a_misspelt_key_is_an_unknown_key() -> None:
    with pytest.raises(ScenarioError, match="unknown key") as caught:
        plan_sweep(_spec(grid={"obstacles[0].radiuss": [0.2]}))
    assert caught.value.key == "obstacles[0].radiuss"


@pytest.mark.parametrize(
    ("spec", "key"),
    [
        ({"duration": 0.1}, "scenario"),
        (_spec(durations=0.1), "durations"),
        (_spec(duration=-1.0), "duration"),
        (_spec(controller="pid"), "controller"),
        (_spec(seeds=[1, 1]), "seeds"),
        (_spec(grid={"object.mass": []}), "grid.object.mass"),
        (_spec(grid={"simulation.seed": [1, 2]}), "grid.simulation.seed"),
        (_spec(random={"n": 0, "object.mass": {"dist": "uniform"}}), "random.n"),
        (_spec(random={"n": 2, "object.mass": {"dist": "beta"}}), "random.object.mass"),
        (
            _spec(random={"n": 2, "object.mass": {"dist": "normal", "mean": 1.0}}),
            "random.object.mass",
        ),
        (_spec(grid={"simulation.duration": [0.1]}), "grid.simulation.duration"),
    ],
)
def test_bad_specs_name_the_key(spec: dict, key: str) -> None:
    with pytest.raises(SpecError) as caught:
        parse_spec(spec)
    assert caught.value.key == key


def test_cli_exits_2_naming_the_key_and_dry_run_lists_the_points(tmp_path: Path) -> None:
    bad = _write_spec(
        tmp_path / "bad.toml",
        'scenario = "scenario1"\n[grid]\n"controller.segments[0].impedance.damping" = [-1.0]\n',
    )
    result = RUNNER.invoke(app, ["sweep", str(bad), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "controller.segments[0].impedance.damping: Input should be greater than 0" in (
        result.output
    )
    assert not (tmp_path / "o").exists()
    good = _write_spec(
        tmp_path / "good.toml",
        'scenario = "scenario1"\nseeds = [4]\n[grid]\n"controller.impedance" = [true, false]\n',
    )
    result = RUNNER.invoke(app, ["sweep", str(good), "--dry-run", "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    assert "2 points" in result.output
    assert "0001  seed 4  controller.impedance = False" in result.output
    assert not (tmp_path / "o").exists()


def test_a_relative_scenario_path_is_relative_to_the_spec(tmp_path: Path) -> None:
    folder = tmp_path / "study"
    folder.mkdir()
    (folder / "mine.toml").write_text(
        packaged_scenario_path("scenario1").read_text(encoding="utf-8"), encoding="utf-8"
    )
    spec = _write_spec(folder / "s.toml", 'scenario = "mine.toml"\nseeds = [1]\n')
    plan = plan_sweep(spec)
    assert plan.spec.scenario_path == folder / "mine.toml"
    missing = _write_spec(folder / "m.toml", 'scenario = "nothere.toml"\n')
    with pytest.raises(SpecError, match="cannot be read"):
        plan_sweep(missing)


def test_the_payload_pickles() -> None:
    plan = plan_sweep(_spec(grid={"controller.impedance": [True]}))
    task = PointTask("abc", plan.points[0].id, plan.points[0].scenario_toml, "log", None)
    assert pickle.loads(pickle.dumps(task)) == task


# running, results and resume


def test_serial_run_writes_the_layout_and_the_columns(tmp_path: Path) -> None:
    spec = _write_spec(
        tmp_path / "s.toml",
        'scenario = "scenario1"\nduration = 0.05\nseeds = [1, 2]\n'
        '[grid]\n"controller.impedance" = [true, false]\n',
    )
    out = tmp_path / "out"
    result = run_sweep(spec, out, executor="serial", progress=False)
    assert result.exit_code == 0
    assert result.counts == {"completed": 4, "diverged": 0, "failed": 0}
    assert (out / "sweep.toml").read_text() == spec.read_text()
    lines = [json.loads(line) for line in (out / "points.jsonl").read_text().splitlines()]
    assert [(x["point"], x["overrides"], x["seed"]) for x in lines] == [
        ("0000", {"controller.impedance": True}, 1),
        ("0001", {"controller.impedance": True}, 2),
        ("0002", {"controller.impedance": False}, 1),
        ("0003", {"controller.impedance": False}, 2),
    ]
    folder = out / "points" / "0001"
    assert {p.name for p in folder.iterdir()} == {
        "scenario.toml",
        "point.json",
        "run.json",
        "metrics.json",
    }
    assert json.loads((folder / "run.json").read_text())["seed"] == 2
    with (out / "results.csv").open(newline="") as stream:
        table = list(csv.DictReader(stream))
    header = list(table[0])
    assert header[:6] == ["point", "controller.impedance", *FIXED_COLUMNS]
    metrics = _metrics(out, "0001")
    flat = flatten({k: v for k, v in metrics.items() if k not in ("status", "wall_time_s")})
    assert "force_phases[0].mean_N" in flat
    assert header[6:] == list(flat)
    assert [row["worker"] for row in table] == ["serial"] * 4
    assert table[1]["force_phases[0].target_N"] == repr(metrics["force_phases"][0]["target_N"])
    assert table[1]["min_self_distance_m"] == repr(metrics["min_self_distance_m"])
    frame = result.frame
    assert list(frame.columns) == header
    assert frame["controller.impedance"].tolist() == [True, True, False, False]
    parquet = out / "results.parquet"
    assert parquet.exists() == (importlib.util.find_spec("pyarrow") is not None)
    if parquet.exists():  # the sweep-parquet extra
        assert list(pd.read_parquet(parquet).columns) == header
    summary = (out / "summary.md").read_text()
    assert "4 completed, 0 diverged, 0 failed" in summary
    assert (out / "figures" / "controller.impedance.png").stat().st_size > 1000

    # resume: nothing recomputed, the same rows
    stamps = {p: (out / "points" / p / "metrics.json").stat().st_mtime_ns for p in ("0000",)}
    again = run_sweep(spec, out, executor="serial", progress=False)
    assert again.ran == []
    assert (out / "points" / "0000" / "metrics.json").stat().st_mtime_ns == stamps["0000"]
    assert again.rows == result.rows

    # a changed spec into the same folder is refused (exit 2 from the CLI)
    spec.write_text(spec.read_text().replace("seeds = [1, 2]", "seeds = [1, 3]"))
    with pytest.raises(SweepFolderError, match="different spec"):
        run_sweep(spec, out, executor="serial", progress=False)
    cli = RUNNER.invoke(app, ["sweep", str(spec), "--out", str(out), "--serial"])
    assert cli.exit_code == 2
    assert "changed: seeds" in cli.output


def test_an_interrupted_campaign_reruns_only_the_missing_points(tmp_path: Path) -> None:
    spec = _spec(seeds=[1, 2, 3])
    out = tmp_path / "out"
    first = run_sweep(spec, out, executor="serial", progress=False)
    reference = {row["point"]: row for row in first.rows}
    (out / "points" / "0001" / "metrics.json").unlink()  # as if killed before the last write
    second = run_sweep(spec, out, executor="serial", progress=False)
    assert second.ran == ["0001"]
    for row in second.rows:
        for key, value in reference[row["point"]].items():
            if key not in TIMING_COLUMNS:
                assert row[key] == value, (row["point"], key)


def test_artifact_levels_keep_what_they_say(tmp_path: Path) -> None:
    spec = _spec(seeds=[1])
    run_sweep(spec, tmp_path / "log", executor="serial", artifacts="log", progress=False)
    folder = tmp_path / "log" / "points" / "0000"
    assert (folder / "log.npz").is_file()
    assert not (folder / "figures").exists()
    with pytest.raises(SpecError, match="artifacts"):
        run_sweep(spec, tmp_path / "x", executor="serial", artifacts="everything")


def test_full_artifacts_keep_figures_and_the_replay(tmp_path: Path) -> None:
    run_sweep(_spec(seeds=[1]), tmp_path, executor="serial", artifacts="full", progress=False)
    folder = tmp_path / "points" / "0000"
    assert (folder / "log.npz").is_file()
    assert (folder / "replay.html").is_file()
    assert (folder / "report.md").is_file()
    assert any((folder / "figures").glob("*.png"))


def test_diverged_is_a_row_never_retried_and_exit_3(tmp_path: Path) -> None:
    spec = _write_spec(
        tmp_path / "s.toml",
        # a sensor bias of 100 N latches the force law at once; K_fp = 1e307 then overflows
        # the torques to NaN: a divergence (an overlapping obstacle is refused before the run)
        'scenario = "scenario1"\nduration = 0.1\nseeds = [1]\n'
        '[grid]\n"sensors[0].bias" = [100.0]\n'
        '"controller.segments[0].force.kp" = [15.0, 1e307]\n',
    )
    result = RUNNER.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o"), "--serial"])
    assert result.exit_code == 3, result.output
    assert "1 completed, 1 diverged, 0 failed" in result.output
    info = json.loads((tmp_path / "o" / "points" / "0001" / "point.json").read_text())
    assert info["status"] == "diverged"
    assert info["attempts"] == 1
    assert "diverged" in _metrics(tmp_path / "o", "0001")["failure"]
    with (tmp_path / "o" / "results.csv").open(newline="") as stream:
        table = list(csv.DictReader(stream))
    assert float(table[1]["controller.segments[0].force.kp"]) == 1e307
    assert table[1]["status"] == "diverged"
    again = run_sweep(spec, tmp_path / "o", executor="serial", progress=False)
    assert again.ran == []  # deterministic: not rerun on resume either


def test_an_exception_is_retried_once_then_failed(tmp_path: Path) -> None:
    spec = _spec(seeds=[1, 2, 3])
    marker = tmp_path / "marker"
    faults = {"0000": ("raise-once", str(marker)), "0002": ("raise", "")}
    result = run_sweep(spec, tmp_path / "o", executor="serial", progress=False, faults=faults)
    assert marker.exists()
    assert [row["status"] for row in result.rows] == ["completed", "completed", "failed"]
    assert "test fault in point 0002" in result.rows[2]["failure"]
    assert result.exit_code == 3
    infos = [
        json.loads((tmp_path / "o" / "points" / p / "point.json").read_text())
        for p in ("0000", "0002")
    ]
    assert [info["attempts"] for info in infos] == [2, 2]
    assert not (tmp_path / "o" / "points" / "0002" / "metrics.json").exists()
    # a resumed campaign tries the failed point again (now without the fault)
    again = run_sweep(spec, tmp_path / "o", executor="serial", progress=False)
    assert again.ran == ["0002"]
    assert again.exit_code == 0


def test_sweep_has_help() -> None:
    result = RUNNER.invoke(app, ["sweep", "--help"])
    assert result.exit_code == 0
    for option in ("--scheduler-file", "--serial", "--artifacts", "--dry-run", "--workers"):
        assert option in result.output


def test_the_readme_spec_is_valid(tmp_path: Path) -> None:
    readme = (Path(__file__).resolve().parents[1] / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Sweeps and campaigns", 1)[1]
    text = section.split("```toml\n", 1)[1].split("```", 1)[0]
    plan = plan_sweep(_write_spec(tmp_path / "study.toml", text))
    assert len(plan.points) == 2 * 2 * 2 * 20 * 3  # cases x grid x draws x seeds
    assert plan.spec.swept_keys[:2] == ("case", "controller.impedance")
    assert {p.case for p in plan.points} == {"nominal", "fast_wrap"}


@pytest.mark.parametrize(
    "options",
    [
        ["--serial", "--scheduler", "tcp://127.0.0.1:1"],
        ["--scheduler", "tcp://127.0.0.1:1", "--scheduler-file", "s.json"],
        ["--workers", "0"],
    ],
)
def test_contradictory_executor_options_exit_2(tmp_path: Path, options: list[str]) -> None:
    spec = _write_spec(tmp_path / "s.toml", 'scenario = "scenario1"\nduration = 0.05\n')
    result = RUNNER.invoke(app, ["sweep", str(spec), "--out", str(tmp_path / "o"), *options])
    assert result.exit_code == 2, result.output
    assert not (tmp_path / "o").exists()
