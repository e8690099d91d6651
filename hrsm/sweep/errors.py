"""Exceptions of :mod:`hrsm.sweep`."""

from __future__ import annotations

from hrsm.errors import HrsmError

__all__ = ["SpecError", "SweepFolderError"]


class SpecError(HrsmError, ValueError):
    """A sweep spec is unreadable or invalid; the message names the file and the key.

    Args:
        source: The spec file (or ``"<spec>"``).
        key: The offending key, e.g. ``"random.n"`` or ``"grid.object.mass"``.
        problem: What is wrong and what is allowed.
    """

    def __init__(self, source: str, key: str, problem: str) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        location = f" {key}:" if key else ""
        super().__init__(f"{source}:{location} {problem}")


class SweepFolderError(HrsmError):
    """The output folder holds another campaign (or something else) and cannot be resumed.

    Args:
        folder: The output folder.
        problem: What differs and what to do.
    """

    def __init__(self, folder: str, problem: str) -> None:
        self.folder = folder
        self.problem = problem
        super().__init__(f"{folder}: {problem}")
