"""Joint-space impedance as trajectory corrections (admittance): eqs. (11)-(14) and (21)-(25).

Two stateful objects, each integrating a correction Δq, Δq̇ once per control period:

* :class:`JointAdmittance`, the generalised admittance of §4.2:

      M_A Δq̈ + C_A Δq̇ + K_A Δq = F_GC,q,   F_GC,q = J_qᵀ F_ext            (11), (11a)

  whose steady state under a constant F_GC,q is Δq = K_A⁻¹ F_GC,q (eq. 12 with Δq̈ = Δq̇ = 0),
  and the corrected reference q_A = Δq + q_d (eq. 14).

* :class:`SegmentedImpedance`, the segmented hybrid impedance of §4.4 with no stiffness:

      M_H,d Δq̈ + B_H,d Δq̇ = (I − P) τ_d − τ_ext                           (23)

  with τ_d = Jᵀ F_d and τ_ext = Jᵀ F_ext the joint images of the desired and measured
  contact wrenches, and the corrected references q̈_H = Δq̈ + q̈_d, q̇_H = Δq̇ + q̇_d (eq. 25).
  With F_ext = F_d along the constraint normal the right-hand side vanishes
  ((I − P) Aᵀ = Aᵀ) and so does the correction.

Both act only on their ``indices`` (0-based positions in the vectors they are given, e.g. the
impedance joints inside a segment); other entries of the corrections are zero. Both start
**inactive**: :meth:`activate` switches them on at the segment's first contact (eq. 33 → 34),
:meth:`reset` clears the state and deactivates.

Integration: semi-implicit (symplectic) Euler, per period dt,

    Δq̈ = M⁻¹ (F − C Δq̇ − K Δq),   Δq̇ ← Δq̇ + dt Δq̈,   Δq ← Δq + dt Δq̇ (the new Δq̇).

Its fixed point is exactly the continuous one (Δq = K⁻¹F), and it is stable for the
paper's gains at 1 kHz (dt · B/M = 0.02 for scenario 1, 0.0125 for scenario 2).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.control.gains import gain_matrix, index_or_slice
from hrsm.control.trajectory import Reference
from hrsm.errors import InvalidParameterError

__all__ = ["Correction", "JointAdmittance", "SegmentedImpedance", "index_array"]


def index_array(field_name: str, indices: Sequence[int] | npt.ArrayLike, n: int) -> np.ndarray:
    """Return 0-based ``indices`` into a vector of size n as a sorted-unique-checked int array.

    Raises:
        InvalidParameterError: empty, not integers, repeated, or outside 0..n-1.
    """
    values = list(np.atleast_1d(np.asarray(indices, dtype=object)).tolist())
    allowed = f"distinct integer indices in 0..{n - 1}"
    if not values:
        raise InvalidParameterError(field_name, values, f"at least one of the {allowed}")
    for value in values:
        if isinstance(value, bool) or not isinstance(value, int | np.integer):
            raise InvalidParameterError(field_name, values, allowed)
        if not 0 <= value < n:
            raise InvalidParameterError(field_name, values, allowed)
    if len(set(values)) != len(values):
        raise InvalidParameterError(field_name, values, allowed)
    return np.asarray(values, dtype=int)


class Correction(NamedTuple):
    """A trajectory correction (Δq, Δq̇, Δq̈), each of the full vector size (n,).

    Attributes:
        position: Δq [rad].
        rate: Δq̇ [rad/s].
        acceleration: Δq̈ [rad/s²].
    """

    position: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray


def _size(n: object) -> int:
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise InvalidParameterError("n", n, "an integer >= 1 (the size of the joint vector)")
    return int(n)


def _dt(dt: object) -> float:
    try:
        value = float(dt)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidParameterError("dt", dt, "a finite time step >= 0 [s]") from None
    if not np.isfinite(value) or value < 0.0:
        raise InvalidParameterError("dt", dt, "a finite time step >= 0 [s]")
    return value


class _CorrectionState:
    """Shared state and switch of the two admittances."""

    def __init__(self, n: int, indices: Sequence[int] | npt.ArrayLike | None) -> None:
        self.n = _size(n)
        self.indices = (
            np.arange(self.n) if indices is None else index_array("indices", indices, self.n)
        )
        self._at = index_or_slice(self.indices)
        k = self.indices.size
        self._dq = np.zeros(k)
        self._dqd = np.zeros(k)
        self._dqdd = np.zeros(k)
        self._active = False
        self._diagonal: tuple[np.ndarray, np.ndarray | None] | None = None

    @property
    def active(self) -> bool:
        """Whether the correction is being integrated (after :meth:`activate`)."""
        return self._active

    def activate(self) -> None:
        """Switch the correction on (idempotent): the segment's first contact, eq. (33) → (34)."""
        self._active = True

    def reset(self) -> None:
        """Zero the state and switch off."""
        self._dq[:] = 0.0
        self._dqd[:] = 0.0
        self._dqdd[:] = 0.0
        self._active = False

    @property
    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(Δq, Δq̇) on the active indices, copies, shape (k,) each."""
        return self._dq.copy(), self._dqd.copy()

    def buffers(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Δq, Δq̇, Δq̈) on the active indices, shape (k,) each: the arrays, not copies.

        A compiled step (:mod:`hrsm.control.hybrid_kernel`) advances them in place.
        """
        return self._dq, self._dqd, self._dqdd

    @property
    def diagonal_inertia(self) -> np.ndarray | None:
        """The diagonal of the inertia gain when it is diagonal (a copy), else None."""
        inertia = getattr(self, "inertia", None)
        if inertia is None:
            return None
        diagonal = np.diagonal(inertia).copy()
        return diagonal if np.array_equal(inertia, np.diag(diagonal)) else None

    def correction(self) -> Correction:
        """The current correction scattered into vectors of size n (zeros off the indices)."""
        out = [np.zeros(self.n) for _ in range(3)]
        out[0][self.indices] = self._dq
        out[1][self.indices] = self._dqd
        out[2][self.indices] = self._dqdd
        return Correction(*out)

    def corrected(self, reference: Reference) -> Reference:
        """Reference plus correction: (q_d + Δq, q̇_d + Δq̇, q̈_d + Δq̈), eqs. (14), (25)."""
        position = np.array(reference.position, dtype=float)
        if position.shape != (self.n,):
            raise InvalidParameterError("reference.position", position.shape, f"shape ({self.n},)")
        rate = np.array(reference.rate, dtype=float)
        acceleration = np.array(reference.acceleration, dtype=float)
        at = self._at
        position[at] += self._dq  # the correction is zero off the indices
        rate[at] += self._dqd
        acceleration[at] += self._dqdd
        return Reference(position, rate, acceleration)

    def _vector(self, name: str, value: npt.ArrayLike) -> np.ndarray:
        array = np.asarray(value, dtype=float)
        if array.shape != (self.n,):
            raise InvalidParameterError(name, array.shape, f"shape ({self.n},)")
        return array

    def _integrate(self, M: np.ndarray, force: np.ndarray, dt: float) -> None:
        cached = self._diagonal
        if cached is None or cached[0] is not M:
            diagonal = np.diagonal(M).copy()
            cached = (M, diagonal if np.array_equal(M, np.diag(diagonal)) else None)
            if not M.flags.writeable:  # the (read-only) inertia gain: keep what it is
                self._diagonal = cached
        diagonal = cached[1]  # a diagonal inertia: Δq̈ = F / m, no solve
        self._dqdd = np.linalg.solve(M, force) if diagonal is None else force / diagonal
        self._dqd = self._dqd + dt * self._dqdd
        self._dq = self._dq + dt * self._dqd


