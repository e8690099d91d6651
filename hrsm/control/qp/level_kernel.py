"""One level's QP arrays (H, g, A, b, C, l, u) in one compiled call, and its unit rows (numba).

A level is min ½ zᵀHz + gᵀz s.t. Az = b, l ≤ Cz ≤ u (:mod:`hrsm.control.qp.problem`);
:func:`level_fill_kernel` writes it from its row blocks (:class:`~hrsm.control.qp.problem
.LevelRows`, each one stacked
array, the hard rows and the locks already unit rows) into the level's arrays (its
:class:`~hrsm.control.qp.problem.LevelProblem`, the Work of this law):

* the objective ½ ‖A_k x − b_k‖² + ½ ε ‖x‖² + ½ ρ ‖w‖² (H = A_kᵀA_k + diag ε, g = −A_kᵀb_k;
  the products given in H and g on entry);
* the equalities: the hard rows E x = e, then the locks L x = L x*_{k−1};
* the inequalities: the hard rows l ≤ C x ≤ u, then the locked soft rows G x ≤ h + w*, then
  this level's soft rows G_k x − w ≤ h_k (made unit rows here, their slack's −1 included);
* at a level below the first (``through``), the hard rows taken through x*_{k−1} (e = E x*,
  l = min(l, C x*), u = max(u, C x*)) and the locked soft bounds raised to G x* where above.

The products A_kᵀA_k, b_kᵀA_k and those with x*_{k−1} (E x*, C x*, L x*, G x*) are numpy's
(BLAS), made by the caller (:meth:`~hrsm.control.qp.problem.LevelBuffer.fill`): the locks and
the active limits of a lower level are consistent only to round-off, and a dual active-set
solver (DAQP) reads another round-off of A_kᵀA_k as an infeasible level.

Bounds are clipped to ±1e20 (ProxSuite's "no bound"), unused rows padded (zero equalities,
inequalities −1e20 ≤ 0 ≤ 1e20). Comparisons keep a NaN where numpy's minimum/maximum keep it,
so the returned finiteness check still finds a non-finite input. The numpy form is
``tests/reference/qp_level.py``.
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = [
    "INFINITY",
    "level_fill_kernel",
    "level_residual_kernel",
    "unit_rows_kernel",
]

#: ProxSuite's "no bound": padded rows get l = −INFINITY, u = INFINITY.
INFINITY = 1e20


@njit(cache=True)
def _upper_bound(value: float) -> float:
    """min(value, 1e20) (a NaN kept)."""
    return INFINITY if value > INFINITY else value


@njit(cache=True)
def _lower_bound(value: float) -> float:
    """max(value, −1e20) (a NaN kept)."""
    return -INFINITY if value < -INFINITY else value


@njit(cache=True)
def _copy_row(out: np.ndarray, row: int, M: np.ndarray, i: int, n_x: int) -> None:
    """out[row] = [M[i], 0]: a row of x entries, zero on the slacks."""
    for j in range(n_x):
        out[row, j] = M[i, j]
    for j in range(n_x, out.shape[1]):
        out[row, j] = 0.0


@njit(cache=True)
def level_fill_kernel(
    problem: object, rows: object, epsilon: np.ndarray, soft_weight: float, through: bool
) -> bool:
    """Fill one level's arrays in place (module docstring); is every entry finite?

    Args:
        problem: The level's :class:`~hrsm.control.qp.problem.LevelProblem` (or its struct):
            H (nz, nz), nz = n_x + the slacks, its x block holding A_kᵀA_k on entry; g (nz,),
            its x part holding b_kᵀA_k on entry (negated here); A, b, C, l, u written.
        rows: The row blocks, a :class:`~hrsm.control.qp.problem.LevelRows`.
        epsilon: ε per entry of x, (n_x,).
        soft_weight: ρ, the slacks' weight.
        through: Take the hard rows through x*_{k−1} (``rows.c_x``).

    Returns:
        Whether H, g, A, b, C, l, u are finite after the fill.
    """
    H, g, A, b, C = problem.H, problem.g, problem.A, problem.b, problem.C
    lower, upper = problem.l, problem.u
    n_x = epsilon.shape[0]
    nz = H.shape[0]
    for p in range(n_x):
        g[p] = -g[p]
        H[p, p] += epsilon[p]
    for p in range(n_x, nz):  # the slack blocks: ρ on the diagonal, zero elsewhere
        g[p] = 0.0
        for q in range(nz):
            H[p, q] = 0.0
            H[q, p] = 0.0
        H[p, p] = soft_weight
    row = 0  # equalities: hard rows, then the locks, then padding
    for i in range(rows.E.shape[0]):
        _copy_row(A, row, rows.E, i, n_x)
        b[row] = rows.e[i]
        row += 1
    for i in range(rows.L.shape[0]):
        _copy_row(A, row, rows.L, i, n_x)
        b[row] = rows.l_x[i]
        row += 1
    for r in range(row, A.shape[0]):
        A[r, :] = 0.0
        b[r] = 0.0
    row = 0  # inequalities: hard rows, locked soft rows, this level's soft rows, padding
    for i in range(rows.C.shape[0]):
        _copy_row(C, row, rows.C, i, n_x)
        low, up = rows.lower[i], rows.upper[i]
        if through:
            cx = rows.c_x[i]
            low = cx if cx < low else low  # min, a NaN bound kept
            up = cx if cx > up else up
        lower[row] = _lower_bound(low)
        upper[row] = _upper_bound(up)
        row += 1
    for i in range(rows.G_s.shape[0]):
        _copy_row(C, row, rows.G_s, i, n_x)
        gx, up = rows.g_x[i], rows.h_s[i]
        lower[row] = -INFINITY
        upper[row] = _upper_bound(gx if gx > up else up)
        row += 1
    G_k, h_k = rows.G_k, rows.h_k
    for i in range(G_k.shape[0]):
        total = 1.0  # the slack's −1
        for j in range(n_x):
            total += G_k[i, j] * G_k[i, j]
        scale = math.sqrt(total)
        for j in range(n_x):
            C[row, j] = G_k[i, j] / scale
        for j in range(n_x, nz):
            C[row, j] = 0.0
        C[row, n_x + i] = -1.0 / scale
        lower[row] = -INFINITY
        up = _upper_bound(h_k[i])
        upper[row] = up / scale if abs(up) < INFINITY else up
        row += 1
    for r in range(row, C.shape[0]):
        C[r, :] = 0.0
        lower[r] = -INFINITY
        upper[r] = INFINITY
    return (
        _finite(H.ravel())
        and _finite(g)
        and _finite(A.ravel())
        and _finite(b)
        and _finite(C.ravel())
        and _finite(lower)
        and _finite(upper)
    )


@njit(cache=True)
def _finite(v: np.ndarray) -> bool:
    """Every entry of v finite."""
    finite = True
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            finite = False
            break
    return finite


@njit(cache=True)
def unit_rows_kernel(M: np.ndarray, out: np.ndarray, scale: np.ndarray) -> None:
    """Out = M with each row divided by its norm (a zero row is kept: scale 1).

    Every constraint row of a level is divided by its norm, so ``eps_abs`` bounds violations
    in the units of x.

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
    """sqrt(‖A x − b‖² + ‖max(G x − h, 0)‖²): a level's residual after the cascade.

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
