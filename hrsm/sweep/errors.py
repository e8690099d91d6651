"""Exceptions of :mod:`hrsm.sweep`."""

from __future__ import annotations

from hrsm.errors import FileKeyError, HrsmError

__all__ = ["SpecError", "SweepFolderError"]


class SpecError(FileKeyError, ValueError):
    """A sweep (or tune) spec is unreadable or invalid; the file and the key are named.

    The key is e.g. ``"random.n"`` or ``"grid.object.mass"``; the source ``"<spec>"`` for a
    spec given as data.
    """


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