class JointAdmittance(_CorrectionState):
    """Joint-space admittance M_A Δq̈ + C_A Δq̇ + K_A Δq = F_GC,q, eqs. (11)-(14).

    Args:
        inertia: M_A [kg m²], SPD: a scalar, k diagonal values or a (k, k) matrix.
        damping: C_A [N m s/rad], positive semi-definite, same forms.
        stiffness: K_A [N m/rad], positive semi-definite, same forms (SPD for a steady state).
        n: Size of the generalised-force vectors given to :meth:`step`.
        indices: The k entries (0-based) carrying the admittance; all n when None.
    """

    def __init__(
        self,
        inertia: npt.ArrayLike,
        damping: npt.ArrayLike,
        stiffness: npt.ArrayLike,
        n: int,
        indices: Sequence[int] | npt.ArrayLike | None = None,
    ) -> None:
        super().__init__(n, indices)
        k = self.indices.size
        self.inertia = gain_matrix("admittance.inertia", inertia, k)
        self.inertia.flags.writeable = False
        self.damping = gain_matrix("admittance.damping", damping, k, allow_zero=True)
        self.stiffness = gain_matrix("admittance.stiffness", stiffness, k, allow_zero=True)

    def step(self, generalized_force: npt.ArrayLike, dt: float) -> Correction:
        """Advance the correction by dt under F_GC,q = J_qᵀ F_ext (eq. 12).

        Args:
            generalized_force: F_GC,q [N m], shape (n,); only the active indices are used.
            dt: Control period [s], >= 0.

        Returns:
            The correction after the step (all zeros while inactive).
        """
        force = self._vector("generalized_force", generalized_force)[self.indices]
        dt = _dt(dt)
        if self._active:
            rhs = force - self.damping @ self._dqd - self.stiffness @ self._dq
            self._integrate(self.inertia, rhs, dt)
        return self.correction()

    def steady_state(self, generalized_force: npt.ArrayLike) -> np.ndarray:
        """Δq = K_A⁻¹ F_GC,q [rad] on the active indices, shape (k,): eq. (12) at rest."""
        force = self._vector("generalized_force", generalized_force)[self.indices]
        return np.linalg.solve(self.stiffness, force)


