"""Numpy forms of :mod:`hrsm.control.qp.block_kernel` (same signatures): row copies and checks."""

from __future__ import annotations

import numpy as np

from hrsm.control.qp.constraints import Interval


def copy_rows_reference(
    M: np.ndarray,
    v: np.ndarray,
    scale: np.ndarray,
    out_M: np.ndarray,
    out_v: np.ndarray,
    upper_bound: bool,
) -> bool:
    """:func:`~hrsm.control.qp.block_kernel.copy_rows_kernel` in numpy."""
    if scale.size:
        out_M[:], out_v[:] = scale[:, None] * M, scale * v
    else:
        out_M[:], out_v[:] = M, v
    bad_v = np.isnan(out_v) | (out_v == -np.inf) if upper_bound else ~np.isfinite(out_v)
    return bool(np.isfinite(out_M).all() and not bad_v.any())


def copy_interval_reference(rows: Interval, out: Interval) -> bool:
    """:func:`~hrsm.control.qp.block_kernel.copy_interval_kernel` in numpy."""
    out.C[:], out.lower[:], out.upper[:] = rows
    return bool(np.isfinite(rows.C).all() and (rows.lower < np.inf).all()) and bool(
        (rows.upper > -np.inf).all()
    )
