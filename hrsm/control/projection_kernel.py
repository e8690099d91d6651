"""The projections of :mod:`hrsm.control.projection` as compiled calls (eqs. 22, 32, 52-54).

:func:`constraint_projection_kernel` (P τ, eqs. 22, 32, 61) and :func:`axis_projection_kernel`
(P_a τ_a, eqs. 52-54) from L⁻¹ of M = L Lᵀ (:class:`~hrsm.control.mass.MassSolver`), in
explicit loops (the k×k eigen-decomposition by numba's LAPACK). Their numpy forms are in
``tests/reference/projection.py`` (a test holds them equal to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit
from hrsm.primitives import TINY, damped_inverse_scalar

__all__ = ["axis_projection_kernel", "constraint_projection_kernel", "damped_spd_inverse_kernel"]


@njit(cache=True)
def _times(matrix: np.ndarray, vector: np.ndarray, out: np.ndarray) -> np.ndarray:
    """The product matrix @ vector into ``out`` (each entry summed in column order)."""
    for r in range(matrix.shape[0]):
        total = 0.0
        for c in range(matrix.shape[1]):
            total += matrix[r, c] * vector[c]
        out[r] = total
    return out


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
def damped_spd_inverse_kernel(S: np.ndarray, damping_threshold: float, out: np.ndarray):
    """S⁺ of a symmetric PSD k×k S with the variable damping (eqs. 32, 37), into ``out``.

    Eigen-decomposition of (S + Sᵀ)/2 (eigenvalues clipped at 0); with ε = threshold · λ_max,
    S⁺ = U diag(λ_i / (λ_i² + ρ²)) Uᵀ, ρ² = ε² (1 − (λ_min/ε)²) if λ_min < ε, else 0 (the
    exact inverse). Zeros when λ_max ≤ TINY; k = 1 by :func:`~hrsm.primitives.
    damped_inverse_scalar`. Returns ``out``.
    """
    m = S.shape[0]
    for r in range(m):
        for c in range(m):
            out[r, c] = 0.0
    if m == 1:
        out[0, 0] = damped_inverse_scalar(S[0, 0], damping_threshold)
        return out
    if m == 0:
        return out
    eigenvalues, U = np.linalg.eigh(0.5 * (S + S.T))
    for r in range(m):
        eigenvalues[r] = max(eigenvalues[r], 0.0)
    largest = eigenvalues[m - 1]
    if largest <= TINY:
        return out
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
            out[r, c] = total
    return out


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
    S_inv = damped_spd_inverse_kernel(S, damping_threshold, np.zeros((m, m)))
    z = _times(X.T, tau, np.zeros(m))  # (M⁻¹Aᵀ)ᵀ τ
    y = _times(S_inv, z, np.zeros(m))
    correction = _times(A.T, y, np.zeros(n))
    for i in range(n):
        out[i] = tau[i] - correction[i]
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
        along = damped_inverse_scalar(S, damping_threshold) * along
        for i in range(n):
            out[i, a] = torques[i, a] - J_linear[a, i] * along
    return True
