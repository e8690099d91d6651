"""Constraint projections and the dynamically consistent pseudo-inverse (eqs. 22, 32, 37, 52-54).

For a Pfaffian constraint A q̇ = 0 (A of shape (k, n)) and a mass matrix M (n, n, SPD):

    P = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹                                    (eqs. 22, 32)

P acts on **torques**: ``P τ`` is the part of τ that produces no acceleration across the
constraint (A M⁻¹ P = 0) and ``(I − P) τ = Aᵀ λ`` the part that only pushes along it. The
exact identities, for any SPD M and any A of full row rank, are

    P² = P,   P Aᵀ = 0,   A M⁻¹ P = 0,   P M = M Pᵀ (P M is symmetric).

The dynamically consistent pseudo-inverse (eq. 37) is J^# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, and its
torque null-space projector I − Jᵀ (J^#)ᵀ is P with A = J.

Numerics: M is never inverted. M⁻¹Aᵀ comes from a Cholesky factorisation of M (an LU solve
falls back when M is not numerically SPD). The small k×k matrix S = A M⁻¹ Aᵀ is inverted
through its eigen-decomposition with **variable damping** (Nakamura & Hanafusa 1986): with
λ_min, λ_max the extreme eigenvalues of S and ε = ``damping_threshold`` · λ_max,

    S⁺ = U diag(λ_i / (λ_i² + ρ²)) Uᵀ,   ρ² = ε² (1 − (λ_min/ε)²) if λ_min < ε, else 0.

So a well-conditioned S (λ_min/λ_max ≥ 1e-6 by default) is inverted exactly, and a
rank-deficient A (a zero row, two parallel rows) gives a bounded, continuous result instead
of an exception: the lost directions are simply not constrained. An all-zero A gives P = I.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hrsm.errors import InvalidParameterError

__all__ = [
    "DEFAULT_DAMPING_THRESHOLD",
    "axis_projectors",
    "constraint_projector",
    "damped_spd_inverse",
    "dynamically_consistent_pinv",
    "null_space_projector",
]

#: Relative eigenvalue of A M⁻¹ Aᵀ below which damping starts (see the module docstring).
DEFAULT_DAMPING_THRESHOLD = 1e-6


def _mass_matrix(M: npt.ArrayLike) -> np.ndarray:
    M = np.asarray(M, dtype=float)
    if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
        raise InvalidParameterError("M", M.shape, "a square (n, n) mass matrix")
    if not np.all(np.isfinite(M)):
        raise InvalidParameterError("M", "non-finite entries", "a finite SPD matrix")
    return M


def _rows(name: str, A: npt.ArrayLike, n: int) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.ndim == 1:
        A = A[np.newaxis, :]
    if A.ndim != 2 or A.shape[1] != n:
        raise InvalidParameterError(name, A.shape, f"shape (k, {n}) to match M ({n}x{n})")
    if not np.all(np.isfinite(A)):
        raise InvalidParameterError(name, "non-finite entries", "finite values")
    return A


def _solve_mass(M: np.ndarray, B: np.ndarray) -> np.ndarray:
    """M⁻¹ B through Cholesky (LU if M is not numerically SPD)."""
    try:
        L = np.linalg.cholesky(M)
    except np.linalg.LinAlgError:
        return np.linalg.solve(M, B)
    return np.linalg.solve(L.T, np.linalg.solve(L, B))


def damped_spd_inverse(
    S: npt.ArrayLike, damping_threshold: float = DEFAULT_DAMPING_THRESHOLD
) -> np.ndarray:
    """Inverse of a symmetric positive semi-definite k×k matrix with variable damping.

    Args:
        S: Symmetric PSD matrix, shape (k, k) (e.g. A M⁻¹ Aᵀ).
        damping_threshold: ε / λ_max below which damping starts, > 0 (module docstring).

    Returns:
        S⁻¹ when λ_min ≥ ε, else the damped inverse; zeros when S is zero. Shape (k, k).
    """
    S = np.asarray(S, dtype=float)
    if S.ndim != 2 or S.shape[0] != S.shape[1]:
        raise InvalidParameterError("S", S.shape, "a square matrix")
    if not damping_threshold > 0.0:
        raise InvalidParameterError("damping_threshold", damping_threshold, "a number > 0")
    eigenvalues, U = np.linalg.eigh(0.5 * (S + S.T))
    eigenvalues = np.clip(eigenvalues, 0.0, None)
    largest = float(eigenvalues[-1]) if eigenvalues.size else 0.0
    if largest <= np.finfo(float).tiny:
        return np.zeros_like(S)
    epsilon = damping_threshold * largest
    smallest = float(eigenvalues[0])
    rho2 = epsilon**2 * (1.0 - (smallest / epsilon) ** 2) if smallest < epsilon else 0.0
    if rho2 == 0.0:
        inverse_eigenvalues = 1.0 / eigenvalues
    else:
        inverse_eigenvalues = eigenvalues / (eigenvalues**2 + rho2)
    return (U * inverse_eigenvalues) @ U.T


def dynamically_consistent_pinv(
    M: npt.ArrayLike, J: npt.ArrayLike, damping_threshold: float = DEFAULT_DAMPING_THRESHOLD
) -> np.ndarray:
    """J^# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, eq. (37).

    Args:
        M: Mass matrix, SPD, shape (n, n).
        J: Task Jacobian, shape (m, n) (or (n,) for one row).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        J^#, shape (n, m). J J^# = I for a full-row-rank J.
    """
    M = _mass_matrix(M)
    J = _rows("J", J, M.shape[0])
    Minv_Jt = _solve_mass(M, J.T)
    S = J @ Minv_Jt
    return Minv_Jt @ damped_spd_inverse(S, damping_threshold)


def constraint_projector(
    M: npt.ArrayLike, A: npt.ArrayLike, damping_threshold: float = DEFAULT_DAMPING_THRESHOLD
) -> np.ndarray:
    """P = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹, eqs. (22) and (32).

    Args:
        M: Mass matrix, SPD, shape (n, n) [kg m²].
        A: Pfaffian constraint matrix, shape (k, n) (or (n,) for one constraint). For a point
            contact with normal n̂ on link k: A = n̂ᵀ J_k.
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        P, shape (n, n): the projector onto the motion subspace (rank n − k); I − P onto the
        constraint-force subspace.
    """
    M = _mass_matrix(M)
    A = _rows("A", A, M.shape[0])
    Minv_At = _solve_mass(M, A.T)
    S = A @ Minv_At
    return np.eye(M.shape[0]) - A.T @ damped_spd_inverse(S, damping_threshold) @ Minv_At.T


def null_space_projector(
    M: npt.ArrayLike, J: npt.ArrayLike, damping_threshold: float = DEFAULT_DAMPING_THRESHOLD
) -> np.ndarray:
    """The dynamically consistent torque null-space projector N = I − Jᵀ (J^#)ᵀ.

    A torque ``N τ`` produces no task acceleration: J M⁻¹ N τ = 0 (Khatib 1987). It equals
    :func:`constraint_projector` with A = J, and is the transpose of the velocity projector
    I − J^# J that eq. (61) writes.

    Args:
        M: Mass matrix, SPD, shape (n, n).
        J: Stacked primary-task Jacobian J_aug, shape (m, n).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        N, shape (n, n).
    """
    return constraint_projector(M, J, damping_threshold)


def axis_projectors(
    M: npt.ArrayLike,
    J_linear: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-axis projections P_x, P_y, P_z of eqs. (52)-(54).

    The Pfaffian constraint of axis a is the a-th row of the linear Jacobian of C_j,
    A_a = e_aᵀ J (1×n): P_a removes from a torque the part that accelerates C_j along a.

    Args:
        M: Mass matrix, SPD, shape (n, n).
        J_linear: World-frame linear Jacobian of the point C_j, shape (3, n).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        (P_x, P_y, P_z), each of shape (n, n).
    """
    M = _mass_matrix(M)
    J_linear = _rows("J_linear", J_linear, M.shape[0])
    if J_linear.shape[0] != 3:
        raise InvalidParameterError("J_linear", J_linear.shape, f"shape (3, {M.shape[0]})")
    Minv_Jt = _solve_mass(M, J_linear.T)
    identity = np.eye(M.shape[0])
    projectors = []
    for axis in range(3):
        row = J_linear[axis : axis + 1]
        column = Minv_Jt[:, axis : axis + 1]
        S = row @ column
        projectors.append(identity - row.T @ damped_spd_inverse(S, damping_threshold) @ column.T)
    return projectors[0], projectors[1], projectors[2]
