"""The shipped gentle scenarios differ from the paper's only in controller keys and claims."""

from __future__ import annotations

import tomllib

import pytest

from hrsm.scenarios import build_scenario, load_scenario
from hrsm.scenarios.arms import arm_scenarios
from hrsm.scenarios.loader import packaged_scenario_path

#: What a gentle file may change: its name, description, header and these tables.
CHANGED = {"name", "description", "controller", "claims", "compare"}


def _table(name: str) -> dict:
    return tomllib.loads(packaged_scenario_path(name).read_text(encoding="utf-8"))


@pytest.mark.parametrize("base", ["scenario1", "scenario2"])
def test_a_gentle_file_changes_only_the_controller_and_the_claims(base: str) -> None:
    paper, gentle = _table(base), _table(f"{base}_gentle")
    for key in (set(paper) | set(gentle)) - CHANGED:
        assert paper.get(key) == gentle.get(key), f"{base}_gentle changes [{key}]"
    segment = gentle["controller"]["segments"][0]
    assert segment["force"]["law"] == "target_impedance"
    assert segment["skin"]["sensing"] == "contact"
    assert gentle["controller"]["impedance"] is False
    assert gentle["compare"]["arms"] == ["gentle", "hybrid"]


@pytest.mark.parametrize("base", ["scenario1", "scenario2"])
def test_the_hybrid_arm_is_the_gentle_file_without_its_laws(base: str) -> None:
    path = packaged_scenario_path(f"{base}_gentle")
    arms = {arm.name: arm.scenario for arm in arm_scenarios(load_scenario(path), str(path))}
    gentle, hybrid = arms["gentle"], arms["hybrid"]
    gentle_segment, hybrid_segment = gentle.controller.segments[0], hybrid.controller.segments[0]
    assert gentle_segment.skin is not None and hybrid_segment.skin is None
    assert (gentle_segment.force.law, hybrid_segment.force.law) == ("target_impedance", "pi")
    assert hybrid_segment.force.approach_speed == gentle_segment.force.approach_speed == 0.02
    controller = build_scenario(gentle, f"{base}_gentle").controller
    assert controller.config.segments[0].skin.window == 1e-3
