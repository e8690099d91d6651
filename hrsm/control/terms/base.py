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

    The terms register their query builders once; the first :meth:`points` of a tick has
    every builder write its pairs into its part of one preallocated stack and answers all of
    them with :func:`~hrsm.geometry.closest_points_of_segment_stack_into` (numba, no
    allocation). A builder registered with its ``size`` writes in place (``build(state,
    out)``, out of shape (4, size, 3)); one without returns its (4, m, 3) queries, copied in
    (the stack is reallocated when the sizes change). Each slot's points are a fixed view of
    the output, overwritten at the next tick (copy to keep them).
    """

    def __init__(self) -> None:
        self._builders: list[Callable[..., Any]] = []
        self._fixed: list[int | None] = []
        self._state: ControlState | None = None
        self._stamp = -1
        self._sizes: tuple[int, ...] = ()
        self._stack = np.zeros((4, 0, 3))
        self._out = np.zeros((2, 0, 3))
        self._slices: list[slice] = []
        self._parts: list[np.ndarray] = []
        self._points: list[np.ndarray] = []

    def add(self, queries: Callable[..., Any], size: int | None = None) -> int:
        """Register a builder of segment pairs [a0, a1, b0, b1]; returns its slot.

        Args:
            queries: ``queries(state) -> (4, m, 3)`` when ``size`` is None, else
                ``queries(state, out)`` filling ``out`` of shape (4, size, 3) in place.
            size: The fixed number of pairs of an in-place builder.
        """
        self._builders.append(queries)
        self._fixed.append(None if size is None else int(size))
        self._sizes = ()  # the layout is rebuilt at the next tick
        return len(self._builders) - 1

    def _layout(self, sizes: tuple[int, ...]) -> None:
        """Allocate the stack and the output for queries of these sizes, and the slot views."""
        total = sum(sizes)
        self._stack = np.zeros((4, total, 3))
        self._out = np.zeros((2, total, 3))
        self._slices = []
        begin = 0
        for size in sizes:
            self._slices.append(slice(begin, begin + size))
            begin += size
        self._parts = [self._stack[:, part] for part in self._slices]
        self._points = [self._out[:, part] for part in self._slices]
        self._sizes = sizes

    def points(self, slot: int, state: ControlState) -> np.ndarray:
        """[p_a, p_b], shape (2, m, 3), of the slot's queries at ``state``."""
        if self._state is not state or self._stamp != state.stamp:
            returned = [
                build(state) if size is None else None
                for build, size in zip(self._builders, self._fixed, strict=True)
            ]
            sizes = tuple(
                size if size is not None else query.shape[1]
                for size, query in zip(self._fixed, returned, strict=True)
            )
            if sizes != self._sizes:
                self._layout(sizes)
            for build, query, part in zip(self._builders, returned, self._parts, strict=True):
                if query is None:
                    build(state, part)
                else:
                    part[...] = query
            closest_points_of_segment_stack_into(self._stack, self._out)
            self._state, self._stamp = state, state.stamp
        return self._points[slot]
