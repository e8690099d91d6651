"""τ_avoid and τ_self of eq. (64): obstacle and self-collision avoidance (eqs. 56-61).

Each term holds its law's Params and Work (:mod:`hrsm.control.avoidance`), registers its
segment queries with the controller's :class:`~hrsm.control.terms.base.ClosestPointBatch`
(one compiled call for all terms per tick) and calls its compiled step once per tick. τ_self
acts in the null space of the primary tasks' stacked Jacobian J_aug (eq. 61): the rows the
force tasks and the object transport imposed at this tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hrsm.control.avoidance import (
    obstacle_params,
    obstacle_queries,
    obstacle_step,
    obstacle_work,
    self_collision_params,
    self_collision_queries,
    self_collision_step,
    self_collision_work,
)
from hrsm.control.paper_config import AvoidanceConfig, SelfCollisionConfig
from hrsm.control.state import ControlState
from hrsm.control.terms.base import ClosestPointBatch, Term
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.interface import Measurement
from hrsm.jit import as_struct
from hrsm.model.robot import Robot

__all__ = ["ObstacleAvoidanceTerm", "SelfCollisionTerm"]

_NO_MATRIX = np.zeros((0, 0))


class _DistanceTerm(Term):
    """An avoidance term: its queries in the batch, its smallest distance as its signal."""

    needs_link_axes = True
    _signal = ""
    _queries: Any = None  # the compiled query builder, (params, starts, ends, out)

    def _register(self, batch: ClosestPointBatch, size: int) -> None:
        self._params, self._work = as_struct(self.params), as_struct(self.work)
        self._batch = batch
        self._slot = batch.add(self._queries_into, size)
        self.reset()

    def _queries_into(self, state: ControlState, out: np.ndarray) -> None:
        starts, ends = state.link_axes()
        type(self)._queries(self._params, starts, ends, out)  # (from an instance it binds)

    def reset(self) -> None:
        """Back to no distance measured."""
        self._signals: dict[str, Any] = {self._signal: np.inf}

    def signals(self) -> dict[str, Any]:
        """The smallest distance of the last tick [m] (class docstring)."""
        return self._signals


class ObstacleAvoidanceTerm(_DistanceTerm):
    """τ_avoid, eqs. (56)-(58). Signal: ``avoidance_min_distance`` [m].

    Args:
        robot: The arm.
        config: Obstacles and gains.
        batch: The closest-point batch shared with the other geometric terms.
    """

    _signal = "avoidance_min_distance"
    _queries = obstacle_queries

    def __init__(self, robot: Robot, config: AvoidanceConfig, batch: ClosestPointBatch) -> None:
        self.config = config
        radius = float(robot.arm.link.capsule_radius)
        self.params = obstacle_params(config.obstacles, config.gains, radius, config.mass_weighted)
        self.work = obstacle_work(self.params, robot.n_links)
        self._register(batch, robot.n_links * self.params.fractions.size * self.params.radii.size)

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """τ_avoid [N m], shape (n_links,), by one compiled call."""
        closest = self._batch.points(self._slot, state)
        smallest = obstacle_step(
            self._params, self._work, closest, state.support, state.world_jacobian, state.M_joints
        )
        self._signals["avoidance_min_distance"] = float(smallest)
        return self.work.torque.copy()


class SelfCollisionTerm(_DistanceTerm):
    """τ_self, eqs. (59)-(61). Signal: ``self_min_distance`` [m].

    Args:
        robot: The arm.
        config: Link groups, gains, null-space kind.
        damping_threshold: Regularisation of the projector.
        batch: The closest-point batch shared with the other geometric terms.
        primary: The terms whose :attr:`~hrsm.control.terms.base.Term.primary_rows` form
            J_aug (evaluated before this one in the same tick).
    """

    _signal = "self_min_distance"
    _queries = self_collision_queries

    def __init__(
        self,
        robot: Robot,
        config: SelfCollisionConfig,
        damping_threshold: float,
        batch: ClosestPointBatch,
        primary: Sequence[Term] = (),
    ) -> None:
        pairs = config.pairs
        if max(max(p) for p in pairs) > robot.n_links:
            raise InvalidParameterError("self.groups", pairs, f"links in 1..{robot.n_links}")
        self.config = config
        self.params = self_collision_params(
            pairs,
            config.gains,
            float(robot.arm.link.capsule_radius),
            config.null_space,
            damping_threshold,
        )
        self.work = self_collision_work(self.params, robot.n_links)
        self._primary = tuple(primary)
        self._rows = np.zeros((4, robot.n_links))  # J_aug, grown when the primary give more
        self._register(batch, self.params.first.size)

    def _stacked_rows(self) -> int:
        """The primary terms' rows written into the J_aug buffer; their number."""
        count = 0
        for term in self._primary:
            for row in term.primary_rows:
                size = 1 if row.ndim == 1 else row.shape[0]
                if count + size > self._rows.shape[0]:
                    grown = np.zeros((2 * (count + size), self._rows.shape[1]))
                    grown[:count] = self._rows[:count]
                    self._rows = grown
                self._rows[count : count + size] = row
                count += size
        return count

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """τ_self [N m], shape (n_links,), in the primary tasks' null space.

        Raises:
            InvalidStateError: M is not positive definite, or the projection met non-finite
                values.
        """
        count = self._stacked_rows()
        L_inv = _NO_MATRIX if count == 0 else state.mass.lower_inverse
        if L_inv is None:
            raise InvalidStateError("M", "not positive definite", "an SPD joint mass matrix")
        closest = self._batch.points(self._slot, state)
        smallest = self_collision_step(
            self._params,
            self._work,
            closest,
            state.support,
            state.world_jacobian,
            L_inv,
            self._rows[:count],
        )
        if smallest != smallest:
            raise InvalidStateError("J_aug", "not finite", "finite primary rows and mass matrix")
        self._signals["self_min_distance"] = float(smallest)
        return self.work.torque.copy()
