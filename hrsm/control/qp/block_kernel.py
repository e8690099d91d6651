"""The QP controller's row copies into its preallocated level blocks, checked in the same pass.

Each tick :class:`~hrsm.control.qp.controller.QPController` copies every member's rows into
its level's block (task rows scaled by √weight, soft rows, hard equalities and intervals) and
checks the copy is valid. In numpy that is a multiply or a slice assignment per array and an
``isfinite(...).all()`` pass (several ufuncs for the one-sided bounds) per block; here one
compiled call per member writes the rows and answers whether they are valid. Only a failed
check goes back to the array forms to name the bad rows.

Each kernel has its plain numpy form beside it (``*_reference``); ``tests/test_qp_kernels.py``
holds the two equal (1e-12, seeded, with non-finite entries).

What "valid" means (the cascade's conventions, :mod:`hrsm.control.qp.cascade`):

- task rows (A, b) and equalities (E, e): every entry finite;
- soft rows G x ≤ h: G finite, h finite or +inf;
- intervals l ≤ C x ≤ u: C finite, l finite or −inf, u finite or +inf.
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = [
    "copy_interval_kernel",
    "copy_interval_reference",
    "copy_pair_kernel",
    "copy_pair_reference",
    "copy_upper_kernel",
    "copy_upper_reference",
    "scaled_rows_kernel",
    "scaled_rows_reference",
]


@njit(cache=True)
def scaled_rows_kernel(
    A: np.ndarray, b: np.ndarray, scale: np.ndarray, out_A: np.ndarray, out_b: np.ndarray
) -> bool:
    """out_A = diag(scale) A, out_b = scale ∘ b (a task's rows in its level); all finite?

    Args:
        A: Task Jacobian rows, (m, n_x) [task units per rad/s²].
        b: Desired task accelerations, (m,).
        scale: √weight per row, (m,).
        out_A: Output, (m, n_x) (a view of the level's block).
        out_b: Output, (m,).

    Returns:
        Whether every written entry is finite.
    """
    finite = True
    for i in range(A.shape[0]):
        s = scale[i]
        for j in range(A.shape[1]):
            value = s * A[i, j]
            out_A[i, j] = value
            if not math.isfinite(value):
                finite = False
        value = s * b[i]
        out_b[i] = value
        if not math.isfinite(value):
            finite = False
    return finite


def scaled_rows_reference(
    A: np.ndarray, b: np.ndarray, scale: np.ndarray
) -> tuple[np.ndarray, np.ndarray, bool]:
    """:func:`scaled_rows_kernel` in numpy: (scaled A, scaled b, all finite)."""
    out_A = scale[:, None] * A
    out_b = scale * b
    return out_A, out_b, bool(np.isfinite(out_A).all() and np.isfinite(out_b).all())


@njit(cache=True)
def copy_pair_kernel(M: np.ndarray, v: np.ndarray, out_M: np.ndarray, out_v: np.ndarray) -> bool:
    """out_M = M, out_v = v (an equality M x = v); every entry finite?

    Args:
        M: Rows, (m, n_x).
        v: Right-hand side, (m,).
        out_M: Output, (m, n_x) (a view of the block).
        out_v: Output, (m,).
    """
    finite = True
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            value = M[i, j]
            out_M[i, j] = value
            if not math.isfinite(value):
                finite = False
        value = v[i]
        out_v[i] = value
        if not math.isfinite(value):
            finite = False
    return finite


def copy_pair_reference(M: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """:func:`copy_pair_kernel` in numpy."""
    return M.copy(), v.copy(), bool(np.isfinite(M).all() and np.isfinite(v).all())


@njit(cache=True)
def copy_upper_kernel(G: np.ndarray, h: np.ndarray, out_G: np.ndarray, out_h: np.ndarray) -> bool:
    """out_G = G, out_h = h (soft rows G x ≤ h); G finite and h finite or +inf?

    Args:
        G: Rows, (m, n_x).
        h: Upper bounds, (m,) (+inf allowed).
        out_G: Output, (m, n_x) (a view of the block).
        out_h: Output, (m,).
    """
    valid = True
    for i in range(G.shape[0]):
        for j in range(G.shape[1]):
            value = G[i, j]
            out_G[i, j] = value
            if not math.isfinite(value):
                valid = False
        value = h[i]
        out_h[i] = value
        if math.isnan(value) or value == -math.inf:
            valid = False
    return valid


def copy_upper_reference(G: np.ndarray, h: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """:func:`copy_upper_kernel` in numpy."""
    valid = np.isfinite(G).all() and not (np.isnan(h) | (h == -np.inf)).any()
    return G.copy(), h.copy(), bool(valid)


@njit(cache=True)
def copy_interval_kernel(
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    out_C: np.ndarray,
    out_lower: np.ndarray,
    out_upper: np.ndarray,
) -> bool:
    """Copy two-sided rows l ≤ C x ≤ u; C finite, l < +inf and u > −inf (no NaN)?

    Args:
        C: Rows, (m, n_x).
        lower: l, (m,) (−inf allowed).
        upper: u, (m,) (+inf allowed).
        out_C: Output, (m, n_x) (a view of the block).
        out_lower: Output, (m,).
        out_upper: Output, (m,).
    """
    valid = True
    for i in range(C.shape[0]):
        for j in range(C.shape[1]):
            value = C[i, j]
            out_C[i, j] = value
            if not math.isfinite(value):
                valid = False
        low = lower[i]
        up = upper[i]
        out_lower[i] = low
        out_upper[i] = up
        if not (low < math.inf) or not (up > -math.inf):  # NaN fails both comparisons
            valid = False
    return valid


def copy_interval_reference(
    C: np.ndarray, lower: np.ndarray, upper: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
    """:func:`copy_interval_kernel` in numpy (the controller's former check)."""
    valid = np.isfinite(C).all() and (lower < np.inf).all() and (upper > -np.inf).all()
    return C.copy(), lower.copy(), upper.copy(), bool(valid)
