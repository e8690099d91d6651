"""Exceptions raised by hrsm.

Every failure hrsm detects raises a subclass of :class:`HrsmError`. Messages name the
field, the offending value and what is allowed, so a user can fix the input without reading
a traceback from deep inside numpy or Pinocchio.
"""

from __future__ import annotations

from typing import ClassVar

__all__ = [
    "FileKeyError",
    "GeometryError",
    "HrsmError",
    "HrsmWarning",
    "InvalidParameterError",
    "InvalidStateError",
    "RunFolderError",
    "RunInterrupted",
    "ScenarioError",
    "SimulationDiverged",
    "Terminated",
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


class FileKeyError(HrsmError):
    """An input file is unreadable or invalid; the message names the file and the key.

    Args:
        source: The file (or its name).
        key: Dotted path of the offending key, e.g. ``"controller.segments[0].kp"``.
        problem: What is wrong and what is allowed.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        location = f" {key}:" if key else ""
        super().__init__(f"{source}:{location} {problem}")


class ScenarioError(FileKeyError):
    """A scenario file is unreadable or invalid (the file and the key are named)."""


class RunFolderError(HrsmError):
    """A run cannot be written where it was asked to go (checked before simulating).

    Args:
        path: The requested run folder.
        problem: What is wrong (a file, not a run folder, not writable) and what to do.
    """

    def __init__(self, path: str, problem: str) -> None:
        self.path = path
        self.problem = problem
        super().__init__(f"run folder {path!r}: {problem}")


class RunInterrupted(KeyboardInterrupt):
    """A run was stopped by SIGINT (Ctrl-C) or SIGTERM; what it had was saved.

    A :class:`KeyboardInterrupt`, so code that catches Ctrl-C keeps working; it carries where
    the partial run is and which signal stopped it.

    Attributes:
        time: Simulated time reached [s].
        signal_name: ``"SIGINT"`` or ``"SIGTERM"``.
        result: The partial :class:`hrsm.sim.RunResult`.
        path: The run folder holding the partial run, or None when nothing was saved.
    """

    #: Exit codes of the shell convention 128 + signal number.
    EXIT_CODES: ClassVar[dict[str, int]] = {"SIGINT": 130, "SIGTERM": 143}

    def __init__(
        self,
        time: float,
        signal_name: str = "SIGINT",
        result: object | None = None,
        path: object | None = None,
    ) -> None:
        self.time = time
        self.signal_name = signal_name
        self.result = result
        self.path = path
        super().__init__(f"interrupted by {signal_name} at t = {time:.6f} s")

    @property
    def exit_code(self) -> int:
        """130 for SIGINT, 143 for SIGTERM."""
        return self.EXIT_CODES.get(self.signal_name, 130)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C (see :func:`hrsm.sim.interrupts.sigterm_as_interrupt`)."""
