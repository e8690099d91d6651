"""Read a scenario: a packaged name (``scenario1``, ``scenario2``) or a path to a TOML file."""

from __future__ import annotations

import os
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from hrsm.errors import HrsmError, ScenarioError
from hrsm.scenarios.schema import ScenarioFile

__all__ = ["PACKAGED_SCENARIOS", "load_scenario", "packaged_scenario_path", "parse_scenario"]

#: Names of the scenario files shipped with hrsm (``hrsm/scenarios/<name>.toml``).
PACKAGED_SCENARIOS = (
    "scenario1",
    "scenario2",
    "scenario1_tuned",
    "scenario1_gentle",
    "scenario2_gentle",
)


def packaged_scenario_path(name: str) -> Path:
    """Path of a shipped scenario file."""
    if name not in PACKAGED_SCENARIOS:
        raise ScenarioError(name, "", f"unknown scenario; expected one of {PACKAGED_SCENARIOS}")
    return Path(str(resources.files("hrsm.scenarios").joinpath(f"{name}.toml")))


def _location(loc: tuple[object, ...], data: object, last: bool = True) -> str:
    """The dotted key of a pydantic error location, read along the file's data.

    Pydantic adds parts that are not keys of the file: the tag of a discriminated union
    (``tasks[1].contact_force.damping``), the member of a plain union (``kp.float``), the
    nested configuration a table's flat keys fill (``force.gains.kp``). A part is kept when it
    is a key of the table it reads (or, with ``last``, the last part: a missing key).
    """
    text = ""
    node = data
    for index, part in enumerate(loc):
        if isinstance(part, int):
            text += f"[{part}]"
            node = node[part] if isinstance(node, list) and -len(node) <= part < len(node) else None
        elif isinstance(node, dict) and (part in node or (last and index == len(loc) - 1)):
            text += ("." if text else "") + str(part)
            node = node.get(part)
    return text


#: Problem kinds that mean a key the table does not have (pydantic models, dataclasses).
_UNKNOWN = ("extra_forbidden", "unexpected_keyword_argument")
#: Problem kinds whose message names the value itself (a configuration's own check).
_OWN_MESSAGE = ("invalid_parameter", "unknown_name", "no_object")
#: Order of the problems reported first (default 1).
_RANK = {"extra_forbidden": 0, "unexpected_keyword_argument": 0, "unknown_name": 2, "no_object": 2}


def _key(problem: Any, data: object) -> str:
    """The dotted key of the file that a pydantic problem is about."""
    return _location(tuple(problem["loc"]), data, not _own_message(problem))


def _own_message(problem: Any) -> bool:
    """Whether a problem's message names the field and the value (a configuration's check)."""
    error = (problem.get("ctx") or {}).get("error")
    return problem["type"] in _OWN_MESSAGE or isinstance(error, HrsmError)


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
        # a misspelt key shows up as "unknown" and "missing": name the misspelling first; a
        # name that resolves to nothing last (the obstacle it names may be the problem)
        problems.sort(key=lambda problem: _RANK.get(problem["type"], 1))
        # one problem per key (each member of a union such as "kp = 15 or [15, ...]" fails)
        keys = [_key(problem, data) for problem in problems]
        problems = [p for i, p in enumerate(problems) if keys[i] not in keys[:i]]
        first = problems[0]
        key = _key(first, data)
        kind = first["type"]
        context = first.get("ctx") or {}
        if kind == "missing":
            message = "missing key"
        elif kind == "missing_key":
            key += ("." if key else "") + str(context.get("key"))
            message = "missing key"
        elif kind in _UNKNOWN:
            message = "unknown key"
        elif _own_message(first):
            error = context.get("error")
            message = str(error) if isinstance(error, HrsmError) else first["msg"]
        elif kind in ("union_tag_invalid", "union_tag_not_found"):
            discriminator = str(context.get("discriminator", "")).strip("'")
            key += f".{discriminator}"
            message = (
                "missing key"
                if kind == "union_tag_not_found"
                else f"{context.get('tag')!r} is not one of {context.get('expected_tags')}"
            )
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
