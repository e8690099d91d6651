"""τ_avoid and τ_self of eq. (64): obstacle and self-collision avoidance (eqs. 56-61).

The laws are :class:`~hrsm.control.avoidance.ObstacleAvoidance` and
:class:`~hrsm.control.avoidance.SelfCollisionAvoidance`; the terms give them the tick's link
axes, closest points (one :class:`~hrsm.control.terms.base.ClosestPointBatch` call for all
terms) and the state's point-force map, through the laws' per-tick forms ``queries_of`` and
``compute_from``, which validate nothing: the link axes come from the state with shapes fixed
at construction, where the link numbers were checked. τ_self acts in the null space of the
primary tasks' stacked Jacobian J_aug (eq. 61): the rows the force tasks and the object
transport imposed.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from hrsm.control.avoidance import ObstacleAvoidance, SelfCollisionAvoidance
from hrsm.control.paper_config import AvoidanceConfig, SelfCollisionConfig
from hrsm.control.state import ControlState
from hrsm.control.terms.base import ClosestPointBatch, Term
from hrsm.errors import InvalidParameterError
from hrsm.interface import Measurement
from hrsm.model.robot import Robot

__all__ = ["ObstacleAvoidanceTerm", "SelfCollisionTerm"]


class ObstacleAvoidanceTerm(Term):
    """τ_avoid, eqs. (56)-(58). Signal: ``avoidance_min_distance`` [m].

    Args:
        robot: The arm.
        config: Obstacles and gains.
        batch: The closest-point batch shared with the other geometric terms.
    """

    needs_link_axes = True

    def __init__(self, robot: Robot, config: AvoidanceConfig, batch: ClosestPointBatch) -> None:
        self.config = config
        self._law = ObstacleAvoidance(
            config.obstacles,
            config.gains,
            float(robot.arm.link.capsule_radius),
            config.mass_weighted,
        )
        self._batch = batch
        self._slot = batch.add(lambda state: self._law.queries_of(*state.link_axes()))
        self._n_links = robot.n_links
        self._signals: dict[str, Any] = {"avoidance_min_distance": np.inf}

    def reset(self) -> None:
        """Back to no distance measured."""
        self._signals = {"avoidance_min_distance": np.inf}

    def signals(self) -> dict[str, Any]:
        """``avoidance_min_distance``: the smallest link–obstacle distance of the last tick."""
        return self._signals

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """τ_avoid [N m], shape (n_links,)."""
        avoid = self._law.compute_from(
            state.mass,
            state.point_forces_torque,
            self._n_links,
            self._batch.points(self._slot, state),
        )
        self._signals["avoidance_min_distance"] = (
            float(avoid.distances.min()) if avoid.distances.size else np.inf
        )
        return avoid.torque


class SelfCollisionTerm(Term):
    """τ_self, eqs. (59)-(61). Signal: ``self_min_distance`` [m].

    Args:
        robot: The arm.
        config: Link groups, gains, null-space kind.
        damping_threshold: Regularisation of the projector.
        batch: The closest-point batch shared with the other geometric terms.
        primary: The terms whose :attr:`~hrsm.control.terms.base.Term.primary_rows` form
            J_aug (evaluated before this one in the same tick).
    """

    needs_link_axes = True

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
        self._law = SelfCollisionAvoidance(
            pairs,
            config.gains,
            float(robot.arm.link.capsule_radius),
            config.null_space,
            damping_threshold,
        )
        self._primary = tuple(primary)
        self._batch = batch
        self._slot = batch.add(lambda state: self._law.queries_of(*state.link_axes()))
        self._signals: dict[str, Any] = {"self_min_distance": np.inf}

    def reset(self) -> None:
        """Back to no distance measured."""
        self._signals = {"self_min_distance": np.inf}

    def signals(self) -> dict[str, Any]:
        """``self_min_distance``: the smallest link–link distance of the last tick."""
        return self._signals

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """τ_self [N m], shape (n_links,), in the primary tasks' null space."""
        rows = [row for term in self._primary for row in term.primary_rows]
        own = self._law.compute_from(
            state.mass,
            state.support,
            state.world_jacobian,
            np.vstack(rows) if rows else None,
            self._batch.points(self._slot, state),
        )
        self._signals["self_min_distance"] = float(own.distances.min())
        return own.torque
