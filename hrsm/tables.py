"""The TOML side of the frozen configuration dataclasses: their tables' types and shape.

A configuration dataclass (:mod:`hrsm.control.paper_config`, :mod:`hrsm.control.gains`,
:mod:`hrsm.sim.config`) is also the schema of its scenario-file table, one tier: its field
annotations use the types below (pydantic reads their constraints when a file is validated;
a dataclass built in Python ignores them and checks itself in ``__post_init__``), and
:func:`toml_table` declares how the table maps onto its fields. A scenario file writes a
term's gains flat in the term's table (``kp = 15.0`` in ``force``, not ``gains.kp``), gives
some keys that have a Python default, and names the cylinders it refers to (resolved by
:func:`named` from the validation context).

In the file a string, a bool, nan or inf where a number belongs is an error naming the key;
an int is accepted where a float belongs.
"""

from __future__ import annotations

import dataclasses
import itertools
import typing
from collections.abc import Callable, Mapping, Sequence
from typing import Annotated, Any, TypeVar

from pydantic import (
    AfterValidator,
    BeforeValidator,
    ConfigDict,
    Field,
    GetCoreSchemaHandler,
    Strict,
)
from pydantic.fields import FieldInfo
from pydantic_core import CoreSchema, PydanticCustomError, core_schema

from hrsm.errors import HrsmError

__all__ = [
    "Flag",
    "Gain",
    "Joints",
    "LinkNumber",
    "NonNegative",
    "Positive",
    "Real",
    "SchedulePairs",
    "Triple",
    "named",
    "parse_joint_list",
    "toml_table",
]

T = TypeVar("T", bound=type)


def parse_joint_list(value: object) -> list[int]:
    """``[1, 2, 3]``, ``"1-3"`` or ``["1-3", 7]`` -> ``[1, 2, 3, 7]`` (1-based numbers)."""
    items = value if isinstance(value, list | tuple) else [value]
    joints: list[int] = []
    for item in items:
        if isinstance(item, bool):
            raise ValueError(f"{item!r} is not a joint number")
        if isinstance(item, int):
            joints.append(item)
        elif isinstance(item, str) and "-" in item:
            first, _, last = item.partition("-")
            try:
                start, stop = int(first), int(last)
            except ValueError:
                raise ValueError(f"{item!r} is not a range such as '6-15'") from None
            if stop < start:
                raise ValueError(f"range {item!r} runs backwards")
            joints.extend(range(start, stop + 1))
        elif isinstance(item, str) and item.strip().isdigit():
            joints.append(int(item))
        else:
            raise ValueError(f"{item!r} is not a joint number or a range such as '6-15'")
    if len(set(joints)) != len(joints):
        raise ValueError(f"joints {joints} repeat")
    if any(j < 1 for j in joints):
        raise ValueError(f"joint numbers start at 1, got {joints}")
    return joints


#: A finite number.
Real = Annotated[float, Strict(), Field(allow_inf_nan=False)]
#: A finite number > 0.
Positive = Annotated[float, Strict(), Field(gt=0.0, allow_inf_nan=False)]
#: A finite number >= 0.
NonNegative = Annotated[float, Strict(), Field(ge=0.0, allow_inf_nan=False)]
#: ``true`` or ``false``.
Flag = Annotated[bool, Strict()]
#: A link or joint number (1-based).
LinkNumber = Annotated[int, Strict(), Field(ge=1)]
#: Joint or link numbers: an array of integers or range strings such as ``"6-15"``.
Joints = Annotated[tuple[int, ...], BeforeValidator(parse_joint_list)]
#: Three finite numbers (a world vector, per-axis gains).
Triple = tuple[Real, Real, Real]
#: One gain > 0, or one per joint.
Gain = Positive | tuple[Positive, ...]


def _increasing_times(value: list[list[float]]) -> list[list[float]]:
    times = [t for t, _ in value]
    if any(b <= a for a, b in itertools.pairwise(times)):
        raise ValueError(f"schedule times {times} must increase")
    return value


