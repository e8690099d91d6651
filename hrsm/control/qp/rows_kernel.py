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

__all__ = ["unit_rows_kernel"]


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
