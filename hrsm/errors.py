"""Exceptions raised by hrsm.

Every failure hrsm detects raises a subclass of :class:`HrsmError`. Messages name the
field, the offending value and what is allowed, so a user can fix the input without reading
a traceback from deep inside numpy or Pinocchio.
"""

from __future__ import annotations

__all__ = [
    "GeometryError",
    "HrsmError",
    "HrsmWarning",
    "InvalidParameterError",
    "InvalidStateError",
    "ScenarioError",
    "SimulationDiverged",
    "UrdfError",
]


class HrsmError(Exception):
    """Base class of every error hrsm raises."""


class HrsmWarning(UserWarning):
    """Base class of every warning hrsm emits (for example a non-unit joint axis)."""


class _FieldError(HrsmError, ValueError):
    """A named field has a value outside what is allowed (shared by the two errors below).

    Args:
        field: Dotted name of the field, e.g. ``"link.mass"`` or ``"q"``.
        value: The value that was given.
        allowed: What would have been accepted, in words, e.g. ``"a finite number > 0"``.
    """

    def __init__(self, field: str, value: object, allowed: str) -> None:
        self.field = field
        self.value = value
        self.allowed = allowed
        super().__init__(f"{field} = {value!r} is invalid: expected {allowed}")


class InvalidParameterError(_FieldError):
    """A parameter is out of its allowed range, of the wrong shape, or not finite."""


class InvalidStateError(_FieldError):
    """A configuration or velocity is malformed (shape, NaN, non-unit quaternion)."""


class UrdfError(HrsmError):
    """A URDF file is unsafe, unparsable, or describes a non-physical model.

    Args:
        source: The file path or ``"<string>"``.
        problem: What is wrong, naming the element and the value.
    """

    def __init__(self, source: str, problem: str) -> None:
        self.source = source
        self.problem = problem
        super().__init__(f"URDF {source}: {problem}")


class GeometryError(InvalidStateError):
    """Contact geometry cannot be evaluated: a non-finite pose or a degenerate distance query.

    Raised instead of letting coal return a distance of 0 with NaN witness points.

    Args:
        field: What was being evaluated, e.g. ``"q"`` or ``"segment endpoints"``.
        value: The offending value.
        allowed: What would have been accepted.
    """


class SimulationDiverged(HrsmError):  # noqa: N818 - the name the issue tracker uses
    """The simulation left its valid domain; the log up to ``time`` was kept.

    Attributes:
        time: Simulated time of the failed check [s].
        cause: What failed (non-finite state, bound, quaternion norm, penetration).
        result: The partial :class:`hrsm.sim.RunResult` (saved when an output folder was given).
    """

    def __init__(self, time: float, cause: str, result: object | None = None) -> None:
        self.time = time
        self.cause = cause
        self.result = result
        super().__init__(f"simulation diverged at t = {time:.6f} s: {cause}")


class ScenarioError(HrsmError):
    """A scenario file is unreadable or invalid; the message names the file and the key.

    Args:
        source: The file (or scenario name).
        key: Dotted path of the offending key, e.g. ``"controller.segments[0].kp"``.
        problem: What is wrong and what is allowed.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        location = f" {key}:" if key else ""
        super().__init__(f"{source}:{location} {problem}")
