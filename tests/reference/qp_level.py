"""Numpy forms of :mod:`hrsm.control.qp.level_kernel` (same signatures), the kernels' reference."""

from __future__ import annotations

import numpy as np

from hrsm.control.qp.level_kernel import INFINITY
from hrsm.control.qp.problem import LevelProblem, LevelRows


def level_fill_reference(
    problem: LevelProblem, rows: LevelRows, epsilon: np.ndarray, soft_weight: float, through: bool
) -> bool:
    """:func:`~hrsm.control.qp.level_kernel.level_fill_kernel` in numpy blocks."""
    H, g, A, b, C, lower, upper = problem[:7]
    n_x = epsilon.shape[0]
    np.negative(g[:n_x], out=g[:n_x])
    H[np.arange(n_x), np.arange(n_x)] += epsilon
    H[n_x:, :] = 0.0
    H[:, n_x:] = 0.0
    H[np.arange(n_x, H.shape[0]), np.arange(n_x, H.shape[0])] = soft_weight
    g[n_x:] = 0.0
    A.fill(0.0)
    b.fill(0.0)
    m_e, m_l = rows.E.shape[0], rows.L.shape[0]
    A[:m_e, :n_x], b[:m_e] = rows.E, rows.e
    A[m_e : m_e + m_l, :n_x], b[m_e : m_e + m_l] = rows.L, rows.l_x
    C.fill(0.0)
    lower.fill(-INFINITY)
    upper.fill(INFINITY)
    m_c, m_s, m_k = rows.C.shape[0], rows.G_s.shape[0], rows.G_k.shape[0]
    low, up = rows.lower, rows.upper
    if through:
        low, up = np.minimum(low, rows.c_x), np.maximum(up, rows.c_x)
    C[:m_c, :n_x] = rows.C
    lower[:m_c] = np.maximum(low, -INFINITY)
    upper[:m_c] = np.minimum(up, INFINITY)
    C[m_c : m_c + m_s, :n_x] = rows.G_s
    upper[m_c : m_c + m_s] = np.minimum(np.maximum(rows.h_s, rows.g_x), INFINITY)
    start = m_c + m_s
    soft = C[start : start + m_k]
    soft[:, :n_x] = rows.G_k
    soft[np.arange(m_k), n_x + np.arange(m_k)] = -1.0
    scale = np.sqrt(np.einsum("ij,ij->i", soft, soft))
    soft /= scale[:, None]
    bound = np.minimum(rows.h_k, INFINITY)
    upper[start : start + m_k] = np.where(np.abs(bound) < INFINITY, bound / scale, bound)
    return bool(all(np.isfinite(array).all() for array in problem[:7]))


def level_residual_reference(
    A: np.ndarray, b: np.ndarray, G: np.ndarray, h: np.ndarray, x: np.ndarray
) -> float:
    """:func:`~hrsm.control.qp.level_kernel.level_residual_kernel` in numpy."""
    r = A @ x - b
    violation = np.maximum(G @ x - h, 0.0)
    return float(np.sqrt(r @ r + violation @ violation))


def unit_rows_reference(M: np.ndarray, out: np.ndarray, scale: np.ndarray) -> None:
    """:func:`~hrsm.control.qp.level_kernel.unit_rows_kernel` in numpy."""
    norms = np.sqrt(np.einsum("ij,ij->i", M, M))
    scale[:] = np.where(norms > 0.0, norms, 1.0)
    out[:] = M / scale[:, None]
