"""The numpy forms of the projections (eqs. 22, 32, 37, 52-54): the kernels' reference.

P formed explicitly; :func:`apply_constraint_projector` and :func:`apply_axis_projectors` are
the references of :mod:`hrsm.control.projection_kernel` (which take L⁻¹ of M = L Lᵀ where these
take M or its :class:`MassSolver`). The rest of this docstring is the math.

For a Pfaffian constraint A q̇ = 0 (A of shape (k, n)) and a mass matrix M (n, n, SPD):

    P = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹                                    (eqs. 22, 32)

P acts on **torques**: ``P τ`` is the part of τ that produces no acceleration across the
constraint (A M⁻¹ P = 0) and ``(I − P) τ = Aᵀ λ`` the part that only pushes along it. The
exact identities, for any SPD M and any A of full row rank, are

    P² = P,   P Aᵀ = 0,   A M⁻¹ P = 0,   P M = M Pᵀ (P M is symmetric).

The dynamically consistent pseudo-inverse (eq. 37) is J^# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, and its
torque null-space projector I − Jᵀ (J^#)ᵀ is P with A = J.

Numerics: M is never inverted: M⁻¹Aᵀ by :meth:`MassSolver.solve` (L⁻ᵀ (L⁻¹ Aᵀ), LU if M
is not numerically SPD).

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
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.errors import InvalidParameterError

__all__ = [
    "DEFAULT_DAMPING_THRESHOLD",
    "MassSolver",
    "apply_axis_projectors",
    "apply_constraint_projector",
    "axis_projectors",
    "constraint_projector",
    "damped_spd_inverse",
    "dynamically_consistent_pinv",
    "null_space_projector",
]

_TINY = float(np.finfo(float).tiny)


def _rows(name: str, A: npt.ArrayLike, n: int) -> np.ndarray:
    A = np.asarray(A, dtype=float)
    if A.ndim == 1:
        A = A[np.newaxis, :]
    if A.ndim != 2 or A.shape[1] != n:
        raise InvalidParameterError(name, A.shape, f"shape (k, {n}) to match M ({n}x{n})")
    if not np.all(np.isfinite(A)):
        raise InvalidParameterError(name, "non-finite entries", "finite values")
    return A


def _solver(M: npt.ArrayLike | MassSolver) -> MassSolver:
    return M if isinstance(M, MassSolver) else MassSolver(M)


def _damped_inverse_scalar(value: float, damping_threshold: float) -> float:
    """:func:`damped_spd_inverse` of the 1×1 matrix [value] (its eigenvalue is value)."""
    eigenvalue = max(0.5 * (value + value), 0.0)
    if eigenvalue <= _TINY:
        return 0.0
    epsilon = damping_threshold * eigenvalue
    if eigenvalue < epsilon:
        rho2 = epsilon**2 * (1.0 - (eigenvalue / epsilon) ** 2)
        if rho2 != 0.0:
            return eigenvalue / (eigenvalue**2 + rho2)
    return 1.0 / eigenvalue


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
    if S.shape == (1, 1):  # one constraint: the same arithmetic on the single eigenvalue
        return np.array([[_damped_inverse_scalar(float(S[0, 0]), damping_threshold)]])
    eigenvalues, U = np.linalg.eigh(0.5 * (S + S.T))
    eigenvalues = eigenvalues.clip(0.0, None)
    largest = float(eigenvalues[-1]) if eigenvalues.size else 0.0
    if largest <= _TINY:
        return np.zeros_like(S)
    epsilon = damping_threshold * largest
    smallest = float(eigenvalues[0])
    rho2 = epsilon**2 * (1.0 - (smallest / epsilon) ** 2) if smallest < epsilon else 0.0
    if rho2 == 0.0:
        inverse_eigenvalues = 1.0 / eigenvalues
    else:
        inverse_eigenvalues = eigenvalues / (eigenvalues**2 + rho2)
    return (U * inverse_eigenvalues) @ U.T


def _constraint_terms(
    M: npt.ArrayLike | MassSolver, A: npt.ArrayLike, name: str, damping_threshold: float
) -> tuple[MassSolver, np.ndarray, np.ndarray, np.ndarray]:
    """(solver, A (k, n), M⁻¹Aᵀ (n, k), (A M⁻¹ Aᵀ)⁺ (k, k)) of a constraint or task matrix."""
    solver = _solver(M)
    A = _rows(name, A, solver.size)
    Minv_At = solver.solve(A.T)
    return solver, A, Minv_At, damped_spd_inverse(A @ Minv_At, damping_threshold)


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
    _, _, Minv_Jt, S_inv = _constraint_terms(M, J, "J", damping_threshold)
    return Minv_Jt @ S_inv


def constraint_projector(
    M: npt.ArrayLike | MassSolver,
    A: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """P = I − Aᵀ (A M⁻¹ Aᵀ)⁻¹ A M⁻¹, eqs. (22) and (32).

    Args:
        M: Mass matrix, SPD, shape (n, n) [kg m²], or its :class:`MassSolver`.
        A: Pfaffian constraint matrix, shape (k, n) (or (n,) for one constraint). For a point
            contact with normal n̂ on link k: A = n̂ᵀ J_k.
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        P, shape (n, n): the projector onto the motion subspace (rank n − k); I − P onto the
        constraint-force subspace.
    """
    solver, A, Minv_At, S_inv = _constraint_terms(M, A, "A", damping_threshold)
    return np.eye(solver.size) - A.T @ S_inv @ Minv_At.T


def apply_constraint_projector(
    M: npt.ArrayLike | MassSolver,
    A: npt.ArrayLike,
    tau: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """P τ = τ − Aᵀ (A M⁻¹ Aᵀ)⁻¹ (M⁻¹Aᵀ)ᵀ τ without forming P (:func:`constraint_projector`).

    Args:
        M: Mass matrix, SPD, shape (n, n), or its :class:`MassSolver`.
        A: Constraint (or task) matrix, shape (k, n) (or (n,)).
        tau: Torque [N m], shape (n,).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        P τ [N m], shape (n,).
    """
    _, A, Minv_At, S_inv = _constraint_terms(M, A, "A", damping_threshold)
    tau = np.asarray(tau, dtype=float)
    return tau - A.T @ (S_inv @ (Minv_At.T @ tau))


def null_space_projector(
    M: npt.ArrayLike | MassSolver,
    J: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """The dynamically consistent torque null-space projector N = I − Jᵀ (J^#)ᵀ.

    A torque ``N τ`` produces no task acceleration: J M⁻¹ N τ = 0 (Khatib 1987). It equals
    :func:`constraint_projector` with A = J, and is the transpose of the velocity projector
    I − J^# J that eq. (61) writes (:func:`apply_constraint_projector` applies it to one
    torque without forming it).

    Args:
        M: Mass matrix, SPD, shape (n, n), or its :class:`MassSolver`.
        J: Stacked primary-task Jacobian J_aug, shape (m, n).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        N, shape (n, n).
    """
    return constraint_projector(M, J, damping_threshold)


def _axis_terms(
    M: npt.ArrayLike | MassSolver, J_linear: npt.ArrayLike
) -> tuple[MassSolver, np.ndarray, np.ndarray]:
    solver = _solver(M)
    J_linear = _rows("J_linear", J_linear, solver.size)
    if J_linear.shape[0] != 3:
        raise InvalidParameterError("J_linear", J_linear.shape, f"shape (3, {solver.size})")
    return solver, J_linear, solver.solve(J_linear.T)


def axis_projectors(
    M: npt.ArrayLike | MassSolver,
    J_linear: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-axis projections P_x, P_y, P_z of eqs. (52)-(54).

    The Pfaffian constraint of axis a is the a-th row of the linear Jacobian of C_j,
    A_a = e_aᵀ J (1×n): P_a removes from a torque the part that accelerates C_j along a.

    Args:
        M: Mass matrix, SPD, shape (n, n), or its :class:`MassSolver`.
        J_linear: World-frame linear Jacobian of the point C_j, shape (3, n).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        (P_x, P_y, P_z), each of shape (n, n).
    """
    solver, J_linear, Minv_Jt = _axis_terms(M, J_linear)
    identity = np.eye(solver.size)
    projectors = []
    for axis in range(3):
        row = J_linear[axis : axis + 1]
        column = Minv_Jt[:, axis : axis + 1]
        S = row @ column
        projectors.append(identity - row.T @ damped_spd_inverse(S, damping_threshold) @ column.T)
    return projectors[0], projectors[1], projectors[2]


