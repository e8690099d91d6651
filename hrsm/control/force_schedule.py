"""The desired normal force F_d(t) of a force task: a reference, not a gain (eqs. 28-30)."""

from __future__ import annotations

import bisect
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from pydantic import GetCoreSchemaHandler
from pydantic_core import CoreSchema, core_schema

from hrsm.errors import HrsmError, InvalidParameterError
from hrsm.tables import SchedulePairs
from hrsm.validation import finite

__all__ = ["ForceSchedule"]


@dataclass(frozen=True)
class ForceSchedule:
    """A piecewise-constant desired normal force F_d(t) [N].

    ``F_d(t) = initial`` for t < times[0], ``values[i]`` for times[i] <= t < times[i+1], and
    ``values[-1]`` from times[-1] on.

    Attributes:
        times: Switching times [s], strictly increasing (may be empty for a constant force).
        values: Force after each switching time [N], >= 0, one per time.
        initial: Force before the first switching time [N], >= 0.
    """

    times: tuple[float, ...] = ()
    values: tuple[float, ...] = ()
    initial: float = 0.0

    def __post_init__(self) -> None:
        times = tuple(finite(f"force_schedule.times[{i}]", t) for i, t in enumerate(self.times))
        values = tuple(finite(f"force_schedule.values[{i}]", v) for i, v in enumerate(self.values))
        if len(times) != len(values):
            raise InvalidParameterError(
                "force_schedule.values", values, f"one value per switching time ({len(times)})"
            )
        if any(b <= a for a, b in itertools.pairwise(times)):
            raise InvalidParameterError("force_schedule.times", times, "strictly increasing times")
        initial = finite("force_schedule.initial", self.initial)
        if initial < 0.0 or any(v < 0.0 for v in values):
            raise InvalidParameterError(
                "force_schedule.values", (initial, *values), "forces >= 0 [N] (the arm pushes)"
            )
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        object.__setattr__(self, "initial", initial)

    @classmethod
    def from_pairs(cls, pairs: Sequence[Sequence[float]]) -> ForceSchedule:
        """F_d(t) from ``[[t_start, F_d], ...]``: zero before the first start time (if > 0)."""
        times = [float(t) for t, _ in pairs]
        values = [float(f) for _, f in pairs]
        if times[0] <= 0.0:
            return cls(tuple(times[1:]), tuple(values[1:]), initial=values[0])
        return cls(tuple(times), tuple(values), initial=0.0)

    @classmethod
    def __get_pydantic_core_schema__(cls, source: Any, handler: GetCoreSchemaHandler) -> CoreSchema:
        """A scenario file's ``schedule``: the pairs of :data:`hrsm.tables.SchedulePairs`."""

        def build(pairs: list[list[float]]) -> ForceSchedule:
            try:
                return cls.from_pairs(pairs)
            except HrsmError as error:
                raise ValueError(str(error)) from None

        return core_schema.no_info_after_validator_function(
            build, handler.generate_schema(SchedulePairs)
        )

    def phases(self, duration: float) -> list[tuple[float, float, float]]:
        """The constant pieces ``(t_start, t_end, F_d)`` [s, s, N] from t = 0 to ``duration``."""
        starts = [0.0, *self.times]
        values = [self.initial, *self.values]
        if self.times and self.times[0] <= 0.0:
            starts, values = starts[1:], values[1:]
        ends = [*starts[1:], duration]
        return list(zip(starts, ends, values, strict=True))

    @classmethod
    def constant(cls, force: float) -> ForceSchedule:
        """F_d(t) = force for all t."""
        return cls(initial=force)

    def __call__(self, t: float) -> float:
        """F_d at time t [s], in [N]."""
        index = bisect.bisect_right(self.times, t)
        return self.initial if index == 0 else self.values[index - 1]