class SegmentedImpedance(_CorrectionState):
    """Segmented hybrid impedance M_H,d Δq̈ + B_H,d Δq̇ = (I − P) τ_d − τ_ext, eqs. (23)-(25).

    Args:
        inertia: M_H,d [kg m²], SPD: a scalar, k diagonal values or (k, k). Paper: 100
            (scenario 1), 400 (scenario 2) per joint.
        damping: B_H,d [N m s/rad], SPD, same forms. Paper: 2000, 5000.
        n: Size of the segment's joint vectors given to :meth:`step`.
        indices: The k entries (0-based, in the segment) carrying the impedance.
    """

    def __init__(
        self,
        inertia: npt.ArrayLike,
        damping: npt.ArrayLike,
        n: int,
        indices: Sequence[int] | npt.ArrayLike | None = None,
    ) -> None:
        super().__init__(n, indices)
        k = self.indices.size
        self.inertia = gain_matrix("impedance.inertia", inertia, k)
        self.inertia.flags.writeable = False
        self.damping = gain_matrix("impedance.damping", damping, k)
        self._rhs = np.zeros(k)

    @property
    def rhs_buffer(self) -> np.ndarray:
        """The last right-hand side itself (a compiled step writes it in place), (k,)."""
        return self._rhs

    @property
    def force_error(self) -> np.ndarray:
        """The last right-hand side ((I − P) τ_d − τ_ext) on the indices [N m], shape (k,)."""
        return self._rhs.copy()

    def right_hand_side(
        self, P: npt.ArrayLike, tau_desired: npt.ArrayLike, tau_external: npt.ArrayLike
    ) -> np.ndarray:
        """((I − P) τ_d − τ_ext) on the active indices [N m], shape (k,): eq. (23)'s right side.

        Args:
            P: Motion-subspace projector of the segment, shape (n, n) (eq. 22).
            tau_desired: τ_d = Jᵀ F_d [N m], shape (n,).
            tau_external: τ_ext = Jᵀ F_ext [N m], shape (n,).
        """
        P = np.asarray(P, dtype=float)
        if P.shape != (self.n, self.n):
            raise InvalidParameterError("P", P.shape, f"shape ({self.n}, {self.n})")
        tau_d = self._vector("tau_desired", tau_desired)
        tau_ext = self._vector("tau_external", tau_external)
        rhs = tau_d - P @ tau_d - tau_ext
        return rhs[self.indices]

    def step(
        self,
        P: npt.ArrayLike,
        tau_desired: npt.ArrayLike,
        tau_external: npt.ArrayLike,
        dt: float,
    ) -> Correction:
        """Advance the correction by dt: Δq̈ = M_H,d⁻¹ [(I − P) τ_d − τ_ext − B_H,d Δq̇] (24).

        Args:
            P: Motion-subspace projector, shape (n, n).
            tau_desired: Jᵀ F_d [N m], shape (n,).
            tau_external: Jᵀ F_ext [N m], shape (n,).
            dt: Control period [s], >= 0.

        Returns:
            The correction after the step (all zeros while inactive).
        """
        self.advance(P, tau_desired, tau_external, dt)
        return self.correction()

    def advance(
        self,
        P: npt.ArrayLike,
        tau_desired: npt.ArrayLike,
        tau_external: npt.ArrayLike,
        dt: float,
    ) -> None:
        """:meth:`step` without building the returned correction (read :attr:`state`)."""
        rhs = self.right_hand_side(P, tau_desired, tau_external)
        dt = _dt(dt)
        self._rhs = rhs
        if self._active:
            self._integrate(self.inertia, rhs - self.damping @ self._dqd, dt)
