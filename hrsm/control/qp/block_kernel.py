"""The QP controller's row copies into its preallocated level blocks, checked in the same pass.

Each tick :class:`~hrsm.control.qp.controller.QPController` copies every member's rows into
its level's block (task rows scaled by √weight, soft rows, hard equalities and intervals) and
checks the copy is valid. In numpy that is a multiply or a slice assignment per array and an
``isfinite(...).all()`` pass (several ufuncs for the one-sided bounds) per block; here one
compiled call per member writes the rows and answers whether they are valid. Only a failed
check goes back to the array forms to name the bad rows.

Their numpy forms are ``tests/reference/qp_block.py`` (held equal at 1e-12, seeded, with
non-finite entries).

What "valid" means (the cascade's conventions, :mod:`hrsm.control.qp.problem`):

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
    "copy_pair_kernel",
    "copy_upper_kernel",
    "scaled_rows_kernel",
]

_NO_SCALE = np.ones(0)


@njit(cache=True)
def _copy_rows(M: np.ndarray, scale: np.ndarray, out_M: np.ndarray) -> bool:
    """out_M = diag(scale) M (scale of shape (0,): a plain copy); every entry finite?"""
    finite = True
    scaled = scale.shape[0] > 0
    for i in range(M.shape[0]):
        s = scale[i] if scaled else 1.0
        for j in range(M.shape[1]):
            value = s * M[i, j] if scaled else M[i, j]
            out_M[i, j] = value
            if not math.isfinite(value):
                finite = False
    return finite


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
    finite = _copy_rows(A, scale, out_A)
    for i in range(b.shape[0]):
        out_b[i] = scale[i] * b[i]
        if not math.isfinite(out_b[i]):
            finite = False
    return finite


@njit(cache=True)
def copy_pair_kernel(M: np.ndarray, v: np.ndarray, out_M: np.ndarray, out_v: np.ndarray) -> bool:
    """out_M = M, out_v = v (an equality M x = v); every entry finite?

    Args:
        M: Rows, (m, n_x).
        v: Right-hand side, (m,).
        out_M: Output, (m, n_x) (a view of the block).
        out_v: Output, (m,).
    """
    finite = _copy_rows(M, _NO_SCALE, out_M)
    for i in range(v.shape[0]):
        out_v[i] = v[i]
        if not math.isfinite(v[i]):
            finite = False
    return finite


@njit(cache=True)
def copy_upper_kernel(G: np.ndarray, h: np.ndarray, out_G: np.ndarray, out_h: np.ndarray) -> bool:
    """out_G = G, out_h = h (soft rows G x ≤ h); G finite and h finite or +inf?

    Args:
        G: Rows, (m, n_x).
        h: Upper bounds, (m,) (+inf allowed).
        out_G: Output, (m, n_x) (a view of the block).
        out_h: Output, (m,).
    """
    valid = _copy_rows(G, _NO_SCALE, out_G)
    for i in range(h.shape[0]):
        out_h[i] = h[i]
        if not h[i] > -math.inf:  # NaN fails the comparison
            valid = False
    return valid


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
    valid = _copy_rows(C, _NO_SCALE, out_C)
    for i in range(lower.shape[0]):
        out_lower[i] = lower[i]
        out_upper[i] = upper[i]
        if not (lower[i] < math.inf) or not (upper[i] > -math.inf):  # NaN fails both
            valid = False
    return valid
