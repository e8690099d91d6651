"""Unit rows for the QP levels in one compiled call (numba).

Every constraint row of a level is divided by its norm (:mod:`hrsm.control.qp.cascade`), so
``eps_abs`` bounds violations in the units of x. :func:`unit_rows_kernel` does for a block
what ``M / norms[:, None]`` with ``norms = sqrt(einsum("ij,ij->i", M, M))`` (zero rows kept)
does in four numpy calls; ``tests/test_qp_kernels.py`` holds it to that form at 1e-12.
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = ["level_residual_kernel", "level_residual_reference", "unit_rows_kernel"]


@njit(cache=True)
def unit_rows_kernel(M: np.ndarray, out: np.ndarray, scale: np.ndarray) -> None:
    """Out = M with each row divided by its norm (a zero row is kept: scale 1).

    Args:
        M: Rows, (m, n).
        out: Output, (m, n) (may be M itself).
        scale: Output, the divisor of each row, (m,).
    """
    for i in range(M.shape[0]):
        total = 0.0
        for j in range(M.shape[1]):
            total += M[i, j] * M[i, j]
        norm = math.sqrt(total)
        divisor = norm if norm > 0.0 else 1.0
        scale[i] = divisor
        for j in range(M.shape[1]):
            out[i, j] = M[i, j] / divisor


@njit(cache=True)
def level_residual_kernel(
    A: np.ndarray, b: np.ndarray, G: np.ndarray, h: np.ndarray, x: np.ndarray
) -> float:
    """‖A x − b‖ and the soft rows' violation in one: sqrt(‖A x − b‖² + ‖max(G x − h, 0)‖²).

    A level's residual after the cascade (``qp_residual``; its numpy form is
    :func:`level_residual_reference`).

    Args:
        A: The level's weighted task rows, (m, n_x).
        b: Their targets, (m,).
        G: The level's soft rows, (s, n_x) (zero rows: none).
        h: Their bounds, (s,).
        x: The solution x* [rad/s²], (n_x,).

    Returns:
        The residual [the rows' units]; NaN when an input is not finite.
    """
    total = 0.0
    for i in range(A.shape[0]):
        r = -b[i]
        for j in range(A.shape[1]):
            r += A[i, j] * x[j]
        total += r * r
    for i in range(G.shape[0]):
        r = -h[i]
        for j in range(G.shape[1]):
            r += G[i, j] * x[j]
        if r > 0.0 or r != r:  # a NaN is kept
            total += r * r
    return math.sqrt(total)


def level_residual_reference(
    A: np.ndarray, b: np.ndarray, G: np.ndarray, h: np.ndarray, x: np.ndarray
) -> float:
    """:func:`level_residual_kernel` in numpy (the cascade's former residual)."""
    r = A @ x - b
    violation = np.maximum(G @ x - h, 0.0)
    return float(np.sqrt(r @ r + violation @ violation))
