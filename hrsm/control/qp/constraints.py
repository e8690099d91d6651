"""Hard constraints of every QP level, linear in x = [v̇; U_b / 1 kN m].

Each limit is a small object whose :meth:`Limit.compute` returns a :class:`Constraint`
``(G, h)`` meaning G x ≤ h, an :class:`Equality` ``(A, b)`` meaning A x = b, or None when it
does not apply. ``max_rows`` is the most rows it can return: the cascade reserves them once.

* :class:`BaseDynamics`: the base rows of the dynamics, M_b v̇ + h_b = U_b (attitude base).
* :class:`TorqueLimit`: |τ| ≤ τ_max with τ = M v̇ + h − τ_contact on the joint rows, and
  |U_b| ≤ U_max on the base.
* :class:`AccelerationLimit`: |θ̈| ≤ θ̈_max (and optionally |ω̇_B| ≤ ω̇_max), a box.
* :class:`DistanceBarrier`: the control-barrier inequality d̈ + k₁ ḋ + k₂ (d − d_safe) ≥ 0
  for each pair of witness points.

:class:`SoftConstraint` wraps an inequality limit as a member of a priority level instead
(soft: slack variables, yielding to higher levels only).

Contact forces. τ_c (:attr:`ControlState.contact_torque`, the generalised force of the measured
contact forces [N m], shape (nv,)) enters the dynamics: M v̇ + h − τ_c = [U_b; τ]. The torque
limit and the base rows use it, as the controller's inverse dynamics does.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.control.gains import gain_vector, index_or_slice
from hrsm.control.qp.barrier_kernel import BarrierParams, barrier_rows_kernel
from hrsm.control.qp.point_kernel import jacobian_rates
from hrsm.control.state import BASE_TORQUE_UNIT, ControlState
from hrsm.errors import InvalidParameterError
from hrsm.jit import as_struct
from hrsm.model.robot import Robot
from hrsm.params import BaseMotion
from hrsm.validation import finite

__all__ = [
    "AccelerationLimit",
    "BaseDynamics",
    "Constraint",
    "DistanceBarrier",
    "Equality",
    "Interval",
    "Limit",
    "SoftConstraint",
    "TorqueLimit",
    "WitnessPair",
    "WitnessRows",
]


class Constraint(NamedTuple):
    """Linear inequalities G x ≤ h.

    Attributes:
        G: Shape (m, nx).
        h: Shape (m,); +inf for an inactive row.
    """

    G: np.ndarray
    h: np.ndarray


class Interval(NamedTuple):
    """Two-sided linear inequalities l ≤ C x ≤ u (ProxSuite's native form).

    Attributes:
        C: Shape (m, nx).
        lower: Shape (m,); −inf for a row without a lower bound.
        upper: Shape (m,); +inf for a row without an upper bound.
    """

    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray


class Equality(NamedTuple):
    """Linear equalities A x = b.

    Attributes:
        A: Shape (m, nx).
        b: Shape (m,).
    """

    A: np.ndarray
    b: np.ndarray


class Limit(ABC):
    """A hard constraint of every level (module docstring).

    Attributes:
        is_equality: True when :meth:`compute` returns an :class:`Equality`.
        max_rows: The most rows :meth:`compute` returns.
        interval_rows: The most rows :meth:`two_sided` returns (what the cascade reserves).
    """

    is_equality: bool = False
    max_rows: int = 0

    @property
    def interval_rows(self) -> int:
        """The most rows of :meth:`two_sided` (default :attr:`max_rows`)."""
        return self.max_rows

    @abstractmethod
    def compute(self, state: ControlState) -> Constraint | Equality | None:
        """The rows at ``state``, or None."""

    def two_sided(self, state: ControlState) -> Interval | Equality | None:
        """The rows as the controller poses them: an :class:`Interval`, an Equality, or None.

        Default: :meth:`compute`'s G x ≤ h as −inf ≤ G x ≤ h. A limit whose rows come in
        ±pairs overrides it to give each pair once.
        """
        rows = self.compute(state)
        if isinstance(rows, Constraint):
            return Interval(rows.G, np.full(np.shape(rows.h), -np.inf), rows.h)
        return rows

    def __repr__(self) -> str:
        return f"{type(self).__name__}()"


class BaseDynamics(Limit):
    """M_b v̇ + h_b − τ_c,b − U_b = 0: the base rows of M v̇ + h − τ_c = [U_b; τ].

    As an :class:`Equality` in x = [v̇; u], u = U_b / BASE_TORQUE_UNIT: A = [M_b, −1000 I₃],
    b = τ_c,b − h_b (attitude base only; None on a fixed base). τ_c is
    :attr:`ControlState.contact_torque`.

    Args:
        robot: The arm.
    """

    is_equality = True

    def __init__(self, robot: Robot) -> None:
        self._attitude = robot.base_motion is BaseMotion.ATTITUDE
        self.max_rows = 3 if self._attitude else 0
        nv = robot.nv
        self._A = np.zeros((self.max_rows, nv + self.max_rows))  # M_b refilled per call
        self._A[:, nv:] = -BASE_TORQUE_UNIT * np.eye(self.max_rows)
        self._b = np.zeros(self.max_rows)

    def compute(self, state: ControlState) -> Equality | None:
        """The three base rows, or None for a fixed base.

        The arrays are the limit's own, refilled at each call (copy to keep them).
        """
        if not self._attitude:
            return None
        self._A[:, : state.nv] = state.M[:3]
        np.subtract(state.contact_torque[:3], state.h[:3], out=self._b)
        return Equality(self._A, self._b)


class TorqueLimit(Limit):
    """−τ_max ≤ M_j v̇ + h_j − τ_c,j ≤ τ_max on the joint rows j; |U_b| ≤ U_max.

    τ_c is :attr:`ControlState.contact_torque` (the measured contact forces).

    Args:
        robot: The arm.
        joint_limit: τ_max [N m], scalar or shape (n_links,), > 0 (inf: no limit).
        base_limit: U_max [N m] per base axis, scalar or (3,) (attitude base; None: no rows).
    """

    def __init__(
        self,
        robot: Robot,
        joint_limit: npt.ArrayLike,
        base_limit: npt.ArrayLike | None = None,
    ) -> None:
        n = robot.n_links
        self.joint_limit = gain_vector("torque_limit", joint_limit, n, limit=True)
        self._attitude = robot.base_motion is BaseMotion.ATTITUDE
        self.base_limit = (
            None
            if base_limit is None or not self._attitude
            else gain_vector("base_torque_limit", base_limit, 3, limit=True)
        )
        self._joint_v = robot.joint_v_indices.copy()
        self._joint_rows = index_or_slice(self._joint_v)
        self._base_rows = 3 if self.base_limit is not None else 0
        self.max_rows = 2 * (n + self._base_rows)
        nx = robot.nv + (3 if self._attitude else 0)
        self._C = np.zeros((n + self._base_rows, nx))  # filled in place: the M_j rows change
        self._lower = np.zeros(n + self._base_rows)
        self._upper = np.zeros(n + self._base_rows)
        if self.base_limit is not None:
            self._C[n:, robot.nv :] = np.eye(3)
            u_max = self.base_limit / BASE_TORQUE_UNIT
            self._lower[n:] = -u_max
            self._upper[n:] = u_max

    @property
    def interval_rows(self) -> int:
        """One two-sided row per joint (and per base axis)."""
        return self.max_rows // 2

    def two_sided(self, state: ControlState) -> Interval:
        """−τ_max − bias ≤ M_j v̇ ≤ τ_max − bias (and −U_max ≤ U_b ≤ U_max), one row each.

        The arrays are the limit's own, refilled at each call (copy to keep them).
        """
        n = self._joint_v.size
        rows = self._joint_rows  # a slice (a view) for consecutive joint velocities
        bias = state.h[rows] - state.contact_torque[rows]
        self._C[:n, : state.nv] = state.M[rows]
        np.subtract(-self.joint_limit, bias, out=self._lower[:n])
        np.subtract(self.joint_limit, bias, out=self._upper[:n])
        return Interval(self._C, self._lower, self._upper)

    def compute(self, state: ControlState) -> Constraint:
        """G x ≤ h, shape (max_rows, nx): joint upper rows, joint lower rows, base rows."""
        C, lower, upper = (np.array(a) for a in self.two_sided(state))
        n = self._joint_v.size
        order = [C[:n], -C[:n], C[n:], -C[n:]]
        return Constraint(
            np.vstack(order), np.concatenate([upper[:n], -lower[:n], upper[n:], -lower[n:]])
        )

    def __repr__(self) -> str:
        return f"TorqueLimit(max {float(self.joint_limit.max()):g} N m)"


class AccelerationLimit(Limit):
    """|θ̈_j| ≤ θ̈_max,j on the joints (and |ω̇_B| ≤ ω̇_max on the base when given): a box.

    Args:
        robot: The arm.
        joint_limit: θ̈_max [rad/s²], scalar or (n_links,), > 0.
        base_limit: ω̇_max [rad/s²], scalar or (3,), or None (attitude base only).
    """

    def __init__(
        self,
        robot: Robot,
        joint_limit: npt.ArrayLike,
        base_limit: npt.ArrayLike | None = None,
    ) -> None:
        limits = [gain_vector("acceleration_limit", joint_limit, robot.n_links, limit=True)]
        indices = [robot.joint_v_indices]
        if base_limit is not None and robot.base_motion is BaseMotion.ATTITUDE:
            limits.append(gain_vector("base_acceleration_limit", base_limit, 3, limit=True))
            indices.append(np.arange(3))
        self.limit = np.concatenate(limits)
        self._indices = np.concatenate(indices)
        self.max_rows = 2 * self.limit.size
        self._nx = robot.nv + (3 if robot.base_motion is BaseMotion.ATTITUDE else 0)
        k = self.limit.size
        G = np.zeros((self.max_rows, self._nx))
        G[np.arange(k), self._indices] = 1.0
        G[k + np.arange(k), self._indices] = -1.0
        G.flags.writeable = False
        self._G = G
        self._h = np.concatenate([self.limit, self.limit])
        self._h.flags.writeable = False
        self._interval = Interval(G[:k], -self._h[:k], self._h[:k])

    @property
    def interval_rows(self) -> int:
        """One two-sided row per bounded acceleration."""
        return self.limit.size

    def two_sided(self, state: ControlState) -> Interval:
        """−a_max ≤ S x ≤ a_max (constant, read-only)."""
        return self._interval

    def compute(self, state: ControlState) -> Constraint:
        """The box rows [S; −S] x ≤ [a_max; a_max] (constant)."""
        return Constraint(self._G, self._h)


@dataclass(frozen=True)
class WitnessPair:
    """The closest points of two bodies and the unit normal between them.

    Attributes:
        joint_a: Pinocchio joint id carrying body a (0: the world).
        point_a: Witness point on a, world [m], shape (3,).
        joint_b: Joint id carrying body b (0: the world, e.g. a fixed obstacle).
        point_b: Witness point on b, world [m], shape (3,).
        normal: Unit normal from b to a, world, shape (3,).
        offset: Subtracted from nᵀ(p_a − p_b) [m]: the sum of the radii when the points are
            on capsule axes, 0 when they are on the surfaces.
    """

    joint_a: int
    point_a: np.ndarray
    joint_b: int
    point_b: np.ndarray
    normal: np.ndarray
    offset: float = 0.0


class WitnessRows(NamedTuple):
    """Many :class:`WitnessPair` values as stacked arrays (m pairs).

    Attributes:
        joints_a: Joint ids of the bodies a, shape (m,) (ints).
        points_a: Witness points on a, world [m], (m, 3).
        joints_b: Joint ids of the bodies b (0: the world), (m,).
        points_b: Witness points on b, world [m], (m, 3).
        normals: Unit normals from b to a, (m, 3).
        offsets: Subtracted from nᵀ(p_a − p_b) [m], (m,).
    """

    joints_a: np.ndarray
    points_a: np.ndarray
    joints_b: np.ndarray
    points_b: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray

    @classmethod
    def of(cls, pairs: Sequence[WitnessPair]) -> WitnessRows:
        """The rows of a sequence of pairs."""
        return cls(
            np.array([pair.joint_a for pair in pairs], dtype=int),
            np.array([pair.point_a for pair in pairs], dtype=float).reshape(-1, 3),
            np.array([pair.joint_b for pair in pairs], dtype=int),
            np.array([pair.point_b for pair in pairs], dtype=float).reshape(-1, 3),
            np.array([pair.normal for pair in pairs], dtype=float).reshape(-1, 3),
            np.array([pair.offset for pair in pairs], dtype=float),
        )

    def gaps(self) -> np.ndarray:
        """nᵀ(p_a − p_b) − offset of each pair [m], shape (m,)."""
        return np.einsum("mi,mi->m", self.normals, self.points_a - self.points_b) - self.offsets

    def take(self, indices: np.ndarray) -> WitnessRows:
        """The rows of the chosen pairs."""
        return WitnessRows(*(array[indices] for array in self))


class DistanceBarrier(Limit):
    """d̈ + k₁ ḋ + k₂ (d − d_safe) ≥ 0 for each witness pair of the tick, as G x ≤ h.

    With J_rel = nᵀ (J_a − J_b) (the point Jacobians of the witness points):

        d = nᵀ (p_a − p_b) − offset,  ḋ = J_rel v,  d̈ ≈ J_rel v̇ + nᵀ (J̇_a v − J̇_b v).

    Approximation: the normal's rate ṅ and the sliding of the witness points over the bodies
    are neglected (the points are taken body-fixed over one control period); the row is exact
    for a flat contact and second order in the curvature otherwise. The row is

        −J_rel v̇ ≤ nᵀ (J̇_a v − J̇_b v) + k₁ ḋ + k₂ (d − d_safe),

    one per pair, at most ``max_pairs`` of them.

    Not in the paper: a hard (or, wrapped in :class:`SoftConstraint`, prioritised) barrier in
    place of the potential-field avoidance forces of eqs. (56)-(61).

    Args:
        max_pairs: Rows reserved; beyond it the closest pairs (smallest d) are kept.
        k1: [1/s], >= 0. Default 10.
        k2: [1/s²], >= 0. Default 25 (critical damping of k1 = 10).
        d_safe: [m]. Default 0.02.
        pairs: A callable ``pairs(state) -> Sequence[WitnessPair]`` (e.g. a distance query on
            the capsules), or None to set :attr:`pairs_now` before each tick.

    Attributes:
        pairs_now: The pairs used when no callable was given.
    """

    def __init__(
        self,
        max_pairs: int,
        k1: float = 10.0,
        k2: float = 25.0,
        d_safe: float = 0.02,
        pairs: Callable[[ControlState], Sequence[WitnessPair]] | None = None,
    ) -> None:
        if isinstance(max_pairs, bool) or not isinstance(max_pairs, int) or max_pairs < 1:
            raise InvalidParameterError("max_pairs", max_pairs, "an integer >= 1")
        self.max_rows = max_pairs
        self.k1 = finite("k1", k1)
        self.k2 = finite("k2", k2)
        if self.k1 < 0.0 or self.k2 < 0.0:
            raise InvalidParameterError("k1, k2", (k1, k2), "gains >= 0")
        self.d_safe = finite("d_safe", d_safe)
        self._params = as_struct(BarrierParams(self.k1, self.k2, self.d_safe))
        self.pairs = pairs
        self.pairs_now: Sequence[WitnessPair] = ()

    def compute(self, state: ControlState) -> Constraint | None:
        """One row per pair (the closest ``max_pairs``), or None without pairs.

        A ``pairs`` callable with a ``rows(state) -> WitnessRows`` method (e.g.
        :class:`~hrsm.control.qp.barrier_pairs.CapsulePairs`) is asked for the stacked rows.
        """
        rows_of = getattr(self.pairs, "rows", None)
        if callable(rows_of):
            witness = rows_of(state)
        else:
            witness = WitnessRows.of(
                list(self.pairs(state) if self.pairs is not None else self.pairs_now)
            )
        if witness.offsets.size > self.max_rows:
            witness = witness.take(np.argsort(witness.gaps(), kind="stable")[: self.max_rows])
        return self.rows_of(state, witness)

    def rows_of(self, state: ControlState, witness: WitnessRows) -> Constraint | None:
        """The rows of ``witness`` with this barrier's gains (class docstring), compiled.

        One compiled call (:func:`~hrsm.control.qp.barrier_kernel.barrier_rows_kernel`) on
        the state's shared Jacobian pass (:func:`~hrsm.control.qp.point_kernel
        .jacobian_rates`); its array form is ``tests/reference/qp_barrier.py``. Fresh arrays.
        """
        m = witness.offsets.size
        if m == 0:
            return None
        G = np.zeros((m, state.nx))
        h = np.empty(m)
        barrier_rows_kernel(self._params, witness, jacobian_rates(state), G, h)
        return Constraint(G, h)

    def __repr__(self) -> str:
        return f"DistanceBarrier(max_pairs={self.max_rows})"


class SoftConstraint:
    """A limit used as a *soft* inequality of a priority level (a level member, like a task).

    Its rows G x ≤ h get slack variables w: the level minimises ½ ρ ‖w‖² subject to
    G x − w ≤ h, and lower levels keep G x ≤ h + w* (the cascade's slack lock). Use it for a
    barrier that should yield only to higher priorities, not to every task.

    Args:
        limit: An inequality :class:`Limit` (e.g. a :class:`DistanceBarrier`).
    """

    def __init__(self, limit: Limit) -> None:
        if not isinstance(limit, Limit) or limit.is_equality:
            raise InvalidParameterError("limit", limit, "an inequality Limit")
        self.limit = limit
        self.max_rows = limit.max_rows

    def compute(self, state: ControlState) -> Constraint | None:
        """The limit's rows at ``state``, or None."""
        rows = self.limit.compute(state)
        if rows is not None and not isinstance(rows, Constraint):
            raise InvalidParameterError("limit.compute", type(rows).__name__, "a Constraint")
        return rows

    def __repr__(self) -> str:
        return f"SoftConstraint({self.limit!r})"
