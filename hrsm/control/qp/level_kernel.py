"""One strict level's QP arrays (H, g, A, b, C, l, u) in one compiled call (numba).

:meth:`~hrsm.control.qp.cascade.LevelBuffer.fill` assembles a level from lists of row blocks
in about twenty numpy calls; on the cascade's normal path every level has the same fixed set
of blocks, each already a unit-row block (the hard rows are made unit rows once per tick, the
locks when their level is solved), and :func:`level_fill_kernel` writes them in one call:

* the objective ½ ‖A_k x − b_k‖² + ½ ε ‖x‖² + ½ ρ ‖w‖² (H = A_kᵀA_k + diag ε, g = −A_kᵀb_k;
  the products given);
* the equalities: the hard rows E x = e, then the locks L x = L x*_{k−1};
* the inequalities: the hard rows l ≤ C x ≤ u, then the locked soft rows G x ≤ h + w*, then
  this level's soft rows G_k x − w ≤ h_k (made unit rows here, their slack's −1 included);
* at a level below the first (``through``), the hard rows taken through x*_{k−1} (e = E x*,
  l = min(l, C x*), u = max(u, C x*)) and the locked soft bounds raised to G x* where above.

The products A_kᵀA_k, b_kᵀA_k and those with x*_{k−1} (E x*, C x*, L x*, G x*) are numpy's
(BLAS), made by the caller, so the level is the array form's to the last bit: the locks and
the active limits of a lower level are consistent only to round-off, and a dual active-set
solver (DAQP) read a loop's different round-off of A_kᵀA_k as an infeasible level 2
(tests/test_qp_solvers.py, seed 2).

Bounds are clipped to ±1e20 (ProxSuite's "no bound") and unused rows padded as in
:meth:`~hrsm.control.qp.cascade.LevelBuffer.fill`, which ``tests/test_qp_kernels.py`` holds
this kernel to at 1e-12. Comparisons keep a NaN where numpy's minimum/maximum keep it, so the
buffer's one finiteness check after the call still finds a non-finite input.
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = ["level_fill_kernel"]

#: ProxSuite's "no bound" (the cascade's INFINITY).
_INFINITY = 1e20


@njit(cache=True)
def _clip(value: float) -> float:
    """Value clipped to ±1e20 (a NaN kept)."""
    if value > _INFINITY:
        return _INFINITY
    if value < -_INFINITY:
        return -_INFINITY
    return value


@njit(cache=True)
def level_fill_kernel(
    H: np.ndarray,
    g: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    C: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    E: np.ndarray,
    e: np.ndarray,
    C_h: np.ndarray,
    l_h: np.ndarray,
    u_h: np.ndarray,
    c_x: np.ndarray,
    L: np.ndarray,
    l_x: np.ndarray,
    G_s: np.ndarray,
    h_s: np.ndarray,
    g_x: np.ndarray,
    G_k: np.ndarray,
    h_k: np.ndarray,
    through: bool,
    epsilon: np.ndarray,
    soft_weight: float,
) -> bool:
    """Fill one level's buffers in place (module docstring); is every entry finite?

    Args:
        H: The level's Hessian, (nz, nz), nz = n_x + the slacks, its x block holding A_kᵀA_k
            on entry (ε is added here); the other entries written.
        g: The level's gradient, (nz,), its x part holding b_kᵀA_k on entry (negated here).
        A: Equality rows, (n_eq, nz).
        b: Equality values, (n_eq,).
        C: Inequality rows, (n_in, nz).
        lower: Lower bounds, (n_in,).
        upper: Upper bounds, (n_in,).
        E: The hard equalities (unit rows), (m_e, n_x).
        e: Their values, (m_e,) (E x*_{k−1} when ``through``).
        C_h: The hard inequalities (unit rows), (m_c, n_x).
        l_h: Their lower bounds, (m_c,).
        u_h: Their upper bounds, (m_c,).
        c_x: C_h x*_{k−1}, (m_c,) (read when ``through``).
        L: The locks of the levels above (unit rows), (m_l, n_x).
        l_x: Their values L x*_{k−1}, (m_l,).
        G_s: The locked soft rows of the levels above (unit rows), (m_s, n_x).
        h_s: Their bounds h + w* (unit rows' units), (m_s,).
        g_x: G_s x*_{k−1}, (m_s,).
        G_k: This level's soft rows, (m_soft, n_x).
        h_k: Their bounds, (m_soft,) (+inf: an inactive row).
        through: Take the hard inequalities through x*_{k−1} (``c_x``).
        epsilon: ε per entry of x, (n_x,).
        soft_weight: ρ, the slacks' weight.

    Returns:
        Whether H, g, A, b, C, l, u are finite after the fill (the level's one check, done
        here instead of a pass of ``np.isfinite`` over the buffer; a NaN is kept, see above).
    """
    n_x = epsilon.shape[0]
    # objective: H's x block holds A_kᵀA_k and g's x part b_kᵀA_k (the caller's BLAS products)
    for p in range(n_x):
        g[p] = -g[p]
        H[p, p] += epsilon[p]
    nz = H.shape[0]
    for p in range(n_x, nz):  # the slack blocks: ρ on the diagonal, zero elsewhere
        g[p] = 0.0
        for q in range(nz):
            H[p, q] = 0.0
            H[q, p] = 0.0
        H[p, p] = soft_weight
    # equalities: hard rows, then the locks
    row = 0
    for i in range(E.shape[0]):
        for j in range(n_x):
            A[row, j] = E[i, j]
        for j in range(n_x, nz):
            A[row, j] = 0.0
        b[row] = e[i]
        row += 1
    for i in range(L.shape[0]):
        for j in range(n_x):
            A[row, j] = L[i, j]
        for j in range(n_x, nz):
            A[row, j] = 0.0
        b[row] = l_x[i]
        row += 1
    for r in range(row, A.shape[0]):
        for j in range(A.shape[1]):
            A[r, j] = 0.0
        b[r] = 0.0
    # inequalities: hard rows, locked soft rows, this level's soft rows, padding
    row = 0
    for i in range(C_h.shape[0]):
        for j in range(n_x):
            C[row, j] = C_h[i, j]
        for j in range(n_x, nz):
            C[row, j] = 0.0
        low, up = l_h[i], u_h[i]
        if through:
            cx = c_x[i]
            low = cx if cx < low else low  # min, a NaN bound kept
            up = cx if cx > up else up
        lower[row] = _clip(low)
        upper[row] = _clip(up)
        row += 1
    for i in range(G_s.shape[0]):
        for j in range(n_x):
            C[row, j] = G_s[i, j]
        for j in range(n_x, nz):
            C[row, j] = 0.0
        gx = g_x[i]
        up = h_s[i]
        up = gx if gx > up else up
        lower[row] = -_INFINITY
        upper[row] = _clip(up)
        row += 1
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
        lower[row] = -_INFINITY
        up = _clip(h_k[i])
        upper[row] = up / scale if abs(up) < _INFINITY else up
        row += 1
    for r in range(row, C.shape[0]):
        for j in range(nz):
            C[r, j] = 0.0
        lower[r] = -_INFINITY
        upper[r] = _INFINITY
    return (
        _finite_matrix(H)
        and _finite_vector(g)
        and _finite_matrix(A)
        and _finite_vector(b)
        and _finite_matrix(C)
        and _finite_vector(lower)
        and _finite_vector(upper)
    )


@njit(cache=True)
def _finite_matrix(M: np.ndarray) -> bool:
    """Every entry of M (m, n) finite."""
    for i in range(M.shape[0]):
        for j in range(M.shape[1]):
            if not math.isfinite(M[i, j]):
                return False
    return True


@njit(cache=True)
def _finite_vector(v: np.ndarray) -> bool:
    """Every entry of v (m,) finite."""
    finite = True
    for i in range(v.shape[0]):
        if not math.isfinite(v[i]):
            finite = False
            break
    return finite
