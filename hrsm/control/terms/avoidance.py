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
from hrsm.control.avoidance_kernel import (
    obstacle_avoidance_kernel,
    pair_queries_into,
    sample_queries_into,
    self_collision_projected_kernel,
)
from hrsm.control.paper_config import AvoidanceConfig, SelfCollisionConfig
from hrsm.control.state import ControlState
from hrsm.control.terms.base import ClosestPointBatch, Term
from hrsm.errors import InvalidParameterError
from hrsm.interface import Measurement
from hrsm.model.robot import Robot

__all__ = ["ObstacleAvoidanceTerm", "SelfCollisionTerm"]

_NO_MATRIX = np.zeros((0, 0))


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
        law = self._law
        self._fractions = np.ascontiguousarray(law.sample_fractions, dtype=float)
        # the obstacles' axes as ObstacleAvoidance computes them (centre ± half the length)
        centers = np.array([o.center for o in law.obstacles], dtype=float).reshape(-1, 3)
        half = np.array([0.5 * o.length * np.asarray(o.axis) for o in law.obstacles])
        half = half.reshape(-1, 3)
        self._axis_starts = np.ascontiguousarray(centers - half)
        self._axis_ends = np.ascontiguousarray(centers + half)
        size = robot.n_links * self._fractions.size * len(law.obstacles)
        self._slot = batch.add(self._queries_into, size)
        self._n_links = n = robot.n_links
        n_obs = len(law.obstacles)
        gains = law.gains
        self._gains = (float(gains.kp1), float(gains.kp2), float(gains.activation_distance))
        self._radii = np.ascontiguousarray(law._radii, dtype=float)
        self._distances = np.zeros((n, n_obs))
        self._points = np.zeros((n, n_obs, 3))
        self._directions = np.zeros((n, n_obs, 3))
        self._magnitudes = np.zeros((n, n_obs))
        self._wrench = np.zeros((n, 6))
        self._scratch = np.zeros(n)
        #: τ_avoid by :func:`~hrsm.control.avoidance_kernel.obstacle_avoidance_kernel` (False:
        #: the law's :meth:`~hrsm.control.avoidance.ObstacleAvoidance.compute_from`, its
        #: test reference).
        self.compiled = True
        self._signals: dict[str, Any] = {"avoidance_min_distance": np.inf}

    def _queries_into(self, state: ControlState, out: np.ndarray) -> None:
        """:meth:`ObstacleAvoidance.queries_of` of the state's link axes, written into out."""
        starts, ends = state.link_axes()
        sample_queries_into(starts, ends, self._fractions, self._axis_starts, self._axis_ends, out)

    def reset(self) -> None:
        """Back to no distance measured."""
        self._signals = {"avoidance_min_distance": np.inf}

    def signals(self) -> dict[str, Any]:
        """``avoidance_min_distance``: the smallest link–obstacle distance of the last tick."""
        return self._signals

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """τ_avoid [N m], shape (n_links,), by one compiled call (``compiled``)."""
        if self.compiled:
            closest = self._batch.points(self._slot, state)
            torque = np.empty(self._n_links)
            kp1, kp2, activation = self._gains
            smallest = obstacle_avoidance_kernel(
                closest[0],
                closest[1],
                self._fractions.size,
                self._radii,
                float(self._law.link_radius),
                kp1,
                kp2,
                activation,
                state.support,
                state.world_jacobian,
                state.M_joints,
                self._law.mass_weighted,
                self._distances,
                self._points,
                self._directions,
                self._magnitudes,
                self._wrench,
                self._scratch,
                torque,
            )
            self._signals["avoidance_min_distance"] = float(smallest)
            return torque
        return self.reference_torque(state)

    def reference_torque(self, state: ControlState) -> np.ndarray:
        """τ_avoid by the law's array form (the compiled call's test reference)."""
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
        self._first = np.ascontiguousarray(self._law.pairs[:, 0] - 1, dtype=np.int64)
        self._second = np.ascontiguousarray(self._law.pairs[:, 1] - 1, dtype=np.int64)
        self._slot = batch.add(self._queries_into, self._first.size)
        n_pairs, n = self._first.size, robot.n_links
        gains = self._law.gains
        self._gains = (float(gains.k1), float(gains.k2), float(gains.threshold))
        self._distance = np.zeros(n_pairs)
        self._magnitude = np.zeros(n_pairs)
        self._unprojected = np.zeros(n)
        self._rows = np.zeros((4, n))  # J_aug, grown when the primary terms give more rows
        #: τ_self by :func:`~hrsm.control.avoidance_kernel.self_collision_projected_kernel`
        #: with the dynamic null space (False, or ``null_space="paper"``: the law's
        #: :meth:`~hrsm.control.avoidance.SelfCollisionAvoidance.compute_from`, its test
        #: reference).
        self.compiled = config.null_space == "dynamic"
        self._signals: dict[str, Any] = {"self_min_distance": np.inf}

    def _queries_into(self, state: ControlState, out: np.ndarray) -> None:
        """:meth:`SelfCollisionAvoidance.queries_of` of the state's link axes, into out."""
        starts, ends = state.link_axes()
        pair_queries_into(starts, ends, self._first, self._second, out)

    def reset(self) -> None:
        """Back to no distance measured."""
        self._signals = {"self_min_distance": np.inf}

    def signals(self) -> dict[str, Any]:
        """``self_min_distance``: the smallest link–link distance of the last tick."""
        return self._signals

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

        One compiled call (``compiled``); the law's array form when the projection meets
        non-finite values or M is not SPD.
        """
        if self.compiled:
            count = self._stacked_rows()
            L_inv = _NO_MATRIX if count == 0 else state.mass.lower_inverse
            if L_inv is not None:
                p_i, p_j = self._batch.points(self._slot, state)
                k1, k2, threshold = self._gains
                torque = np.empty(self._unprojected.size)
                smallest = self_collision_projected_kernel(
                    p_i,
                    p_j,
                    self._first,
                    self._second,
                    k1,
                    k2,
                    threshold,
                    float(self._law.link_radius),
                    state.support,
                    state.world_jacobian,
                    L_inv,
                    self._rows[:count],
                    float(self._law.damping_threshold),
                    self._distance,
                    self._magnitude,
                    self._unprojected,
                    torque,
                )
                if smallest == smallest:  # not NaN
                    self._signals["self_min_distance"] = float(smallest)
                    return torque
        return self.reference_torque(state)

    def reference_torque(self, state: ControlState) -> np.ndarray:
        """τ_self by the law's array form (the compiled call's test reference)."""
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
