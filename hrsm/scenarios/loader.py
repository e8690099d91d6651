"""Read a scenario: a packaged name (``scenario1``, ``scenario2``) or a path to a TOML file."""

from __future__ import annotations

import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any, get_args

from pydantic import BaseModel, ValidationError

from hrsm.errors import ScenarioError
from hrsm.scenarios.schema import ScenarioFile

__all__ = ["PACKAGED_SCENARIOS", "load_scenario", "packaged_scenario_path", "parse_scenario"]

#: Names of the scenario files shipped with hrsm (``hrsm/scenarios/<name>.toml``).
PACKAGED_SCENARIOS = ("scenario1", "scenario2")


def packaged_scenario_path(name: str) -> Path:
    """Path of a shipped scenario file."""
    if name not in PACKAGED_SCENARIOS:
        raise ScenarioError(name, "", f"unknown scenario; expected one of {PACKAGED_SCENARIOS}")
    return Path(str(resources.files("hrsm.scenarios").joinpath(f"{name}.toml")))


def _field_names(model: type[BaseModel], seen: set[type] | None = None) -> set[str]:
    """Every field name of ``model`` and of the models nested in it."""
    seen = set() if seen is None else seen
    if model in seen:
        return set()
    seen.add(model)
    names = set(model.model_fields)
    for field in model.model_fields.values():
        for kind in _nested_types(field.annotation):
            if isinstance(kind, type) and issubclass(kind, BaseModel):
                names |= _field_names(kind, seen)
    return names


def _nested_types(annotation: object) -> list[object]:
    found = [annotation]
    for argument in get_args(annotation):
        found += _nested_types(argument)
    return found


def _location(loc: tuple[object, ...], unknown: bool = False) -> str:
    """Dotted key of a pydantic error location, without union-member tags.

    pydantic names the union member that failed (``kd.constrained-float``,
    ``kd.list[constrained-float]``); the file has only ``kd``. A part is kept when it is a
    field name of the schema, an index, or a key of a table of numbers (joint angles); the
    last part of an ``unknown`` key (a misspelling) is kept too.
    """
    names = _field_names(ScenarioFile)
    text = ""
    previous: object = None
    for index, part in enumerate(loc):
        last = unknown and index == len(loc) - 1
        if isinstance(part, int):
            text += f"[{part}]"
        elif part in names or previous == "joint_angles_deg" or last:
            text += ("." if text else "") + str(part)
        else:
            continue
        previous = part
    return text


def _key(problem: Any) -> str:
    """The dotted key a pydantic problem is about."""
    return _location(tuple(problem["loc"]), unknown=problem["type"] == "extra_forbidden")


def parse_scenario(text: str, source: str = "<string>") -> ScenarioFile:
    """Validate TOML text as a scenario.

    Raises:
        ScenarioError: a TOML syntax error, or the first invalid, missing or unknown key
            (with the number of further problems).
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(source, "", f"TOML syntax error: {error}") from None
    try:
        return ScenarioFile.model_validate(data)
    except ValidationError as error:
        problems = error.errors(include_url=False)
        # a misspelt key shows up as "unknown" and "missing": name the misspelling first
        problems.sort(key=lambda problem: problem["type"] != "extra_forbidden")
        # one problem per key (each member of a union such as "kp = 15 or [15, ...]" fails)
        keys = [_key(problem) for problem in problems]
        problems = [p for i, p in enumerate(problems) if keys[i] not in keys[:i]]
        first = problems[0]
        key = _key(first)
        kind = first["type"]
        if kind == "missing":
            message = "missing key"
        elif kind == "extra_forbidden":
            message = "unknown key"
        else:
            message = f"{first['msg']} (got {first.get('input')!r})"
        more = len(problems) - 1
        if more:
            message += f" [and {more} more problem{'s' if more > 1 else ''}]"
        raise ScenarioError(source, key, message) from None


def load_scenario(source: str | os.PathLike[str]) -> ScenarioFile:
    """Load ``scenario1``/``scenario2`` or a TOML file path.

    Raises:
        ScenarioError: the file cannot be read or is invalid (the message names the key).
    """
    name = str(source)
    path = packaged_scenario_path(name) if name in PACKAGED_SCENARIOS else Path(name)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise ScenarioError(
            name, "", f"cannot be read ({error.strerror}); expected a path or {PACKAGED_SCENARIOS}"
        ) from None
    except UnicodeDecodeError as error:
        raise ScenarioError(
            name, "", f"is not a UTF-8 text file (byte {error.start}): expected a TOML file"
        ) from None
    return parse_scenario(text, str(path) if name not in PACKAGED_SCENARIOS else f"{name}.toml")
