"""Exceptions of :mod:`hrsm.tune` (a bad spec raises :class:`hrsm.sweep.SpecError`)."""

from __future__ import annotations

from hrsm.errors import HrsmError

__all__ = ["TuneError"]


class TuneError(HrsmError):
    """A study cannot go on: its baseline is unusable, or its folder holds another study.

    Args:
        where: The spec file or the study folder.
        problem: What is wrong and what to do.
    """

    def __init__(self, where: str, problem: str) -> None:
        self.where = where
        self.problem = problem
        super().__init__(f"{where}: {problem}")
