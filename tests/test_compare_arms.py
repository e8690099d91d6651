"""A scenario file's own ``[compare]`` arms: ``unset_value``, the schema, and ``hrsm compare``."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from hrsm.errors import ScenarioError
from hrsm.scenarios import load_scenario, packaged_scenario_path, parse_scenario
from hrsm.scenarios.arms import arm_scenarios
from hrsm.scenarios.overrides import unset_value

SCENARIO1 = packaged_scenario_path("scenario1").read_text(encoding="utf-8")

#: Two arms that differ by the first segment's joint gain; claims on their names.
GAIN_ARMS = """
[compare]
arms = ["soft", "stiff"]
[compare.stiff]
set = { "controller.segments[0].kp" = 20.0 }

[[claims]]
label = "No penetration beyond 5 mm in either arm"
quantity = "value"
arm = ["soft", "stiff"]
metric = "max_penetration_m"
test = "<"
bound = 0.005
evidence = "{value:.3g} m"

[[claims]]
label = "The same contact transitions"
quantity = "difference"
metric = "contact_transitions"
arms = ["stiff", "soft"]
test = "=="
bound = 0
evidence = "{stiff} vs {soft}"
"""

#: The gentle segment law against the hybrid controller it replaces (issue #27).
GENTLE_ARMS = """
[compare]
arms = ["hybrid", "gentle"]
[compare.hybrid]
set = { "controller.segments[0].force.law" = "pi" }
unset = ["controller.segments[0].skin"]
"""


def _hrsm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hrsm", *args], capture_output=True, text=True, timeout=600
    )


def _gentle(text: str = SCENARIO1) -> str:
    """scenario1 with the target-impedance force law and skin damping on links 10-13."""
    threshold = "contact_threshold = 3.0"
    impedance = '[controller.segments.impedance]\njoints = "6-15"'
    assert threshold in text and impedance in text
    text = text.replace(threshold, f'{threshold}\nlaw = "target_impedance"', 1)
    skin = '[controller.segments.skin]\nlinks = "10-13"\ndamping = 200.0\n'
    return text.replace(impedance, skin + impedance, 1)


def _write(tmp_path: Path, text: str, name: str = "arms.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


# --------------------------------------------------------------------------------------------
# unset_value
# --------------------------------------------------------------------------------------------
def test_unset_value_removes_a_table_entry() -> None:
    data = {"controller": {"segments": [{"kp": 1.0, "skin": {"links": [3]}}]}}
    unset_value(data, "controller.segments[0].skin")
    assert data == {"controller": {"segments": [{"kp": 1.0}]}}
    unset_value(data, "controller.segments")
    assert data == {"controller": {}}


@pytest.mark.parametrize(
    ("key", "where", "problem"),
    [
        ("controller.segments[0].skin", "controller.segments[0].skin", "nothing to remove"),
        ("controller.segments[3].kp", "controller.segments[3]", "no item 3"),
        ("controller.qp.levels", "controller.qp", "no such table"),
        ("controller.segments[0]", "controller.segments[0]", "a list item cannot be removed"),
        ("controller.segments[0].kp.x", "controller.segments[0].kp.x", "is not a table"),
        ("controller..kp", "controller..kp", "not a scenario key"),
    ],
)
def test_unset_value_of_what_is_not_there_names_the_key(key: str, where: str, problem: str) -> None:
    data = {"controller": {"segments": [{"kp": 1.0}]}}
    with pytest.raises(ScenarioError) as info:
        unset_value(data, key, "my.toml [compare.a]")
    assert str(info.value).startswith(f"my.toml [compare.a]: {where}:"), str(info.value)
    assert problem in str(info.value)
    assert data == {"controller": {"segments": [{"kp": 1.0}]}}, "nothing changed"


# --------------------------------------------------------------------------------------------
# the [compare] table
# --------------------------------------------------------------------------------------------
def test_each_arm_is_the_file_with_its_unset_then_set() -> None:
    scenario = parse_scenario(_gentle() + GENTLE_ARMS, "gentle.toml")
    hybrid, gentle = arm_scenarios(scenario, "gentle.toml")
    assert (hybrid.name, gentle.name) == ("hybrid", "gentle")
    first = hybrid.scenario.controller.segments[0]
    assert first.force is not None and first.force.law == "pi" and first.skin is None
    first = gentle.scenario.controller.segments[0]
    assert first.force is not None and first.force.law == "target_impedance"
    assert first.skin is not None and first.skin.links == (10, 11, 12, 13)
    # the arm's file is a plain scenario: no [compare], no claims; it reads back the same
    assert "[compare" not in hybrid.text and "[[claims]]" not in hybrid.text
    assert parse_scenario(hybrid.text, "hybrid.toml") == hybrid.scenario
    assert hybrid.record()["unset"] == ["controller.segments[0].skin"]


@pytest.mark.parametrize(
    ("table", "key", "problem"),
    [
        ('arms = ["a", "a"]', "compare", "two different names"),
        ('arms = ["a"]', "compare.arms", "at least 2"),
        ('arms = ["a", "b-c"]', "compare.arms[1]", "arm name 'b-c'"),
        ('arms = ["a", "figures"]', "compare.arms[1]", "arm name 'figures'"),
        ('arms = ["a", "b"]\n[compare.c]', "compare", "[compare.c] is not one of the arms"),
        ('arms = ["a", "b"]\n[compare.a]\nsett = {}', "compare.a.sett", "unknown key"),
        ('arms = ["a", "b"]\n[compare.a]\nunset = ["x..y"]', "compare.a.unset[0]", "scenario key"),
        ('arms = ["a", "b"]\n[compare.a]\nunset = ["claims"]', "compare.a.unset[0]", "[[claims]]"),
        ("[compare.a]", "compare.arms", "missing key"),
    ],
)
def test_a_bad_compare_table_names_the_key(table: str, key: str, problem: str) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(f"{SCENARIO1}\n[compare]\n{table}\n", "my.toml")
    assert f"my.toml: {key}: " in str(info.value), str(info.value)
    assert problem in str(info.value)


def test_claims_may_name_the_files_own_arms_only() -> None:
    scenario = parse_scenario(SCENARIO1 + GAIN_ARMS, "my.toml")
    assert {arm for claim in scenario.claims for arm in _claim_arms(claim)} >= {"soft", "stiff"}
    without = GAIN_ARMS.replace('arms = ["soft", "stiff"]', 'arms = ["soft", "firm"]')
    with pytest.raises(ScenarioError) as info:
        parse_scenario(SCENARIO1 + without.replace("[compare.stiff]", "[compare.firm]"), "my.toml")
    assert "no arm named 'stiff'" in str(info.value) and "claims[" in str(info.value)


def _claim_arms(claim: object) -> list[str]:
    arms = getattr(claim, "arms", None) or getattr(claim, "arm", None)
    return [arms] if isinstance(arms, str) else list(arms or ())


@pytest.mark.parametrize(
    ("change", "key", "problem"),
    [
        ('set = { "controller.segments[0].force.lwa" = "pi" }', "force.lwa", "unknown key"),
        ('set = { "controller.segments[0].force.law" = "pid" }', "force.law", "'pi'"),
        ('set = { "metrics.force_link" = 99 }', "metrics.force_link", "not a link of the arm"),
        ('unset = ["controller.segments[1].skin"]', "segments[1].skin", "nothing to remove"),
        ('set = { "controller.nothing.kp" = 1.0 }', "controller.nothing", "no such table"),
    ],
)
def test_a_bad_arm_key_is_reported_before_any_run(change: str, key: str, problem: str) -> None:
    text = _gentle() + GENTLE_ARMS.replace(
        'set = { "controller.segments[0].force.law" = "pi" }\n'
        'unset = ["controller.segments[0].skin"]',
        change,
    )
    scenario = parse_scenario(text, "gentle.toml")
    with pytest.raises(ScenarioError) as info:
        arm_scenarios(scenario, "gentle.toml")
    message = str(info.value)
    assert message.startswith("gentle.toml [compare.hybrid]: ") and key in message, message
    assert problem in message, message


def test_no_compare_table_keeps_the_files_as_they_were() -> None:
    for name in ("scenario1", "scenario2", "scenario1_tuned"):
        assert load_scenario(name).compare is None


# --------------------------------------------------------------------------------------------
# hrsm compare
# --------------------------------------------------------------------------------------------
def test_compare_runs_the_files_own_arms(tmp_path: Path) -> None:
    source = _write(tmp_path, SCENARIO1 + GAIN_ARMS)
    out = tmp_path / "out"
    result = _hrsm("compare", str(source), "--duration", "0.05", "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert f"soft: {out / 'soft'} (completed)" in result.stdout
    assert f"stiff: {out / 'stiff'} (completed)" in result.stdout
    assert not (out / "impedance").exists() and not (out / "no_impedance").exists()
    for arm in ("soft", "stiff"):
        assert (out / arm / "metrics.json").is_file() and (out / arm / "scenario.toml").is_file()
    info = json.loads((out / "stiff" / "run.json").read_text(encoding="utf-8"))["description"]
    assert info["compare_arm"] == {
        "name": "stiff",
        "unset": [],
        "set": {"controller.segments[0].kp": 20.0},
    }
    assert info["scenario_file"]["controller"]["segments"][0]["kp"] == 20.0
    assert load_scenario(out / "stiff" / "scenario.toml").controller.segments[0].position.kp == 20.0
    comparison = (out / "comparison.md").read_text(encoding="utf-8")
    assert "(a) soft" in comparison and "(b) stiff" in comparison
    # the claims on the arms' names, each checked; scenario1's own claims name other arms
    assert "| No penetration beyond 5 mm in either arm (soft) | yes |" in comparison
    assert "| No penetration beyond 5 mm in either arm (stiff) | yes |" in comparison
    assert "| The same contact transitions | yes | 0 vs 0 |" in comparison
    assert "with impedance |" not in comparison
    assert list((out / "figures").glob("*_comparison.png"))
    # the comparison folder can be written again (scenario.toml is hrsm's own)
    again = _hrsm("compare", str(source), "--duration", "0.05", "--quiet", "--out", str(out))
    assert again.returncode == 0, again.stderr


def test_compare_gentle_against_hybrid(tmp_path: Path) -> None:
    source = _write(tmp_path, _gentle() + GENTLE_ARMS, "scenario1_gentle.toml")
    out = tmp_path / "out"
    result = _hrsm("compare", str(source), "--duration", "0.05", "--quiet", "--out", str(out))
    assert result.returncode == 0, result.stderr
    assert "hybrid: " in result.stdout and "gentle: " in result.stdout
    hybrid = load_scenario(out / "hybrid" / "scenario.toml").controller.segments[0]
    gentle = load_scenario(out / "gentle" / "scenario.toml").controller.segments[0]
    assert hybrid.force is not None and hybrid.force.law == "pi" and hybrid.skin is None
    assert gentle.force is not None and gentle.force.law == "target_impedance"
    assert gentle.skin is not None
    comparison = (out / "comparison.md").read_text(encoding="utf-8")
    assert "(a) hybrid" in comparison and "(b) gentle" in comparison


def test_compare_with_a_bad_arm_key_exits_2_and_writes_nothing(tmp_path: Path) -> None:
    text = _gentle() + GENTLE_ARMS.replace("force.law", "force.lwa")
    source = _write(tmp_path, text)
    out = tmp_path / "out"
    result = _hrsm("compare", str(source), "--duration", "0.05", "--quiet", "--out", str(out))
    assert result.returncode == 2, result.stderr
    assert "[compare.hybrid]: controller.segments[0].force.lwa: unknown key" in result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists() and list(tmp_path.iterdir()) == [source]


def test_compare_unset_of_a_missing_key_exits_2(tmp_path: Path) -> None:
    source = _write(tmp_path, SCENARIO1 + GENTLE_ARMS)  # scenario1 has no skin to remove
    out = tmp_path / "out"
    result = _hrsm("compare", str(source), "--quiet", "--out", str(out))
    assert result.returncode == 2
    assert (
        "[compare.hybrid]: controller.segments[0].skin: no such key in the scenario file"
        in result.stderr
    )
    assert not out.exists()
