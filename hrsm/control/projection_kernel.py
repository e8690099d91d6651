"""The projections of :mod:`hrsm.control.projection` in compiled calls (eqs. 22, 32, 52-54).

:func:`lower_inverse_kernel` inverts the Cholesky factor a
:class:`~hrsm.control.projection.MassSolver` keeps (L⁻¹ of M = L Lᵀ);
:func:`constraint_projection_kernel` is
:func:`~hrsm.control.projection.apply_constraint_projector` and
:func:`axis_projection_kernel` is :func:`~hrsm.control.projection.apply_axis_projectors`,
both from that factor, in explicit loops (the k×k eigen-decomposition by numba's LAPACK).
The array forms stay the reference (a test holds them equal to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = ["axis_projection_kernel", "constraint_projection_kernel", "lower_inverse_kernel"]

_TINY = float(np.finfo(float).tiny)


@njit(cache=True)
def lower_inverse_kernel(L: np.ndarray, out: np.ndarray) -> None:
    """L⁻¹ of a lower-triangular L with a positive diagonal, into ``out`` (n, n).

    By forward substitution of each column of I. The factor itself comes from LAPACK
    (``numpy.linalg.cholesky``): a Cholesky in explicit loops differs from it by ~1e-13 on
    the arm's M (condition ~3e5), enough to move M⁻¹B by 1e-9 relative.

    Args:
        L: Lower-triangular matrix, (n, n) (its strict upper triangle is not read).
        out: Output, L⁻¹ (lower triangular), (n, n).
    """
    n = L.shape[0]
    for j in range(n):  # column j of L⁻¹ solves L x = e_j
        for i in range(j):
            out[i, j] = 0.0
        out[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            total = 0.0
            for k in range(j, i):
                total -= L[i, k] * out[k, j]
            out[i, j] = total / L[i, i]


@njit(cache=True)
def _damped_scalar(value: float, damping_threshold: float) -> float:
    """projection._damped_inverse_scalar."""
    eigenvalue = max(0.5 * (value + value), 0.0)
    if eigenvalue <= _TINY:
        return 0.0
    epsilon = damping_threshold * eigenvalue
    if eigenvalue < epsilon:
        rho2 = epsilon**2 * (1.0 - (eigenvalue / epsilon) ** 2)
        if rho2 != 0.0:
            return eigenvalue / (eigenvalue**2 + rho2)
    return 1.0 / eigenvalue


@njit(cache=True)
def _solve_rows(L_inv: np.ndarray, A: np.ndarray) -> np.ndarray:
    """M⁻¹ Aᵀ = L⁻ᵀ (L⁻¹ Aᵀ), (n, m)."""
    n, m = L_inv.shape[0], A.shape[0]
    Y = np.zeros((n, m))
    for i in range(n):
        for r in range(m):
            total = 0.0
            for k in range(i + 1):
                total += L_inv[i, k] * A[r, k]
            Y[i, r] = total
    X = np.zeros((n, m))
    for i in range(n):
        for r in range(m):
            total = 0.0
            for k in range(i, n):
                total += L_inv[k, i] * Y[k, r]
            X[i, r] = total
    return X


@njit(cache=True)
def constraint_projection_kernel(
    L_inv: np.ndarray, A: np.ndarray, tau: np.ndarray, damping_threshold: float, out: np.ndarray
) -> bool:
    """P τ = τ − Aᵀ (A M⁻¹ Aᵀ)⁺ (M⁻¹Aᵀ)ᵀ τ with the variable damping; False if not finite.

    Args:
        L_inv: L⁻¹ of M = L Lᵀ, (n, n).
        A: Constraint (or task) rows, (m, n).
        tau: Torque [N m], (n,).
        damping_threshold: ε / λ_max below which damping starts.
        out: Output, P τ [N m], (n,).
    """
    m, n = A.shape[0], A.shape[1]
    X = _solve_rows(L_inv, A)
    S = np.zeros((m, m))
    for r in range(m):
        for c in range(m):
            total = 0.0
            for i in range(n):
                total += A[r, i] * X[i, c]
            S[r, c] = total
    for r in range(m):
        for c in range(m):
            if not math.isfinite(S[r, c]):
                return False
    S_inv = np.zeros((m, m))
    if m == 1:
        S_inv[0, 0] = _damped_scalar(S[0, 0], damping_threshold)
    elif m > 1:
        symmetric = 0.5 * (S + S.T)
        eigenvalues, U = np.linalg.eigh(symmetric)
        for r in range(m):
            eigenvalues[r] = max(eigenvalues[r], 0.0)
        largest = eigenvalues[m - 1]
        if largest > _TINY:
            epsilon = damping_threshold * largest
            smallest = eigenvalues[0]
            rho2 = epsilon**2 * (1.0 - (smallest / epsilon) ** 2) if smallest < epsilon else 0.0
            inverse = np.zeros(m)
            for r in range(m):
                if rho2 == 0.0:
                    inverse[r] = 1.0 / eigenvalues[r]
                else:
                    inverse[r] = eigenvalues[r] / (eigenvalues[r] ** 2 + rho2)
            for r in range(m):
                for c in range(m):
                    total = 0.0
                    for k in range(m):
                        total += (U[r, k] * inverse[k]) * U[c, k]
                    S_inv[r, c] = total
    z = np.zeros(m)
    for r in range(m):
        total = 0.0
        for i in range(n):
            total += X[i, r] * tau[i]
        z[r] = total
    y = np.zeros(m)
    for r in range(m):
        total = 0.0
        for c in range(m):
            total += S_inv[r, c] * z[c]
        y[r] = total
    for i in range(n):
        total = 0.0
        for r in range(m):
            total += A[r, i] * y[r]
        out[i] = tau[i] - total
    return True


@njit(cache=True)
def axis_projection_kernel(
    L_inv: np.ndarray,
    J_linear: np.ndarray,
    torques: np.ndarray,
    damping_threshold: float,
    out: np.ndarray,
) -> bool:
    """P_a τ_a for a = x, y, z (eqs. 52-54) as columns; False if not finite.

    Args:
        L_inv: L⁻¹ of M = L Lᵀ, (n, n).
        J_linear: World linear Jacobian of the point C_j, (3, n).
        torques: τ_x, τ_y, τ_z as columns [N m], (n, 3).
        damping_threshold: ε / λ_max below which damping starts.
        out: Output, the columns P_a τ_a [N m], (n, 3).
    """
    n = J_linear.shape[1]
    X = _solve_rows(L_inv, J_linear)
    for a in range(3):
        S = 0.0
        along = 0.0
        for i in range(n):
            S += J_linear[a, i] * X[i, a]
            along += X[i, a] * torques[i, a]
        if not math.isfinite(S):
            return False
        along = _damped_scalar(S, damping_threshold) * along
        for i in range(n):
            out[i, a] = torques[i, a] - J_linear[a, i] * along
    return True