def apply_axis_projectors(
    M: npt.ArrayLike | MassSolver,
    J_linear: npt.ArrayLike,
    axis_torques: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """P_a τ_a for a = x, y, z (:func:`axis_projectors`) without forming the P_a.

    Args:
        M: Mass matrix, SPD, shape (n, n), or its :class:`MassSolver`.
        J_linear: World-frame linear Jacobian of the point C_j, shape (3, n).
        axis_torques: τ_x, τ_y, τ_z as columns [N m], shape (n, 3).
        damping_threshold: See :func:`damped_spd_inverse`.

    Returns:
        The columns P_a τ_a [N m], shape (n, 3).
    """
    solver, J_linear, Minv_Jt = _axis_terms(M, J_linear)
    torques = np.asarray(axis_torques, dtype=float)
    if torques.shape != (solver.size, 3):
        raise InvalidParameterError("axis_torques", torques.shape, f"shape ({solver.size}, 3)")
    if not damping_threshold > 0.0:
        raise InvalidParameterError("damping_threshold", damping_threshold, "a number > 0")
    S = np.diagonal(J_linear @ Minv_Jt).tolist()  # A_a M⁻¹ A_aᵀ per axis
    S_inv = np.array([_damped_inverse_scalar(x, damping_threshold) for x in S])
    along = S_inv * np.diagonal(Minv_Jt.T @ torques)  # (A M⁻¹Aᵀ)⁻¹ (M⁻¹A_aᵀ)ᵀ τ_a
    return torques - J_linear.T * along
