"""The QP controller's row copies into its preallocated level blocks, checked in the same pass.

Each tick :class:`~hrsm.control.qp.controller.QPController` copies every member's rows into
its level's block (task rows scaled by √weight, soft rows, hard equalities and intervals) and
checks the copy is valid, one compiled call per member (:func:`copy_rows_kernel`,
:func:`copy_interval_kernel`). Only a failed check goes back to the array forms to name the
bad rows.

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

__all__ = ["NO_SCALE", "copy_interval_kernel", "copy_rows_kernel"]

#: The scale of a plain copy (no √weight).
NO_SCALE = np.ones(0)


@njit(cache=True)
def copy_rows_kernel(
    M: np.ndarray,
    v: np.ndarray,
    scale: np.ndarray,
    out_M: np.ndarray,
    out_v: np.ndarray,
    upper_bound: bool,
) -> bool:
    """out_M = diag(scale) M, out_v = scale ∘ v; M finite and v finite (or +inf if upper)?

    Task rows (A, b) take their √weight as ``scale``; equalities (E, e) and soft rows (G, h,
    ``upper_bound``: h may be +inf) are copied (``scale`` :data:`NO_SCALE`).

    Args:
        M: Rows, (m, n_x).
        v: Right-hand side, (m,).
        scale: √weight per row, (m,), or shape (0,) for a plain copy.
        out_M: Output, (m, n_x) (a view of the level's block).
        out_v: Output, (m,).
        upper_bound: v is an upper bound (+inf allowed).

    Returns:
        Whether the written rows are valid.
    """
    valid = True
    scaled = scale.shape[0] > 0
    for i in range(M.shape[0]):
        s = scale[i] if scaled else 1.0
        for j in range(M.shape[1]):
            value = s * M[i, j] if scaled else M[i, j]
            out_M[i, j] = value
            if not math.isfinite(value):
                valid = False
        value = s * v[i] if scaled else v[i]
        out_v[i] = value
        if not (value > -math.inf if upper_bound else math.isfinite(value)):  # NaN fails
            valid = False
    return valid


@njit(cache=True)
def copy_interval_kernel(rows: object, out: object) -> bool:
    """Copy two-sided rows l ≤ C x ≤ u; C finite, l < +inf and u > −inf (no NaN)?

    Args:
        rows: The :class:`~hrsm.control.qp.constraints.Interval` (C (m, n_x), lower, upper).
        out: The output Interval (views of the block).
    """
    valid = copy_rows_kernel(rows.C, rows.upper, NO_SCALE, out.C, out.upper, True)
    for i in range(rows.lower.shape[0]):
        out.lower[i] = rows.lower[i]
        if not rows.lower[i] < math.inf:  # NaN fails the comparison
            valid = False
    return valid
