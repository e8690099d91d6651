"""Constraint projections and the dynamically consistent pseudo-inverse (eqs. 22, 32, 37, 52-54).

For a Pfaffian constraint A q̇ = 0 (A of shape (k, n)) and a mass matrix M (n, n, SPD):

    P = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹                                    (eqs. 22, 32)

P acts on **torques**: ``P τ`` is the part of τ that produces no acceleration across the
constraint (A M⁻¹ P = 0) and ``(I − P) τ = Aᵀ λ`` the part that only pushes along it. The
exact identities, for any SPD M and any A of full row rank, are

    P² = P,   P Aᵀ = 0,   A M⁻¹ P = 0,   P M = M Pᵀ (P M is symmetric).

The dynamically consistent pseudo-inverse (eq. 37) is J^# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, and its
torque null-space projector I − Jᵀ (J^#)ᵀ is P with A = J.

Numerics: M is never inverted. M⁻¹Aᵀ comes from a Cholesky factorisation M = L Lᵀ, as
L⁻ᵀ (L⁻¹ Aᵀ) with the inverse of the triangular factor. Every function taking M also takes a
:class:`~hrsm.control.mass.MassSolver`, which keeps L⁻¹: a controller factorises M once per
control period and shares it among all its projectors and pseudo-inverses.
:func:`apply_constraint_projector` and :func:`apply_axis_projectors` are the compiled calls of
:mod:`hrsm.control.projection_kernel` (their numpy forms, with P formed, are in
``tests/reference/projection.py``).

The small k×k matrix S = A M⁻¹ Aᵀ is inverted through its eigen-decomposition with
**variable damping** (Nakamura & Hanafusa 1986): with λ_min, λ_max the extreme eigenvalues
of S and ε = ``damping_threshold`` · λ_max,

    S⁺ = U diag(λ_i / (λ_i² + ρ²)) Uᵀ,   ρ² = ε² (1 − (λ_min/ε)²) if λ_min < ε, else 0.

So a well-conditioned S (λ_min/λ_max ≥ 1e-6 by default) is inverted exactly, and a
rank-deficient A (a zero row, two parallel rows) gives a bounded, continuous result instead
of an exception: the lost directions are simply not constrained. An all-zero A gives P = I.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hrsm.control.mass import MassSolver
from hrsm.control.projection_kernel import (
    axis_projection_kernel,
    constraint_projection_kernel,
    damped_spd_inverse_kernel,
)
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.validation import all_finite

__all__ = [
    "DEFAULT_DAMPING_THRESHOLD",
    "MassSolver",
    "apply_axis_projectors",
    "apply_constraint_projector",
    "damped_spd_inverse",
    "dynamically_consistent_pinv",
]

#: Relative eigenvalue of A M⁻¹ Aᵀ below which damping starts (see the module docstring).
DEFAULT_DAMPING_THRESHOLD = 1e-6


def _rows(name: str, A: npt.ArrayLike, n: int) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.ndim == 1:
        A = A[np.newaxis, :]
    if A.ndim != 2 or A.shape[1] != n:
        raise InvalidParameterError(name, A.shape, f"shape (k, {n}) to match M ({n}x{n})")
    if not all_finite(A):
        raise InvalidParameterError(name, "non-finite entries", "finite values")
    return A


def _solver(M: npt.ArrayLike | MassSolver) -> MassSolver:
    return M if isinstance(M, MassSolver) else MassSolver(M)


def _apply(kernel, M, rows: tuple[str, npt.ArrayLike], torques, damping_threshold: float):
    """``kernel(L⁻¹, rows, torques, threshold, out)`` on checked inputs; ``out``.

    ``rows`` and ``torques`` are (name, value) pairs; torques of shape (n,) take any number of
    rows, torques of shape (n, 3) (one column per axis) take three.
    """
    solver = _solver(M)
    (row_name, A), (name, tau) = rows, torques
    A = _rows(row_name, A, solver.size)
    tau = np.asarray(tau, dtype=float)
    n = solver.size
    shape = (n,) if tau.ndim < 2 else (n, 3)
    if tau.shape != shape or (tau.ndim == 2 and A.shape[0] != 3) or not damping_threshold > 0.0:
        raise InvalidParameterError(
            f"{row_name}/{name}/damping_threshold",
            (A.shape, tau.shape, damping_threshold),
            f"({'3' if tau.ndim == 2 else 'k'}, {n}), {shape}, > 0",
        )
    L_inv = solver.lower_inverse
    if L_inv is None:
        raise InvalidStateError("M", "not numerically positive definite", "an SPD mass matrix")
    out = np.empty(shape)
    if not kernel(L_inv, A, tau, damping_threshold, out):
        raise InvalidStateError(f"{row_name} M⁻¹ {row_name}ᵀ", "non-finite entries", "finite")
    return out


def damped_spd_inverse(
    S: npt.ArrayLike, damping_threshold: float = DEFAULT_DAMPING_THRESHOLD
) -> np.ndarray:
    """Inverse of a symmetric positive semi-definite k×k matrix with variable damping.

    Args:
        S: Symmetric PSD matrix, shape (k, k) (e.g. A M⁻¹ Aᵀ).
        damping_threshold: ε / λ_max below which damping starts, > 0 (module docstring).

    Returns:
        S⁻¹ when λ_min ≥ ε, else the damped inverse; zeros when S is zero. Shape (k, k).
        By :func:`~hrsm.control.projection_kernel.damped_spd_inverse_kernel`.
    """
    S = np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[0] != S.shape[1]:
        raise InvalidParameterError("S", S.shape, "a square matrix")
    if not damping_threshold > 0.0:
        raise InvalidParameterError("damping_threshold", damping_threshold, "a number > 0")
    if not np.all(np.isfinite(S)):
        raise InvalidParameterError("S", "non-finite entries", "finite values")
    return damped_spd_inverse_kernel(S, float(damping_threshold), np.empty_like(S))


def dynamically_consistent_pinv(
    M: npt.ArrayLike | MassSolver,
    J: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """J^# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, eq. (37).

    Args:
        M: Mass matrix, SPD, shape (n, n), or its :class:`MassSolver`.
        J: Task Jacobian, shape (m, n) (or (n,) for one row).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        J^#, shape (n, m). J J^# = I for a full-row-rank J.
    """
    solver = _solver(M)
    J = _rows("J", J, solver.size)
    Minv_Jt = solver.solve(J.T)
    return Minv_Jt @ damped_spd_inverse(J @ Minv_Jt, damping_threshold)


def apply_constraint_projector(
    M: npt.ArrayLike | MassSolver,
    A: npt.ArrayLike,
    tau: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """P τ = τ − Aᵀ (A M⁻¹ Aᵀ)⁺ (M⁻¹Aᵀ)ᵀ τ, P = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹ (eqs. 22, 32).

    With A = J_aug this is the dynamically consistent torque null-space projector
    N = I − Jᵀ (J^#)ᵀ applied to τ (eq. 61): J M⁻¹ N τ = 0 (Khatib 1987).

    Args:
        M: Mass matrix, SPD, shape (n, n), or its :class:`MassSolver`.
        A: Constraint (or task) matrix, shape (k, n) (or (n,)).
        tau: Torque [N m], shape (n,).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        P τ [N m], shape (n,).

    Raises:
        InvalidStateError: M not numerically SPD, or A M⁻¹ Aᵀ not finite.
    """
    return _apply(constraint_projection_kernel, M, ("A", A), ("tau", tau), damping_threshold)


def apply_axis_projectors(
    M: npt.ArrayLike | MassSolver,
    J_linear: npt.ArrayLike,
    axis_torques: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """P_a τ_a for a = x, y, z, the per-axis projections of eqs. (52)-(54).

    The Pfaffian constraint of axis a is the a-th row of the linear Jacobian of C_j,
    A_a = e_aᵀ J (1×n): P_a removes from a torque the part that accelerates C_j along a.

    Args:
        M: Mass matrix, SPD, shape (n, n), or its :class:`MassSolver`.
        J_linear: World-frame linear Jacobian of the point C_j, shape (3, n).
        axis_torques: τ_x, τ_y, τ_z as columns [N m], shape (n, 3).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        The columns P_a τ_a [N m], shape (n, 3).

    Raises:
        InvalidStateError: M not numerically SPD, or A_a M⁻¹ A_aᵀ not finite.
    """
    return _apply(
        axis_projection_kernel,
        M,
        ("J_linear", J_linear),
        ("axis_torques", axis_torques),
        damping_threshold,
    )
