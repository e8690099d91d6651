"""hrsm tune: the spec, the objective, studies, resume, and a best.toml hrsm run accepts.

Studies run on the serial executor and on a 2-worker LocalCluster and must ask the same
trials; a study resumed after a stop, or after a crash in a batch, must equal one that ran
through.

Runs are scenario 1 for 0.2 s with its tracking interval moved to [0, 0.2] s, so that the
tip-tracking metrics exist; the tuned gains are the second segment's kp and kd, which
change them. Every Dask process listens on 127.0.0.1 and is closed in ``finally``.
"""

from __future__ import annotations

import csv
import importlib.util
import math
import re
import subprocess
import sys
import tomllib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from distributed import Client

from hrsm.errors import ScenarioError
from hrsm.scenarios.loader import packaged_scenario_path, parse_scenario
from hrsm.sweep import SerialExecutor, SpecError, local_cluster
from hrsm.tune import (
    RunMetrics,
    TuneError,
    TuneResult,
    baseline_scales,
    evaluate,
    pareto_front,
    parse_tune_spec,
    run_study,
)
from hrsm.tune.spec import GP_MODULES

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
KP = "controller.segments[1].kp"
KD = "controller.segments[1].kd"


def _spec(**changes: Any) -> dict[str, Any]:
    spec: dict[str, Any] = {
        "scenario": "short.toml",
        "duration": 0.2,
        "trials": 4,
        "batch": 2,
        "seed": 1,
        "space": {
            KP: {"low": 5.0, "high": 20.0},
            KD: {"low": 8.0, "high": 32.0, "log": True},
        },
        "objective": {"ee_position_rmse_m": 1.0, "ee_velocity_rmse_mps": 0.5},
        "constraints": {"max_penetration_m": {"max": 0.005}, "status": "completed"},
        "baseline": {"controller.impedance": False},
    }
    spec.update(changes)
    return spec


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with ``short.toml``: scenario 1 tracking the tip from t = 0."""
    path = tmp_path_factory.mktemp("tune")
    text = packaged_scenario_path("scenario1").read_text(encoding="utf-8")
    short, count = re.subn(
        r"tracking_interval = \[10\.0, 20\.0\]", "tracking_interval = [0.0, 0.2]", text
    )
    assert count == 1
    (path / "short.toml").write_text(short, encoding="utf-8")
    return path


def _write(folder: Path, name: str, spec: dict[str, Any]) -> Path:
    path = folder / name
    path.write_text(tomli_w.dumps(spec), encoding="utf-8")
    return path


def _params(result: TuneResult) -> list[tuple[int, float, float]]:
    return [(row["number"], row[KP], row[KD]) for row in result.rows]


def _objectives(result: TuneResult) -> list[float]:
    return [row["objective"] for row in result.rows]


@pytest.fixture(scope="module")
def serial(folder: Path) -> TuneResult:
    spec = _write(folder, "study.toml", _spec())
    return run_study(spec, folder / "serial", executor="serial", progress=False)


# --- the spec -------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("changes", "error", "key"),
    [
        (
            {"space": {"controller.segments[1].kpp": {"low": 1.0, "high": 2.0}}},
            ScenarioError,
            "controller.segments[1].kpp",
        ),
        (
            {"space": {"controller.segment[1].kp": {"low": 1.0, "high": 2.0}}},
            ScenarioError,
            "controller.segment",
        ),
        ({"space": {KP: {"low": -1.0, "high": 2.0}}}, ScenarioError, KP),
        ({"space": {KP: {"low": 2.0, "high": 2.0}}}, SpecError, f"space.{KP}.high"),
        ({"space": {KP: {"low": 3.0, "high": 2.0}}}, SpecError, f"space.{KP}.high"),
        ({"space": {KD: {"low": 0.0, "high": 2.0, "log": True}}}, SpecError, f"space.{KD}.low"),
        ({"space": {KD: {"low": -1.0, "high": 2.0, "log": True}}}, SpecError, f"space.{KD}.low"),
        ({"space": {KD: {"low": 1.0, "high": 2.0, "step": 1}}}, SpecError, f"space.{KD}.step"),
        ({"space": {KP: {"low": 1.0}}}, SpecError, f"space.{KP}.high"),
        ({"space": {KP: {"low": 1.5, "high": 3, "int": True}}}, SpecError, f"space.{KP}"),
        ({"space": {KP: {"low": 1.0, "high": 3.0, "log": "yes"}}}, SpecError, f"space.{KP}.log"),
        ({"space": {}}, SpecError, "space"),
        ({"space": {"simulation.seed": {"low": 1, "high": 2}}}, SpecError, "space.simulation.seed"),
        (
            {"space": {"simulation.duration": {"low": 1.0, "high": 2.0}}},
            SpecError,
            "space.simulation.duration",
        ),
        ({"sampler": "cmaes"}, SpecError, "sampler"),
        ({"aggregate": "median"}, SpecError, "aggregate"),
        ({"trials": 0}, SpecError, "trials"),
        ({"batch": 1.5}, SpecError, "batch"),
        ({"seeds": [1, 1]}, SpecError, "seeds"),
        ({"objective": {"ee_position_rmse_m": 0.0}}, SpecError, "objective.ee_position_rmse_m"),
        ({"objective": {}}, SpecError, "objective"),
        (
            {"constraints": {"max_penetration_m": {"below": 1.0}}},
            SpecError,
            "constraints.max_penetration_m",
        ),
        ({"constraints": {"status": "done"}}, SpecError, "constraints.status"),
        ({"baseline": {"controller.impedence": False}}, ScenarioError, "controller.impedence"),
        ({"baseline": {"controller.impedance": 3.0}}, ScenarioError, "controller.impedance"),
        ({"gains": {}}, SpecError, "gains"),
    ],
)
def test_bad_specs_name_the_key(
    folder: Path, changes: dict[str, Any], error: type[Exception], key: str
) -> None:
    with pytest.raises(error) as raised:
        parse_tune_spec(_spec(**changes), "study.toml", folder)
    assert raised.value.key.startswith(key), raised.value  # type: ignore[attr-defined]
    assert key in str(raised.value)


def test_a_good_spec_parses_with_its_defaults(folder: Path) -> None:
    optional = ("batch", "seed", "constraints", "baseline")
    data = {key: value for key, value in _spec().items() if key not in optional}
    spec = parse_tune_spec(data, "study.toml", folder)
    assert (spec.batch, spec.seed, spec.sampler, spec.aggregate) == (1, 0, "tpe", "mean")
    assert spec.seeds == (1,)  # the scenario file's simulation.seed
    assert list(spec.space) == [KP, KD] and spec.space[KD].log and not spec.space[KP].log
    assert spec.bounds == () and spec.status is None and spec.baseline == {}
    integer = parse_tune_spec(
        _spec(space={KP: {"low": 2, "high": 30, "int": True, "log": True}}), "study.toml", folder
    )
    distribution = integer.space[KP].distribution()
    assert type(distribution).__name__ == "IntDistribution" and distribution.log


def test_the_gp_sampler_names_what_it_needs(folder: Path) -> None:
    missing = [name for name in GP_MODULES if importlib.util.find_spec(name) is None]
    if missing:
        with pytest.raises(SpecError, match=rf"pip install {missing[0]}") as raised:
            parse_tune_spec(_spec(sampler="gp"), "study.toml", folder)
        assert raised.value.key == "sampler"
    else:
        assert parse_tune_spec(_spec(sampler="gp"), "study.toml", folder).sampler == "gp"


def test_cli_exits_2_naming_the_key_before_any_trial(folder: Path) -> None:
    bad = _spec(space={KP: {"low": -1.0, "high": 2.0}})
    path = _write(folder, "bad.toml", bad)
    out = folder / "bad_out"
    result = subprocess.run(
        [str(BIN / "hrsm"), "tune", str(path), "--out", str(out), "--serial"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2, result.stderr
    assert KP in result.stderr and "greater than 0" in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_tune_has_help() -> None:
    result = subprocess.run(
        [str(BIN / "hrsm"), "tune", "--help"], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0 and "--scheduler-file" in result.stdout


def test_the_readme_example_spec_is_valid() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    section = readme.split("## Tuning gains", 1)[1]
    block = section.split("```toml\n", 1)[1].split("```", 1)[0]
    spec = parse_tune_spec(tomllib.loads(block), "README.md", ROOT)
    assert spec.scenario == "scenario1"
    assert "controller.segments[0].impedance.damping" in spec.space


# --- the objective --------------------------------------------------------------------------


def _run(seed: int, status: str = "completed", **metrics: float | None) -> RunMetrics:
    values = {"ee_position_rmse_m": 1.0, "ee_velocity_rmse_mps": 1.0, "max_penetration_m": 0.0}
    values.update(metrics)
    return RunMetrics(seed, status, values)


def test_the_objective_is_the_weighted_sum_over_the_baseline(folder: Path) -> None:
    spec = parse_tune_spec(_spec(seeds=[1, 2]), "study.toml", folder)
    baseline = [
        _run(1, ee_position_rmse_m=2.0, ee_velocity_rmse_mps=4.0),
        _run(2, ee_position_rmse_m=4.0),
    ]
    scales = baseline_scales(spec, baseline, [None, None])
    assert scales == {"ee_position_rmse_m": 3.0, "ee_velocity_rmse_mps": 2.5}
    runs = [
        _run(1, ee_position_rmse_m=3.0, ee_velocity_rmse_mps=5.0, max_penetration_m=0.001),
        _run(2, ee_position_rmse_m=1.5, ee_velocity_rmse_mps=0.0, max_penetration_m=0.006),
    ]
    scored = evaluate(spec, scales, runs)
    per_seed = [3.0 / 3.0 + 0.5 * 5.0 / 2.5, 1.5 / 3.0 + 0.0]
    assert scored.objective == pytest.approx(sum(per_seed) / 2, rel=1e-15)
    assert scored.metrics["ee_position_rmse_m"] == pytest.approx(2.25)
    # max_penetration_m is checked against the worst seed: infeasible
    assert scored.constraints["max_penetration_m.max"] == pytest.approx(0.001)
    assert scored.constraints["status"] == 0.0 and not scored.feasible
    worst = parse_tune_spec(_spec(seeds=[1, 2], aggregate="worst"), "study.toml", folder)
    scored = evaluate(worst, scales, runs)
    assert (
        scored.objective == pytest.approx(max(per_seed))
        and scored.metrics["ee_position_rmse_m"] == 3.0
    )


def test_a_diverged_seed_is_infeasible_and_a_failed_one_fails(folder: Path) -> None:
    spec = parse_tune_spec(_spec(seeds=[1, 2]), "study.toml", folder)
    scales = {"ee_position_rmse_m": 1.0, "ee_velocity_rmse_mps": 1.0}
    scored = evaluate(spec, scales, [_run(1), _run(2, "diverged")])
    assert scored.status == "diverged" and scored.objective is not None
    assert scored.constraints["status"] == 1.0 and not scored.feasible
    failed = evaluate(spec, scales, [_run(1), RunMetrics(2, "failed", None, "boom")])
    assert failed.status == "failed" and failed.objective is None and failed.error == "boom"
    missing = evaluate(spec, scales, [_run(1), _run(2, ee_velocity_rmse_mps=None)])
    assert missing.objective is None and "ee_velocity_rmse_mps" in (missing.error or "")
    diverged_early = evaluate(spec, scales, [_run(1), _run(2, "diverged", ee_position_rmse_m=None)])
    assert diverged_early.status == "diverged" and diverged_early.objective is None


def test_an_unusable_baseline_stops_the_study(folder: Path) -> None:
    spec = parse_tune_spec(_spec(), "study.toml", folder)
    with pytest.raises(TuneError, match=r"objective.ee_position_rmse_m: is 0 in the baseline"):
        baseline_scales(spec, [_run(1, ee_position_rmse_m=0.0)], [None])
    raw = {"ee_velocity_rmse_mps": 1.0, "peak_normal_force_N": 0.0}
    with pytest.raises(
        TuneError,
        match=r"ee_position_rmse_m: the baseline run has no such number.*peak_normal_force_N",
    ):
        baseline_scales(spec, [_run(1, ee_position_rmse_m=None)], [raw])
    with pytest.raises(TuneError, match=r"baseline run \(seed 1\) diverged"):
        baseline_scales(spec, [_run(1, "diverged")], [None])


def test_the_pareto_front_follows_the_weights_signs() -> None:
    rows = [
        {"number": 0, "a": 1.0, "b": 3.0},
        {"number": 1, "a": 2.0, "b": 2.0},
        {"number": 2, "a": 3.0, "b": 3.0},  # beaten by 1 when both are minimised
        {"number": 3, "a": 3.0, "b": 1.0},
        {"number": 4, "a": 4.0, "b": 5.0},
    ]
    assert [r["number"] for r in pareto_front(rows, {"a": 1.0, "b": 1.0})] == [0, 1, 3]
    assert [r["number"] for r in pareto_front(rows, {"a": 1.0, "b": -1.0})] == [0, 4]


# --- studies --------------------------------------------------------------------------------


def _csv(path: Path) -> list[dict[str, str]]:
    with path.open(newline="", encoding="utf-8") as stream:
        return list(csv.DictReader(stream))


def test_a_serial_study_writes_trials_best_and_summary(serial: TuneResult, folder: Path) -> None:
    out = serial.out
    for name in (
        "study.journal",
        "trials.csv",
        "best.toml",
        "summary.md",
        "figures/history.png",
        "figures/pareto.png",
    ):
        assert (out / name).is_file(), name
    rows = _csv(out / "trials.csv")
    assert list(rows[0]) == [
        "number",
        KP,
        KD,
        "ee_position_rmse_m",
        "ee_velocity_rmse_mps",
        "max_penetration_m",
        "objective",
        "feasible",
        "status",
        "state",
        "error",
    ]
    assert [int(r["number"]) for r in rows] == [0, 1, 2, 3] and serial.ran == [0, 1, 2, 3]
    assert all(r["state"] == "COMPLETE" and r["status"] == "completed" for r in rows)
    scales = serial.study.user_attrs["baseline"]["scales"]
    for row in serial.rows:
        assert 5.0 <= row[KP] <= 20.0 and 8.0 <= row[KD] <= 32.0
        expected = (
            row["ee_position_rmse_m"] / scales["ee_position_rmse_m"]
            + 0.5 * row["ee_velocity_rmse_mps"] / scales["ee_velocity_rmse_mps"]
        )
        assert row["objective"] == pytest.approx(expected, rel=1e-12)
    assert len({row[KP] for row in serial.rows}) == 4  # the gains differ, and so do the runs
    assert len({row["objective"] for row in serial.rows}) == 4
    feasible = [row for row in serial.rows if row["feasible"]]
    assert serial.best == min(feasible, key=lambda r: r["objective"])
    summary = (out / "summary.md").read_text(encoding="utf-8")
    for heading in (
        "## Best trial",
        "## Optimisation history",
        "## Parameter importances",
        "## Pareto front",
    ):
        assert heading in summary
    assert f"| {KP} |" in summary  # the importances table


def test_best_toml_is_a_scenario_file_hrsm_run_accepts(serial: TuneResult, tmp_path: Path) -> None:
    best = serial.out / "best.toml"
    text = best.read_text(encoding="utf-8")
    assert text.startswith("# Tuned by `hrsm tune") and f"trial {serial.best['number']}" in text
    scenario = parse_scenario(text, str(best))
    data = tomllib.loads(text)
    assert data["controller"]["segments"][1]["kp"] == serial.best[KP]
    assert data["controller"]["segments"][1]["kd"] == serial.best[KD]
    assert data["simulation"]["duration"] == 0.2 and scenario.simulation.config.seed == 1
    result = subprocess.run(
        [
            str(BIN / "hrsm"),
            "run",
            str(best),
            "--duration",
            "0.05",
            "--quiet",
            "--out",
            str(tmp_path / "run"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "run" / "metrics.json").is_file()
    result = subprocess.run(
        [
            *(str(BIN / "hrsm"), "compare", str(best), "--duration", "0.05", "--quiet"),
            *("--out", str(tmp_path / "compare")),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    assert (tmp_path / "compare" / "comparison.md").is_file()


def test_the_same_spec_gives_the_same_trials(serial: TuneResult, folder: Path) -> None:
    again = run_study(folder / "study.toml", folder / "again", executor="serial", progress=False)
    assert _params(again) == _params(serial)
    assert _objectives(again) == _objectives(serial)


def test_a_local_cluster_gives_the_serial_trials(serial: TuneResult, folder: Path) -> None:
    cluster = local_cluster(2)
    client = Client(cluster)
    try:
        result = run_study(folder / "study.toml", folder / "local", executor=client, progress=False)
        workers = {run["worker"] for row in result.study.trials for run in row.user_attrs["runs"]}
    finally:
        client.close()
        cluster.close()
    assert _params(result) == _params(serial)
    assert _objectives(result) == _objectives(serial)
    assert "serial" not in workers and result.executor.startswith("Dask scheduler tcp://127.0.0.1")


def test_a_rerun_continues_to_trials_without_repeating_one(
    serial: TuneResult, folder: Path
) -> None:
    out = folder / "resumed"
    first = run_study(
        _write(folder, "two.toml", _spec(trials=2)), out, executor="serial", progress=False
    )
    assert first.ran == [0, 1] and len(first.rows) == 2
    assert "Too few completed trials (2)" in (out / "summary.md").read_text(encoding="utf-8")
    baseline = first.study.user_attrs["baseline"]
    second = run_study(folder / "study.toml", out, executor="serial", progress=False)
    assert second.ran == [2, 3] and [row["number"] for row in second.rows] == [0, 1, 2, 3]
    assert second.study.user_attrs["baseline"] == baseline  # not rerun
    assert _params(second) == _params(serial)  # stopped at a batch boundary: the same study
    assert _objectives(second) == _objectives(serial)
    done = run_study(folder / "study.toml", out, executor="serial", progress=False)
    assert done.ran == [] and len(done.rows) == 4


class _InterruptedError(RuntimeError):
    pass


class _DiesOnCall:
    """A serial executor whose ``n``-th ``run`` raises (a killed client, say)."""

    description = "serial, interrupted"

    def __init__(self, n: int) -> None:
        self.calls = 0
        self.n = n

    def run(self, tasks: Sequence[Any], on_outcome: Any) -> None:
        self.calls += 1
        if self.calls == self.n:
            raise _InterruptedError("interrupted during a batch")
        SerialExecutor().run(tasks, on_outcome)


def test_trials_left_running_are_rerun_with_their_parameters(
    serial: TuneResult, folder: Path
) -> None:
    out = folder / "interrupted"
    with pytest.raises(_InterruptedError):  # calls: baseline, batch 0, batch 1 (dies)
        run_study(folder / "study.toml", out, executor=_DiesOnCall(3), progress=False)
    again = run_study(folder / "study.toml", out, executor="serial", progress=False)
    assert again.ran == [2, 3]
    assert _params(again) == _params(serial)
    assert _objectives(again) == _objectives(serial)


def test_another_spec_into_the_folder_is_refused(serial: TuneResult, folder: Path) -> None:
    other = _write(folder, "other.toml", _spec(seed=2))
    with pytest.raises(TuneError, match=r"spec key seed differs"):
        run_study(other, serial.out, executor="serial", progress=False)


def test_no_feasible_trial_means_no_best_toml_and_exit_3(folder: Path) -> None:
    impossible = _spec(trials=1, batch=1, constraints={"ee_position_rmse_m": {"max": 1e-9}})
    path = _write(folder, "impossible.toml", impossible)
    out = folder / "impossible"
    result = subprocess.run(
        [str(BIN / "hrsm"), "tune", str(path), "--out", str(out), "--serial", "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 3, result.stderr
    assert "no feasible trial" in result.stderr
    assert not (out / "best.toml").exists()
    rows = _csv(out / "trials.csv")
    assert len(rows) == 1 and rows[0]["feasible"] == "False" and rows[0]["state"] == "COMPLETE"
    assert math.isfinite(float(rows[0]["objective"]))


def test_a_zero_baseline_metric_stops_before_any_trial_and_a_fix_resumes(folder: Path) -> None:
    out = folder / "zero"
    no_contact = _write(
        folder, "zero.toml", _spec(trials=1, batch=1, objective={"peak_normal_force_N": 1.0})
    )
    with pytest.raises(TuneError, match=r"objective.peak_normal_force_N: is 0 in the baseline"):
        run_study(no_contact, out, executor="serial", progress=False)
    assert (out / "study.journal").is_file() and not (out / "trials.csv").exists()
    fixed = _write(
        folder, "zero.toml", _spec(trials=1, batch=1, objective={"ee_position_rmse_m": 1.0})
    )
    result = run_study(fixed, out, executor="serial", progress=False)
    assert result.ran == [0] and result.best is not None


@pytest.mark.parametrize(
    "options", [["--serial", "--scheduler", "tcp://127.0.0.1:1"], ["--workers", "0"]]
)
def test_contradictory_executor_options_exit_2(folder: Path, options: list[str]) -> None:
    result = subprocess.run(
        [str(BIN / "hrsm"), "tune", str(folder / "study.toml"), *options],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 2 and "hrsm tune" in result.stderr, result.stderr


def test_every_trial_runs_on_every_seed(folder: Path) -> None:
    spec = _write(folder, "seeds.toml", _spec(trials=2, seeds=[3, 4], aggregate="worst"))
    result = run_study(spec, folder / "seeds", executor="serial", progress=False)
    baseline = result.study.user_attrs["baseline"]
    assert [run["seed"] for run in baseline["runs"]] == [3, 4]
    scales = baseline["scales"]
    for trial, row in zip(result.study.trials, result.rows, strict=True):
        runs = trial.user_attrs["runs"]
        assert [run["seed"] for run in runs] == [3, 4]
        scores = [
            run["metrics"]["ee_position_rmse_m"] / scales["ee_position_rmse_m"]
            + 0.5 * run["metrics"]["ee_velocity_rmse_mps"] / scales["ee_velocity_rmse_mps"]
            for run in runs
        ]
        assert row["objective"] == pytest.approx(max(scores), rel=1e-12)


def test_every_trial_runs_every_case_and_best_toml_names_the_first(folder: Path) -> None:
    cases = [{"name": "nominal"}, {"name": "slow", "reference.bumps[0].t1": 4.0}]
    spec = _write(folder, "cases.toml", _spec(trials=2, seeds=[3], cases=cases))
    result = run_study(spec, folder / "cases", executor="serial", progress=False)
    baseline = result.study.user_attrs["baseline"]
    assert [(run["case"], run["seed"]) for run in baseline["runs"]] == [("nominal", 3), ("slow", 3)]
    names = ("ee_position_rmse_m", "ee_velocity_rmse_mps")
    scales = baseline["scales"]
    for name in names:  # one normaliser per metric: the mean over every baseline run
        values = [run["metrics"][name] for run in baseline["runs"]]
        assert scales[name] == pytest.approx(abs(sum(values) / 2), rel=1e-12)
    for trial, row in zip(result.study.trials, result.rows, strict=True):
        runs = trial.user_attrs["runs"]
        assert [run["case"] for run in runs] == ["nominal", "slow"]
        assert runs[0]["metrics"] != runs[1]["metrics"]  # the cases ran different plans
        scores = [
            run["metrics"][names[0]] / scales[names[0]]
            + 0.5 * run["metrics"][names[1]] / scales[names[1]]
            for run in runs
        ]
        assert row["objective"] == pytest.approx(sum(scores) / 2, rel=1e-12)
    best = (folder / "cases" / "best.toml").read_text(encoding="utf-8")
    assert "case 'nominal' (the first)" in best
    assert tomllib.loads(best)["reference"]["bumps"][0]["t1"] == 3.0  # the file's, not 'slow'


def test_a_case_may_not_set_a_tuned_key(folder: Path) -> None:
    cases = [{"name": "a", KP: 12.0}]
    with pytest.raises(SpecError) as caught:
        parse_tune_spec(_spec(cases=cases), "study.toml", folder)
    assert caught.value.key.endswith(KP)