#: F_d(t) as ``[[t_start, F_d], ...]`` [s, N], t_start increasing.
SchedulePairs = Annotated[
    list[Annotated[list[Real], Field(min_length=2, max_length=2)]],
    Field(min_length=1, description="[[t_start, F_d], ...] with t_start increasing"),
    AfterValidator(_increasing_times),
]


def named(key: str, what: str) -> Callable[[object, Any], Any]:
    """A validator of a name: the object ``info.context[key][name]`` (``what``: for errors).

    For ``Annotated[Cylinder, PlainValidator(named("cylinders", "obstacle or object"))]``:
    the file gives a name, the configuration holds the object; an object is kept as it is.
    """

    def resolve(value: object, info: Any) -> Any:
        if not isinstance(value, str):
            return value
        context = info.context if isinstance(info.context, Mapping) else {}
        objects = context.get(key, {})
        if value not in objects:
            raise PydanticCustomError(
                "unknown_name", "no {what} named {name}", {"what": what, "name": repr(value)}
            )
        return objects[value]

    return resolve


def _keys(group: type) -> dict[str, str]:
    """TOML key -> attribute of a dataclass's fields (a ``validation_alias`` renames one)."""
    hints = typing.get_type_hints(group, include_extras=True)
    keys = {}
    for item in dataclasses.fields(group):
        alias = next(
            (
                info.validation_alias
                for info in getattr(hints[item.name], "__metadata__", ())
                if isinstance(info, FieldInfo) and isinstance(info.validation_alias, str)
            ),
            item.name,
        )
        keys[alias] = item.name
    return keys


def _table_schema(
    cls: type,
    handler: GetCoreSchemaHandler,
    groups: Mapping[str, type],
    required: Sequence[str],
    reshape: Callable[[dict[str, Any], Any], dict[str, Any]] | None,
) -> CoreSchema:
    schema = handler(cls)
    flat = {name: _keys(group) for name, group in groups.items()}
    known = set(_keys(cls)).union(*flat.values())

    def before(data: Any, info: Any) -> Any:
        if not isinstance(data, dict):
            return data
        missing = [key for key in required if key not in data]
        if missing and set(data) <= known:  # else a misspelt key: named as unknown first
            raise PydanticCustomError("missing_key", "missing key", {"key": missing[0]})
        table = dict(data)
        for name, keys in flat.items():
            if name not in table:  # given as its own table: the attributes' shape, kept
                table[name] = {key: table.pop(key) for key in list(table) if key in keys}
        return table if reshape is None else reshape(table, info)

    def checked(data: Any, validate: Callable[[Any], Any]) -> Any:
        try:
            return validate(data)
        except HrsmError as error:  # one that is not a ValueError (pydantic reports those)
            message = {"message": str(error)}
            raise PydanticCustomError("invalid_parameter", "{message}", message) from None

    return core_schema.with_info_before_validator_function(
        before, core_schema.no_info_wrap_validator_function(checked, schema)
    )


def toml_table(
    *,
    groups: Mapping[str, type] | None = None,
    required: Sequence[str] = (),
    reshape: Callable[[dict[str, Any], Any], dict[str, Any]] | None = None,
) -> Callable[[T], T]:
    """Class decorator: a configuration dataclass read from a TOML table.

    The table holds the dataclass's fields (under their ``validation_alias``, if any; an
    unknown key is an error) and, written flat beside them, the fields of each ``groups``
    dataclass (attribute -> class: the ``gains`` of a term; a table that gives the group as
    its own sub-table is read as it is); ``required`` keys must be given
    (a Python default does not apply to the file); ``reshape(table, info)`` moves or
    resolves what else differs (``info.context`` holds the file's names).
    """

    def decorate(cls: T) -> T:
        def schema(klass: type, source: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
            return _table_schema(klass, handler, groups or {}, required, reshape)

        cls.__pydantic_config__ = ConfigDict(extra="forbid")  # type: ignore[attr-defined]
        cls.__get_pydantic_core_schema__ = classmethod(schema)  # type: ignore[attr-defined]
        return cls

    return decorate
