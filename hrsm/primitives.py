"""The compiled geometric and numerical primitives every kernel calls: one copy of each.

Each is a small ``@njit`` function in scalar arithmetic (LLVM inlines it into its caller):

- :func:`segment_closest_parameters`: s, t of the closest points of two segments (eq. (8);
  Ericson, *Real-Time Collision Detection*, §5.1.9, clamped to [0, 1]).
- :func:`shifted_point_column`: a world Jacobian column J = [v_o; ω] shifted to a point c,
  v_c = v_o + ω × c (the point Jacobian of a frame's world Jacobian, ``pin.WORLD``).
- :func:`rotation_of_quaternion`: R of a quaternion [x, y, z, w] term by term as Eigen's
  ``Quaternion::toRotationMatrix`` (not normalised first).
- :func:`damped_inverse_scalar`: the damped inverse of a 1×1 SPD value (eq. (32)'s S⁺).
- :func:`cholesky_lower_of_block` and :func:`cholesky_solve_vector`: M̂ = L Lᵀ of a
  principal block picked by an index array, and M̂⁻¹ b by two triangular solves.

:mod:`hrsm.geometry`'s numpy API and every kernel in :mod:`hrsm.contact`, :mod:`hrsm.control`
and :mod:`hrsm.sim` call these, so a change to the arithmetic is made once.
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = [
    "PARALLEL_TOLERANCE",
    "TINY",
    "cholesky_lower_of_block",
    "cholesky_solve_vector",
    "damped_inverse_scalar",
    "rotation_of_quaternion",
    "segment_closest_parameters",
    "shifted_point_column",
]

#: Relative tolerance on sin²(angle) below which two segments are treated as parallel.
PARALLEL_TOLERANCE = 1e-12
#: The smallest normal float64 (``np.finfo(float).tiny``): the floor of divisors.
TINY = 2.2250738585072014e-308


@njit(cache=True)
def segment_closest_parameters(
    d1: tuple[float, float, float],
    d2: tuple[float, float, float],
    r: tuple[float, float, float],
) -> tuple[float, float]:
    """Parameters (s, t) ∈ [0, 1]² of the closest points of segments A and B (eq. (8)).

    P_A = A0 + s d1, P_B = B0 + t d2 minimise ‖P_A − P_B‖². Parallel segments
    (sin² of their angle ≤ :data:`PARALLEL_TOLERANCE`) take s = 0 first; a zero-length
    segment is a point.

    Args:
        d1: A1 − A0 [m], a 3-tuple.
        d2: B1 − B0 [m], a 3-tuple.
        r: A0 − B0 [m], a 3-tuple.

    Returns:
        (s, t).
    """
    d1x, d1y, d1z = d1
    d2x, d2y, d2z = d2
    rx, ry, rz = r
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denominator = a * e - b * b
    s = 0.0
    if denominator > PARALLEL_TOLERANCE * a * e:
        s = min(max((b * f - c * e) / denominator, 0.0), 1.0)
    t = (b * s + f) / max(e, TINY)
    if t < 0.0:
        s = min(max(-c / max(a, TINY), 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / max(a, TINY), 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    return s, t


@njit(cache=True)
def shifted_point_column(
    jacobian: np.ndarray, column: int, point: tuple[float, float, float]
) -> tuple[float, float, float, float, float, float]:
    """Column ``column`` of a world Jacobian [v_o; ω] (6, nv) moved to ``point``: v_o + ω × c.

    Pinocchio's ``getJointJacobian(..., pin.WORLD)`` gives the velocity of the point at the
    world origin; the velocity of a point c of the body is v_o + ω × c.

    Args:
        jacobian: The body's world Jacobian, (6, nv).
        column: The column (a v index).
        point: c [m], a 3-tuple (world frame).

    Returns:
        (v_x, v_y, v_z, ω_x, ω_y, ω_z) of the column at c.
    """
    cx, cy, cz = point
    wx, wy, wz = jacobian[3, column], jacobian[4, column], jacobian[5, column]
    return (
        jacobian[0, column] + (wy * cz - wz * cy),
        jacobian[1, column] + (wz * cx - wx * cz),
        jacobian[2, column] + (wx * cy - wy * cx),
        wx,
        wy,
        wz,
    )


@njit(cache=True)
def rotation_of_quaternion(quaternion: tuple[float, float, float, float], out: np.ndarray) -> None:
    """R (3, 3) of [x, y, z, w] into ``out``, as Eigen's ``toRotationMatrix`` (no normalising).

    Args:
        quaternion: (x, y, z, w), a 4-tuple.
        out: Output, (3, 3).
    """
    x, y, z, w = quaternion
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    out[0, 0] = 1.0 - (tyy + tzz)
    out[0, 1] = txy - twz
    out[0, 2] = txz + twy
    out[1, 0] = txy + twz
    out[1, 1] = 1.0 - (txx + tzz)
    out[1, 2] = tyz - twx
    out[2, 0] = txz - twy
    out[2, 1] = tyz + twx
    out[2, 2] = 1.0 - (txx + tyy)


@njit(cache=True)
def damped_inverse_scalar(value: float, damping_threshold: float) -> float:
    """S⁺ of a 1×1 SPD S: 1/S, damped below ``damping_threshold`` · S (eq. (32)).

    The eigenvalue is max(S, 0); below ``TINY`` the inverse is 0. With ε = threshold · λ and
    λ < ε, S⁺ = λ / (λ² + ρ²) with ρ² = ε² (1 − (λ/ε)²) (damped least squares).

    Args:
        value: S.
        damping_threshold: Relative threshold of the damping.

    Returns:
        S⁺.
    """
    eigenvalue = max(0.5 * (value + value), 0.0)
    if eigenvalue <= TINY:
        return 0.0
    epsilon = damping_threshold * eigenvalue
    if eigenvalue < epsilon:
        rho2 = epsilon**2 * (1.0 - (eigenvalue / epsilon) ** 2)
        if rho2 != 0.0:
            return eigenvalue / (eigenvalue**2 + rho2)
    return 1.0 / eigenvalue


@njit(cache=True)
def cholesky_lower_of_block(M: np.ndarray, at: np.ndarray, L: np.ndarray) -> bool:
    """L with M[at][:, at] = L Lᵀ (lower triangle of ``L`` written); False: not SPD.

    Args:
        M: The full matrix, (N, N), symmetric.
        at: The block's rows and columns in M, (n,) int.
        L: Output, (n, n) at least; only its lower triangle is written.

    Returns:
        True, or False when a pivot is not a finite positive number (L then partial).
    """
    n = at.shape[0]
    for i in range(n):
        for j in range(i + 1):
            total = M[at[i], at[j]]
            for k in range(j):
                total -= L[i, k] * L[j, k]
            if i == j:
                if not total > 0.0 or not math.isfinite(total):
                    return False
                L[i, i] = math.sqrt(total)
            else:
                L[i, j] = total / L[j, j]
    return True


@njit(cache=True)
def cholesky_solve_vector(L: np.ndarray, b: np.ndarray, scratch: np.ndarray, out: np.ndarray):
    """Solve (L Lᵀ) x = b by two triangular solves (n = ``b.shape[0]``).

    Args:
        L: Lower Cholesky factor, (n, n) at least.
        b: Right-hand side, (n,).
        scratch: Work, (n,) at least (holds y of L y = b).
        out: Output x, (n,).
    """
    n = b.shape[0]
    for i in range(n):  # L y = b
        total = b[i]
        for k in range(i):
            total -= L[i, k] * scratch[k]
        scratch[i] = total / L[i, i]
    for i in range(n - 1, -1, -1):  # Lᵀ x = y
        total = scratch[i]
        for k in range(i + 1, n):
            total -= L[k, i] * out[k]
        out[i] = total / L[i, i]
