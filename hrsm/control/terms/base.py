"""What a term of eq. (64) is, and the closest points the geometric terms share per tick.

A :class:`Term` maps the tick's :class:`~hrsm.control.state.ControlState` and read-only
:class:`~hrsm.interface.Measurement` to a joint torque [N m], shape (n_links,). Its
configuration is frozen at construction (a ``*Config`` of :mod:`hrsm.control.paper_config`);
what it remembers between ticks (latches, integrals, the impedance state) is its run-time
state, cleared by :meth:`Term.reset`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from itertools import pairwise
from typing import Any

import numpy as np

from hrsm.control.state import ControlState
from hrsm.geometry import closest_points_of_segment_stack_into
from hrsm.interface import Measurement

__all__ = ["ClosestPointBatch", "Term"]


class Term(ABC):
    """One term of eq. (64).

    Attributes:
        needs_link_axes: The term reads every link's axis (the controller then takes them
            once, before any term, so all terms of a tick read the same arrays).
    """

    needs_link_axes = False

    @abstractmethod
    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """The term's joint torque [N m] at this tick, shape (n_links,)."""

    def signals(self) -> dict[str, Any]:
        """The term's logged values of the last tick (fixed shapes); none by default."""
        return {}

    def summary(self) -> dict[str, Any]:
        """The term's counters and latches of the run so far (JSON-able); none by default."""
        return {}

    def reset(self) -> None:  # noqa: B027 (a stateless term has nothing to forget)
        """Forget the run-time state (latches, integrals, impedance); nothing by default."""

    @property
    def primary_rows(self) -> tuple[np.ndarray, ...]:
        """Rows of the primary-task Jacobian J_aug this term imposed at the last tick."""
        return ()


class ClosestPointBatch:
    """The closest points of all registered segment queries, in one compiled call per tick.

    The terms register their query builders once, each with its fixed number of pairs; the
    first :meth:`points` of a tick has every builder write its pairs [a0, a1, b0, b1] into its
    part of one preallocated stack (``build(state, out)``, out of shape (4, size, 3)) and
    answers all of them with :func:`~hrsm.geometry.closest_points_of_segment_stack_into`
    (numba, no allocation). Each slot's points are a fixed view of the output, overwritten at
    the next tick (copy to keep them).
    """

    def __init__(self) -> None:
        self._builders: list[Callable[[ControlState, np.ndarray], None]] = []
        self._sizes: list[int] = []
        self._state: ControlState | None = None
        self._stamp = -1
        self._parts: list[np.ndarray] = []
        self._points: list[np.ndarray] = []

    def add(self, build: Callable[[ControlState, np.ndarray], None], size: int) -> int:
        """Register a builder writing ``size`` segment pairs in place; returns its slot."""
        self._builders.append(build)
        self._sizes.append(int(size))
        total = sum(self._sizes)
        self._stack, self._out = np.zeros((4, total, 3)), np.zeros((2, total, 3))
        bounds = np.cumsum([0, *self._sizes])
        parts = [slice(begin, end) for begin, end in pairwise(bounds)]
        self._parts = [self._stack[:, part] for part in parts]
        self._points = [self._out[:, part] for part in parts]
        self._state = None
        return len(self._builders) - 1

    def points(self, slot: int, state: ControlState) -> np.ndarray:
        """[p_a, p_b], shape (2, m, 3), of the slot's queries at ``state``."""
        if self._state is not state or self._stamp != state.stamp:
            for build, part in zip(self._builders, self._parts, strict=True):
                build(state, part)
            closest_points_of_segment_stack_into(self._stack, self._out)
            self._state, self._stamp = state, state.stamp
        return self._points[slot]
