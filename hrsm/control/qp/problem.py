"""One priority level's QP: the problem type, its buffer and its one fill path.

Level k (0 = highest priority) solves, z = [x; w_k],

    min  ½ ‖A_k x − b_k‖² + ½ ε ‖x‖² + ½ ρ ‖w_k‖²
    s.t. hard equalities and inequalities (the limits, the same at every level),
         A_j x = A_j x*_{k−1}                 for every higher level j < k  (the locks),
         G_j x ≤ h_j + w*_j                   for every higher soft-inequality level j < k,
         G_k x − w_k ≤ h_k                    (this level's soft inequalities, slack w_k).

ε (``epsilon``, default 1e-4; 0 allowed, the exact lexicographic optimum) is damped least
squares: a task direction of singular value σ is scaled by σ² / (σ² + ε). ρ (``soft_weight``)
weighs the soft slacks. Every constraint row is divided by its norm, so ``eps_abs`` bounds
violations in units of x [rad/s²]. Each level's QP has fixed dimensions: unused rows are
padded (zero equalities, inequalities with bounds ±1e20).

:class:`LevelBuffer` holds a level's arrays, allocated once at their reserved sizes, and
:meth:`LevelBuffer.fill` writes them from a :class:`LevelRows` in one compiled call
(:func:`~hrsm.control.qp.level_kernel.level_fill_kernel`) with one finiteness check;
:func:`build_level` returns one level's problem in fresh arrays (for inspection and tests).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from hrsm.control.qp.constraints import Constraint, Equality, Interval
from hrsm.control.qp.errors import QPDimensionError, QPInputError
from hrsm.control.qp.level_kernel import INFINITY, level_fill_kernel, unit_rows_kernel
from hrsm.control.qp.tasks import Residual
from hrsm.errors import InvalidParameterError
from hrsm.jit import as_struct

__all__ = [
    "DEFAULT_EPSILON",
    "INFINITY",
    "LevelBuffer",
    "LevelProblem",
    "LevelRows",
    "build_level",
    "copy_problem",
]

#: ε of ½ ε ‖x‖² (module docstring).
DEFAULT_EPSILON = 1e-4

#: Rows l ≤ C x ≤ u as checked arrays (C (m, n_x), l (m,), u (m,)).
Rows = tuple[np.ndarray, np.ndarray, np.ndarray]
#: (name, arrays, kind) of each input of a level, kind "pair", "upper" or "rows".
Names = Callable[[], list[tuple[str, tuple, str]]]


_NO_ROWS = np.zeros((0, 0))
_NO_VALUES = np.zeros(0)


class LevelRows(NamedTuple):
    """One level's row blocks (module docstring), each one stacked array (zero rows: none).

    Attributes:
        A, b: The objective A_k (m, n_x) and b_k (m,), required (their products are the
            caller's).
        E, e: The hard equalities, unit rows (m_e, n_x), and their values (m_e,).
        C, lower, upper: The hard inequalities, unit rows (m_c, n_x), l and u (m_c,).
        c_x: C x*_{k−1} (m_c,), read when ``through``.
        L, l_x: The locks of the levels above, unit rows (m_l, n_x), and L x*_{k−1} (m_l,).
        G_s, h_s, g_x: The locked soft rows, unit rows (m_s, n_x), their bounds h + w*, and
            G_s x*_{k−1} (m_s,).
        G_k, h_k: This level's soft rows (m_soft, n_x) and bounds (+inf: inactive) (m_soft,).
    """

    A: np.ndarray
    b: np.ndarray
    E: np.ndarray = _NO_ROWS
    e: np.ndarray = _NO_VALUES
    C: np.ndarray = _NO_ROWS
    lower: np.ndarray = _NO_VALUES
    upper: np.ndarray = _NO_VALUES
    c_x: np.ndarray = _NO_VALUES
    L: np.ndarray = _NO_ROWS
    l_x: np.ndarray = _NO_VALUES
    G_s: np.ndarray = _NO_ROWS
    h_s: np.ndarray = _NO_VALUES
    g_x: np.ndarray = _NO_VALUES
    G_k: np.ndarray = _NO_ROWS
    h_k: np.ndarray = _NO_VALUES


class LevelProblem(NamedTuple):
    """One level's QP in ProxSuite's form: min ½ zᵀHz + gᵀz s.t. Az = b, l ≤ Cz ≤ u.

    Attributes:
        H: (nz, nz), nz = n_x + number of slacks.
        g: (nz,).
        A: (n_eq, nz); padded rows are zero.
        b: (n_eq,).
        C: (n_in, nz).
        l: (n_in,), −INFINITY on unbounded rows.
        u: (n_in,), INFINITY on unbounded rows.
        n_x: Entries of z that are x; the rest, z[n_x:], are the slacks w.
        level: Priority level (0 = highest).
    """

    H: np.ndarray
    g: np.ndarray
    A: np.ndarray
    b: np.ndarray
    C: np.ndarray
    l: np.ndarray  # noqa: E741 - ProxSuite's name
    u: np.ndarray
    n_x: int
    level: int


def copy_problem(problem: LevelProblem) -> LevelProblem:
    """A copy of a problem (the cascade's own problems live in buffers reused every tick)."""
    return problem._replace(**{f: np.array(getattr(problem, f)) for f in "HgAbClu"})


def shaped(name: str, M: object, v: object, n_x: int) -> tuple[np.ndarray, np.ndarray]:
    """(M, v) as float arrays of shapes (m, n_x) and (m,), else QPDimensionError."""
    M = np.asarray(M, dtype=float)
    v = np.asarray(v, dtype=float).reshape(-1)
    if M.ndim != 2 or M.shape[1] != n_x or v.shape != (M.shape[0],):
        raise QPDimensionError(name, (M.shape, v.shape), f"(m, {n_x}) and (m,)")
    return M, v


def two_sided(name: str, rows: Constraint | Interval, n_x: int) -> Rows:
    """(C, l, u) of a one-sided Constraint (l = −inf) or a two-sided Interval, checked."""
    if isinstance(rows, Interval):
        C, upper = shaped(name, rows.C, rows.upper, n_x)
        lower = np.asarray(rows.lower, dtype=float).reshape(-1)
        if lower.shape != upper.shape:
            raise QPDimensionError(f"{name} lower", lower.shape, f"({upper.size},)")
        return C, lower, upper
    G, h = shaped(name, rows.G, rows.h, n_x)
    return G, np.full(h.shape, -np.inf), h


def unit_rows(M: np.ndarray, *vectors: np.ndarray) -> tuple[np.ndarray, ...]:
    """M and the vectors divided by M's row norms (zero rows kept; ±inf bounds stay ±inf)."""
    out = np.empty(M.shape)
    scale = np.empty(M.shape[0])
    unit_rows_kernel(M, out, scale)
    return (out, *(v / scale for v in vectors))


def stack(blocks: Sequence[np.ndarray], empty: np.ndarray) -> np.ndarray:
    """The blocks stacked along their rows: ``empty`` for none, the block itself for one."""
    if not blocks:
        return empty
    return blocks[0] if len(blocks) == 1 else np.concatenate(blocks)


def epsilon_of(value: object, n_x: int) -> float | np.ndarray:
    """ε as a finite number >= 0, or a vector (n_x,) of them (one per entry of x)."""
    if isinstance(value, float) and 0.0 <= value < np.inf:  # the per-tick case, checked once
        return value
    array = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if array is None or array.shape not in ((), (n_x,)):
        raise InvalidParameterError("epsilon", value, f"a number >= 0 or {n_x} of them")
    if not np.all(np.isfinite(array)) or np.any(array < 0.0):
        raise InvalidParameterError("epsilon", value, "finite numbers >= 0")
    return float(array) if array.shape == () else array.copy()


def _check_finite(
    level: int, name: str, M: np.ndarray, v: np.ndarray, upper_bound: bool = False
) -> None:
    """Raise QPInputError naming the rows of M or v that are not finite (v may be +inf)."""
    bad_M = ~np.isfinite(M).all(axis=1)
    bad_v = np.isnan(v) | (v == -np.inf) if upper_bound else ~np.isfinite(v)
    if bad_M.any():
        raise QPInputError(level, f"{name} matrix", np.flatnonzero(bad_M)[:8].tolist())
    if bad_v.any():
        allowed = "finite values or +inf" if upper_bound else "finite values"
        raise QPInputError(level, f"{name} vector", np.flatnonzero(bad_v)[:8].tolist(), allowed)


def _check_rows(level: int, name: str, rows: Rows) -> None:
    """:func:`_check_finite` of two-sided rows (l may be −inf, u +inf)."""
    C, lower, upper = rows
    _check_finite(level, name, C, upper, upper_bound=True)
    bad = np.isnan(lower) | (lower == np.inf)
    if bad.any():
        rows_bad = np.flatnonzero(bad)[:8].tolist()
        raise QPInputError(level, f"{name} lower vector", rows_bad, "finite values or -inf")


def level_names(
    equalities: Sequence[tuple[np.ndarray, np.ndarray]],
    inequalities: Sequence[Rows],
    soft: tuple[np.ndarray, np.ndarray] | None,
    objective: tuple[np.ndarray, np.ndarray] | None,
    penalties: Sequence[tuple[np.ndarray, np.ndarray]] = (),
) -> list[tuple[str, tuple, str]]:
    """(name, arrays, kind) of every input of a level, to name a non-finite one."""
    named = [(f"equalities[{i}]", pair, "pair") for i, pair in enumerate(equalities)]
    named += [(f"inequalities[{i}]", rows, "rows") for i, rows in enumerate(inequalities)]
    named += [(f"penalties[{i}]", pair, "pair") for i, pair in enumerate(penalties)]
    if soft is not None:
        named.append(("soft", soft, "upper"))
    if objective is not None:
        named.append(("objective", objective, "pair"))
    return named


class LevelBuffer:
    """One level's problem arrays, allocated once at the reserved sizes, filled in place.

    H, g, A, b, C, l, u are views of one flat array; a filled buffer is a
    :class:`LevelProblem` of views (overwritten by the next fill: :func:`copy_problem` keeps
    one), and the same arrays as the level kernel's struct.

    Args:
        n_x: Size of x.
        n_eq: Equality rows reserved.
        n_in: Inequality rows reserved, the soft rows included.
        n_soft: Slack variables reserved.
        level: Priority level, for error messages.
    """

    def __init__(self, n_x: int, n_eq: int, n_in: int, n_soft: int, level: int) -> None:
        nz = n_x + n_soft
        self.n_x, self.n_eq, self.n_in, self.n_soft, self.level = n_x, n_eq, n_in, n_soft, level
        shapes = [(nz, nz), (nz,), (n_eq, nz), (n_eq,), (n_in, nz), (n_in,), (n_in,)]
        sizes = [int(np.prod(shape)) for shape in shapes]
        self.flat = np.zeros(sum(sizes))
        views = np.split(self.flat, np.cumsum(sizes)[:-1])
        arrays = (view.reshape(shape) for view, shape in zip(views, shapes, strict=True))
        self.problem = LevelProblem(*arrays, n_x, level)
        self._struct = as_struct(self.problem)
        self._Hx, self._gx = self.problem.H[:n_x, :n_x], self.problem.g[:n_x]

    def fill(
        self,
        rows: LevelRows,
        epsilon: np.ndarray,
        soft_weight: float,
        names: Names | None = None,
        *,
        x: np.ndarray | None = None,
        penalties: Sequence[tuple[np.ndarray, np.ndarray]] = (),
        penalty_weight: float = 0.0,
    ) -> LevelProblem:
        """Assemble the level (module docstring) in one compiled call; one finiteness check.

        Args:
            rows: The level's blocks (the hard rows and the locks unit rows; ``c_x``, ``l_x``
                and ``g_x`` are computed here from ``x``).
            epsilon: ε per entry of x, (n_x,).
            soft_weight: ρ.
            names: Called only when a value is not finite: (name, arrays, kind) of every
                input, kind ``"pair"``, ``"upper"`` (h may be +inf) or ``"rows"``, to name it.
            x: x*_{k−1} [rad/s²], (n_x,): the hard rows and the locked soft bounds go through
                it; None at level 0.
            penalties: (M, v) pairs moved into the cost as ½ penalty_weight ‖M x − v‖² (the
                relaxed locks of a failed level).
            penalty_weight: The penalties' weight.

        Raises:
            QPDimensionError: More rows than reserved.
            QPInputError: A non-finite value (named through ``names``).
        """
        rows_soft = rows.G_k.shape[0]
        self._check_reserved(
            rows.E.shape[0] + rows.L.shape[0],
            rows.C.shape[0] + rows.G_s.shape[0] + rows_soft,
            rows_soft,
        )
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite: checked below
            np.matmul(rows.A.T, rows.A, out=self._Hx)
            np.matmul(rows.b, rows.A, out=self._gx)
            for M, v in penalties:
                self._Hx += penalty_weight * (M.T @ M)
                self._gx += penalty_weight * (M.T @ v)
            if x is not None:
                rows = rows._replace(
                    e=rows.E @ x if rows.E.shape[0] else rows.e,
                    c_x=rows.C @ x if rows.C.shape[0] else rows.c_x,
                    l_x=rows.L @ x if rows.L.shape[0] else rows.l_x,
                    g_x=rows.G_s @ x if rows.G_s.shape[0] else rows.g_x,
                )
        finite = level_fill_kernel(self._struct, rows, epsilon, soft_weight, x is not None)
        if not finite:  # then find it
            level = self.level
            for name, arrays, kind in [] if names is None else names():
                if kind == "rows":
                    _check_rows(level, name, arrays)
                else:
                    _check_finite(level, name, *arrays, upper_bound=kind == "upper")
            for name, array in zip("HgAbClu", self.problem[:7], strict=True):
                if not np.isfinite(array).all():  # finite inputs can still overflow in AᵀA
                    raise QPInputError(level, name, allowed="finite values (overflow)")
        return self.problem

    def _check_reserved(self, rows_eq: int, rows_in: int, rows_soft: int) -> None:
        """QPDimensionError when more rows are posed than reserved."""
        for what, used, reserved in (
            ("equality rows", rows_eq, self.n_eq),
            ("inequality rows", rows_in, self.n_in),
            ("soft rows", rows_soft, self.n_soft),
        ):
            if used > reserved:
                raise QPDimensionError(
                    f"level {self.level} {what}", used, f"at most {reserved} (reserved)"
                )


def build_level(
    n_x: int,
    objective: Residual | None,
    equalities: Sequence[Equality] = (),
    inequalities: Sequence[Constraint | Interval] = (),
    soft: Constraint | None = None,
    penalties: Sequence[Equality] = (),
    *,
    epsilon: float = DEFAULT_EPSILON,
    n_eq: int | None = None,
    n_in: int | None = None,
    n_soft: int | None = None,
    soft_weight: float = 1.0,
    penalty_weight: float = 1e4,
    level: int = 0,
) -> LevelProblem:
    """Assemble one level's problem (module docstring), padded to the reserved sizes.

    Args:
        n_x: Size of x.
        objective: The level's stacked, weighted residual A_k x − b_k, or None.
        equalities: Rows A x = b: the hard equalities, then the locks of higher levels.
        inequalities: Rows G x ≤ h (h may be +inf: an inactive row) or two-sided
            l ≤ C x ≤ u: the hard limits, then the locked soft rows.
        soft: This level's soft inequalities G x − w ≤ h, or None.
        penalties: Equalities moved into the cost as ½ penalty_weight ‖A x − b‖² (the
            relaxed locks of a failed level).
        epsilon: ε of ½ ε ‖x‖², >= 0.
        n_eq: Equality rows to reserve (default: exactly those given).
        n_in: Inequality rows to reserve, the soft rows included (default: those given).
        n_soft: Slack variables to reserve (default: the soft rows given).
        soft_weight: ρ of ½ ρ ‖w‖², > 0.
        penalty_weight: Weight of the penalties.
        level: Priority level, for error messages.

    Returns:
        The problem (fresh arrays); z = [x; w] with ``n_soft`` slacks.

    Raises:
        QPInputError: A non-finite entry (the message names the level and the input).
        QPDimensionError: A wrong shape, or more rows than reserved.
    """
    pairs_eq = [shaped(f"equalities[{i}]", e.A, e.b, n_x) for i, e in enumerate(equalities)]
    rows_in = [two_sided(f"inequalities[{i}]", c, n_x) for i, c in enumerate(inequalities)]
    pairs_pen = [shaped(f"penalties[{i}]", e.A, e.b, n_x) for i, e in enumerate(penalties)]
    soft_pair = None if soft is None else shaped("soft", soft.G, soft.h, n_x)
    objective_pair = (
        None if objective is None else shaped("objective", objective.A, objective.b, n_x)
    )

    def names() -> list[tuple[str, tuple, str]]:
        return level_names(pairs_eq, rows_in, soft_pair, objective_pair, pairs_pen)

    rows_soft = 0 if soft_pair is None else soft_pair[0].shape[0]
    n_eq = sum(M.shape[0] for M, _ in pairs_eq) if n_eq is None else int(n_eq)
    n_soft = rows_soft if n_soft is None else int(n_soft)
    if n_in is None:
        n_in = sum(r[0].shape[0] for r in rows_in) + rows_soft
    no_rows, no_values = np.zeros((0, n_x)), np.zeros(0)
    with np.errstate(invalid="ignore", over="ignore"):  # non-finite inputs: named by the fill
        E, e = unit_rows(
            stack([M for M, _ in pairs_eq], no_rows), stack([v for _, v in pairs_eq], no_values)
        )
        C, lower, upper = unit_rows(
            stack([r[0] for r in rows_in], no_rows),
            stack([r[1] for r in rows_in], no_values),
            stack([r[2] for r in rows_in], no_values),
        )
    A, b = (no_rows, no_values) if objective_pair is None else objective_pair
    G_k, h_k = (no_rows, no_values) if soft_pair is None else soft_pair
    buffer = LevelBuffer(n_x, n_eq, int(n_in), n_soft, level)
    epsilon_x = np.broadcast_to(epsilon_of(epsilon, n_x), (n_x,)).astype(float)
    return buffer.fill(
        LevelRows(A, b, E, e, C, lower, upper, G_k=G_k, h_k=h_k),
        epsilon_x,
        soft_weight,
        names,
        penalties=pairs_pen,
        penalty_weight=penalty_weight,
    )
