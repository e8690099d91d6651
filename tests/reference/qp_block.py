"""Numpy forms of :mod:`hrsm.control.qp.block_kernel` (same signatures): row copies and checks."""

from __future__ import annotations

import numpy as np


def scaled_rows_reference(
    A: np.ndarray, b: np.ndarray, scale: np.ndarray, out_A: np.ndarray, out_b: np.ndarray
) -> bool:
    """:func:`~hrsm.control.qp.block_kernel.scaled_rows_kernel` in numpy."""
    out_A[:] = scale[:, None] * A
    out_b[:] = scale * b
    return bool(np.isfinite(out_A).all() and np.isfinite(out_b).all())


def copy_pair_reference(M: np.ndarray, v: np.ndarray, out_M: np.ndarray, out_v: np.ndarray) -> bool:
    """:func:`~hrsm.control.qp.block_kernel.copy_pair_kernel` in numpy."""
    out_M[:], out_v[:] = M, v
    return bool(np.isfinite(M).all() and np.isfinite(v).all())


def copy_upper_reference(
    G: np.ndarray, h: np.ndarray, out_G: np.ndarray, out_h: np.ndarray
) -> bool:
    """:func:`~hrsm.control.qp.block_kernel.copy_upper_kernel` in numpy."""
    out_G[:], out_h[:] = G, h
    return bool(np.isfinite(G).all() and not (np.isnan(h) | (h == -np.inf)).any())


def copy_interval_reference(
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    out_C: np.ndarray,
    out_lower: np.ndarray,
    out_upper: np.ndarray,
) -> bool:
    """:func:`~hrsm.control.qp.block_kernel.copy_interval_kernel` in numpy."""
    out_C[:], out_lower[:], out_upper[:] = C, lower, upper
    return bool(np.isfinite(C).all() and (lower < np.inf).all() and (upper > -np.inf).all())
