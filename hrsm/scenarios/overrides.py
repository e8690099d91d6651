"""Dotted scenario keys: ``controller.segments[0].impedance.damping`` on raw TOML data.

A key is written the way the scenario schema's error messages print a location
(:func:`hrsm.scenarios.loader.parse_scenario`): table names joined by ``.``, list items as
``[i]`` (0-based). Overrides are applied to the scenario file's raw TOML data (plain dicts and
lists), which is then validated by the schema like a file, so a bad value is reported under
the same key. Used by the sweep's points (:mod:`hrsm.sweep.spec`) and by a scenario file's
own ``[compare]`` arms (:mod:`hrsm.scenarios.arms`).
"""

from __future__ import annotations

import copy
import re
from collections.abc import Mapping
from typing import Any

from hrsm.errors import ScenarioError

__all__ = ["apply_overrides", "format_key", "parse_key", "set_value", "unset_value"]

_NAME = re.compile(r"[A-Za-z0-9_\-]+")
_INDEX = re.compile(r"\[(\d+)\]")

Path = tuple[str | int, ...]


def parse_key(key: str, source: str = "<sweep>") -> Path:
    """``"obstacles[0].center[2]"`` -> ``("obstacles", 0, "center", 2)``.

    Raises:
        ScenarioError: the key is not names joined by dots with optional ``[i]`` suffixes.
    """
    path: list[str | int] = []
    position = 0
    expect_name = True
    while position < len(key):
        if expect_name:
            match = _NAME.match(key, position)
            if match is None:
                break
            path.append(match.group())
            position = match.end()
            expect_name = False
        elif key[position] == ".":
            position += 1
            expect_name = True
        else:
            match = _INDEX.match(key, position)
            if match is None:
                break
            path.append(int(match.group(1)))
            position = match.end()
    if position != len(key) or expect_name or not path:
        raise ScenarioError(
            source,
            key,
            "not a scenario key: expected names joined by '.', list items as [i], "
            "e.g. 'controller.segments[0].impedance.damping'",
        )
    return tuple(path)


def format_key(path: Path) -> str:
    """Inverse of :func:`parse_key` (the loader's location format)."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + part
    return text


def _parent(data: dict[str, Any], path: Path, source: str) -> Any:
    """The table or list holding ``path``'s last part; every part before it must exist."""
    node: Any = data
    for depth, part in enumerate(path):
        here = format_key(path[: depth + 1])
        if isinstance(part, int):
            if not isinstance(node, list):
                raise ScenarioError(source, here, f"{format_key(path[:depth])} is not a list")
            if part >= len(node):
                raise ScenarioError(
                    source, here, f"no item {part}: the list has {len(node)} item(s)"
                )
        else:
            if not isinstance(node, dict):
                where = format_key(path[:depth])
                raise ScenarioError(source, here, f"{where} is not a table")
            if depth < len(path) - 1 and part not in node:
                raise ScenarioError(source, here, "no such table or list in the scenario file")
        if depth == len(path) - 1:
            return node
        node = node[part]
    raise AssertionError("unreachable: a parsed key has at least one part")


def set_value(data: dict[str, Any], key: str, value: Any, source: str = "<scenario>") -> None:
    """Set ``key`` in raw scenario data, in place.

    Every table and list on the way must exist in the file (a missing table would only be
    reported later as missing keys); the last name may be new, so that a misspelt key is
    reported by the schema as ``unknown key``.

    Args:
        data: The scenario file's TOML data (``tomllib.loads``).
        key: Dotted key with ``[i]`` list items.
        value: A TOML value (bool, int, float, str, list or table).
        source: The file, for messages.

    Raises:
        ScenarioError: the key is malformed, or a table or list item on its way does not exist.
    """
    path = parse_key(key, source)
    _parent(data, path, source)[path[-1]] = value


def unset_value(data: dict[str, Any], key: str, source: str = "<scenario>") -> None:
    """Remove the entry ``key`` of a table in raw scenario data, in place.

    The key must be in the file (removing what is not there is a mistake to report, not a
    no-op), and it must name a table's entry: a list item cannot be removed (the items after
    it would change their index).

    Args:
        data: The scenario file's TOML data (``tomllib.loads``).
        key: Dotted key with ``[i]`` list items on the way, e.g.
            ``"controller.segments[0].skin"``.
        source: The file, for messages.

    Raises:
        ScenarioError: the key is malformed, names a list item, or is not in the file.
    """
    path = parse_key(key, source)
    if isinstance(path[-1], int):
        raise ScenarioError(source, key, "a list item cannot be removed, only a table's key")
    parent = _parent(data, path, source)
    if path[-1] not in parent:
        raise ScenarioError(source, key, "no such key in the scenario file: nothing to remove")
    del parent[path[-1]]


def apply_overrides(
    data: Mapping[str, Any], overrides: Mapping[str, Any], source: str = "<scenario>"
) -> dict[str, Any]:
    """A deep copy of ``data`` with every ``key = value`` of ``overrides`` set, in order."""
    result = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        set_value(result, key, copy.deepcopy(value), source)
    return result
