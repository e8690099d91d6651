"""M⁻¹ B for one mass matrix, factorised once per tick: the factor every projection shares.

M = L Lᵀ (LAPACK's Cholesky) and L⁻¹ (compiled forward substitution), then
M⁻¹ B = L⁻ᵀ (L⁻¹ B). :attr:`hrsm.control.state.ControlState.mass` holds one per tick; the
projections of :mod:`hrsm.control.projection` and the compiled terms read its L⁻¹.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hrsm.errors import InvalidParameterError
from hrsm.jit import njit
from hrsm.validation import all_finite

__all__ = ["MassSolver", "lower_inverse_kernel"]


@njit(cache=True)
def lower_inverse_kernel(L: np.ndarray, out: np.ndarray) -> None:
    """L⁻¹ of a lower-triangular L with a positive diagonal, into ``out`` (n, n).

    By forward substitution of each column of I. The factor itself comes from LAPACK
    (``numpy.linalg.cholesky``): a Cholesky in explicit loops differs from it by ~1e-13 on
    the arm's M (condition ~3e5), enough to move M⁻¹B by 1e-9 relative.

    Args:
        L: Lower-triangular matrix, (n, n) (its strict upper triangle is not read).
        out: Output, L⁻¹ (lower triangular), (n, n).
    """
    n = L.shape[0]
    for j in range(n):  # column j of L⁻¹ solves L x = e_j
        for i in range(j):
            out[i, j] = 0.0
        out[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            total = 0.0
            for k in range(j, i):
                total -= L[i, k] * out[k, j]
            out[i, j] = total / L[i, i]


class MassSolver:
    """M⁻¹ B for one mass matrix, factorised once (Cholesky; LU if not numerically SPD).

    The factorisation M = L Lᵀ and L⁻¹ are computed at the first :meth:`solve`; every solve is
    then M⁻¹ B = L⁻ᵀ (L⁻¹ B).

    Args:
        M: Mass matrix, SPD, shape (n, n) [kg m²] (validated: square and finite).
    """

    def __init__(self, M: npt.ArrayLike) -> None:
        M = np.asarray(M, dtype=float)
        if M.ndim != 2 or M.shape[0] != M.shape[1] or M.shape[0] == 0:
            raise InvalidParameterError("M", M.shape, "a square (n, n) mass matrix")
        if not all_finite(M):
            raise InvalidParameterError("M", "non-finite entries", "a finite SPD matrix")
        self.matrix = M
        self._lower_inverse: np.ndarray | None = None  # L⁻¹
        self._spd = True

    @property
    def size(self) -> int:
        """n, the size of M."""
        return int(self.matrix.shape[0])

    @property
    def lower_inverse(self) -> np.ndarray | None:
        """L⁻¹ of M = L Lᵀ (at the first call), or None if M is not numerically SPD."""
        if self._lower_inverse is None and self._spd:
            try:
                L = np.linalg.cholesky(self.matrix)
            except np.linalg.LinAlgError:
                self._spd = False
            else:
                self._lower_inverse = np.empty_like(L)
                lower_inverse_kernel(L, self._lower_inverse)
        return self._lower_inverse

    def solve(self, B: npt.ArrayLike) -> np.ndarray:
        """M⁻¹ B, B of shape (n,) or (n, m)."""
        L_inv = self.lower_inverse
        if L_inv is None:
            return np.linalg.solve(self.matrix, B)
        return L_inv.T @ (L_inv @ np.asarray(B, dtype=float))
