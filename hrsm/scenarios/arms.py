"""The two arms of a scenario file's own ``[compare]``: each the file with its changes applied.

An arm's scenario is the file with the arm's ``unset`` keys removed, then its ``set`` keys
set (:mod:`hrsm.scenarios.overrides`, the sweep's syntax), without ``[compare]`` and
``[[claims]]`` (they are the comparison's, not a run's), validated and built as ``hrsm run``
does: :func:`arm_scenarios` checks both arms before either runs. Its text is what the arm's
run folder keeps as ``scenario.toml`` (``hrsm run DIR/<arm>/scenario.toml`` runs it again).
"""

from __future__ import annotations

import copy
from typing import Any, NamedTuple

import tomli_w

from hrsm.errors import ScenarioError
from hrsm.scenarios.builder import build_scenario
from hrsm.scenarios.loader import parse_scenario
from hrsm.scenarios.overrides import set_value, unset_value
from hrsm.scenarios.schema import CompareArmSection, ScenarioFile

__all__ = ["ArmScenario", "arm_scenario", "arm_scenarios"]

#: The tables an arm's scenario leaves out.
_COMPARISON_TABLES = ("compare", "claims")


class ArmScenario(NamedTuple):
    """One arm of ``[compare]``, ready to run.

    Attributes:
        name: The arm's name (its run folder).
        scenario: The arm's validated scenario.
        text: The same as a TOML file.
        changes: What the arm changes in the file (recorded in its run.json).
    """

    name: str
    scenario: ScenarioFile
    text: str
    changes: CompareArmSection

    def record(self) -> dict[str, Any]:
        """What the arm's run.json records under ``description.compare_arm``."""
        return {"name": self.name, "unset": list(self.changes.unset), "set": self.changes.set}


def _name_key(error: ScenarioError, keys: list[str]) -> ScenarioError:
    """Report a bad value under the arm's key (pydantic adds union tags to the location)."""
    for key in keys:
        if error.key == key or error.key.startswith((f"{key}.", f"{key}[")):
            return ScenarioError(error.source, key, error.problem)
    return error


def arm_scenario(scenario: ScenarioFile, source: str, arm: str) -> ArmScenario:
    """The scenario of ``arm`` of ``scenario.compare``, validated and built as by ``hrsm run``.

    Raises:
        ScenarioError: a key of the arm is not in the file, or the arm's scenario is invalid;
            the source names the file and the arm (``my.toml [compare.hybrid]``).
    """
    if scenario.compare is None:
        raise ScenarioError(source, "compare", "the file has no [compare] table")
    changes = scenario.compare.changes(arm)
    where = f"{source} [compare.{arm}]"
    data = {k: v for k, v in scenario.data.items() if k not in _COMPARISON_TABLES}
    for key in changes.unset:
        unset_value(data, key, where)
    for key, value in changes.set.items():
        set_value(data, key, copy.deepcopy(value), where)
    text = tomli_w.dumps(data)
    try:
        validated = parse_scenario(text, where)
        build_scenario(validated, where)  # the model's own checks, before any run starts
    except ScenarioError as error:
        raise _name_key(error, [*changes.set, *changes.unset]) from None
    return ArmScenario(arm, validated, text, changes)


def arm_scenarios(scenario: ScenarioFile, source: str) -> tuple[ArmScenario, ArmScenario]:
    """Both arms of ``scenario.compare``, in its order (see :func:`arm_scenario`)."""
    if scenario.compare is None:
        raise ScenarioError(source, "compare", "the file has no [compare] table")
    first, second = (arm_scenario(scenario, source, arm) for arm in scenario.compare.arms)
    return first, second
