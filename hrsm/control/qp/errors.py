"""Exceptions of the task-priority QP controller.

Every failure the QP layer detects raises a subclass of :class:`QPError`, itself an
:class:`hrsm.errors.HrsmError`. :class:`~hrsm.control.qp.priority.TaskCascade.solve` never lets
them escape: it records them (``failures``, ``events``, ``last_error``) and holds the previous
command instead, so a control loop keeps running.
"""

from __future__ import annotations

from typing import Any

from hrsm.errors import HrsmError

__all__ = ["QPDimensionError", "QPError", "QPInputError", "QPSolveError"]


class QPError(HrsmError):
    """Base class of every error of :mod:`hrsm.control.qp`."""


class QPInputError(QPError, ValueError):
    """A QP input (a task, a limit or an assembled array) holds NaN or an infinite value.

    Args:
        level: Priority level (0 = highest) whose problem was being built; -1 for the hard
            constraints shared by every level.
        array: What holds the bad value, e.g. ``"H"``, ``"C"`` or ``"PointTask('tip').b"``.
        rows: The offending rows (first few), for post-mortem.
        allowed: What would have been accepted.
    """

    def __init__(
        self,
        level: int,
        array: str,
        rows: list[int] | None = None,
        allowed: str = "finite values",
    ) -> None:
        self.level = level
        self.array = array
        self.rows = [] if rows is None else list(rows)
        self.allowed = allowed
        where = f" at rows {self.rows}" if self.rows else ""
        owner = "hard constraints" if level < 0 else f"QP level {level}"
        super().__init__(f"{owner}: {array} is invalid{where}: expected {allowed}")


class QPDimensionError(QPError, ValueError):
    """A task or limit returned arrays of the wrong shape, or more rows than were reserved.

    Args:
        what: The array, e.g. ``"JointTrajectoryTask(joints=[1, 2]).A"``.
        shape: The shape it had.
        expected: The shape (or bound) that was expected.
    """

    def __init__(self, what: str, shape: object, expected: str) -> None:
        self.what = what
        self.shape = shape
        self.expected = expected
        super().__init__(f"{what} has shape {shape}: expected {expected}")


class QPSolveError(QPError):
    """ProxSuite did not solve a level (pink's ``NoSolutionFound``): problem and status kept.

    Args:
        level: Priority level (0 = highest).
        status: ProxSuite's status name, e.g. ``"PROXQP_MAX_ITER_REACHED"``.
        problem: The :class:`~hrsm.control.qp.problem.LevelProblem` that failed.
        iterations: Iterations ProxSuite ran.
    """

    def __init__(self, level: int, status: str, problem: Any = None, iterations: int = 0) -> None:
        self.level = level
        self.status = status
        self.problem = problem
        self.iterations = iterations
        super().__init__(f"QP level {level} not solved: {status} after {iterations} iterations")
