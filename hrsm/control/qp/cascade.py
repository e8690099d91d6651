"""Strict task priority as a cascade of QPs, one persistent ProxSuite QP per level.

Level k (0 = highest priority) solves, z = [x; w_k],

    min  ½ ‖A_k x − b_k‖² + ½ ε ‖x‖² + ½ ρ ‖w_k‖²
    s.t. hard equalities and inequalities (the limits, the same at every level),
         A_j x = A_j x*_{k−1}                 for every higher level j < k  (the locks),
         G_j x ≤ h_j + w*_j                   for every higher soft-inequality level j < k,
         G_k x − w_k ≤ h_k                    (this level's soft inequalities, slack w_k).

Locking to x*_{k−1} (which satisfies every lock above it; at k ≥ 1 the hard rows are also
taken through it) keeps the locks consistent, so a level cannot change what the levels above
achieved. ε (``epsilon``, default 1e-4; 0 allowed, the exact lexicographic optimum) is damped
least squares: a task direction of singular value σ is scaled by σ² / (σ² + ε). ρ
(``soft_weight``) weighs the soft slacks. Every constraint row is divided by its norm, so
``eps_abs`` bounds violations in units of x [rad/s²].

Each level's QP has fixed dimensions (unused rows padded: zero equalities, inequalities with
bounds ±1e20), is created at the first tick and warm-started from the previous tick's result.

Failures never raise from :meth:`TaskCascade.solve`: non-finite input is a
:class:`~hrsm.control.qp.errors.QPInputError`; a stalled warm start is re-solved cold (and
the level solved cold for ``cold_after_stall`` ticks, counted in
:attr:`TaskCascade.warm_retries`); an unsolved level is re-solved with its locks relaxed into
the objective; if still unsolved the cascade keeps the level above's solution (at level 0, or
with no level solved, the previous solution is *held*). Each failure is counted
(:attr:`TaskCascade.failures`) and recorded as a :class:`QPEvent`.

``mode="weighted"`` solves one QP, Σ_k w_k ‖A_k x − b_k‖² with the hard constraints (soft
priority, ``level_weights`` default 10^(−3k)). Its H is ill-conditioned by those weights; on
ProxSuite's former ``PrimalLDLT`` backend a warm solve took up to ~1500–1800 iterations
(12–14 ms a tick); on ``PrimalDualLDLT`` (the default, :class:`SolverSettings`) it takes 2,
and a weighted tick costs about what a strict one does (benchmarks/bench_qp.py).

Level arrays (:class:`LevelBuffer`) are allocated once at their reserved sizes and filled in
place; the hard rows are made unit rows once per tick; one finiteness check per level. Each
level's solver is a :class:`~hrsm.control.qp.solvers.LevelSolver`: ProxSuite (default) or
DAQP (``SolverSettings.solver``).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import proxsuite

from hrsm.control.qp.constraints import Constraint, Equality, Interval
from hrsm.control.qp.errors import QPDimensionError, QPError, QPInputError, QPSolveError
from hrsm.control.qp.level_kernel import level_fill_kernel
from hrsm.control.qp.rows_kernel import level_residual_kernel, unit_rows_kernel
from hrsm.control.qp.solvers import (
    DAQP_STATUS_NAMES,
    DENSE_BACKENDS,
    SOLVERS,
    LevelSolver,
    make_level_solver,
)
from hrsm.control.qp.tasks import Residual
from hrsm.errors import InvalidParameterError
from hrsm.validation import finite, positive

__all__ = [
    "DEFAULT_EPSILON",
    "INFINITY",
    "STATUS_INPUT_ERROR",
    "STATUS_NON_FINITE",
    "CascadeResult",
    "LevelProblem",
    "QPEvent",
    "SolverSettings",
    "TaskCascade",
    "build_level",
    "status_name",
]

#: ProxSuite's "no bound": padded rows get l = −INFINITY, u = INFINITY.
INFINITY = 1e20
#: ε of ½ ε ‖x‖² (module docstring).
DEFAULT_EPSILON = 1e-4
#: Status code of a level whose inputs were not finite (ProxSuite's codes are 0..5).
STATUS_INPUT_ERROR = -1
#: Status code of a level whose ProxSuite solution was not finite.
STATUS_NON_FINITE = -2

_PROXQP = proxsuite.proxqp
_SOLVED = _PROXQP.QPSolverOutput.PROXQP_SOLVED.value
_NOT_RUN = _PROXQP.QPSolverOutput.PROXQP_NOT_RUN.value
_STATUS_NAMES = {
    member.value: name
    for name, member in vars(_PROXQP.QPSolverOutput).items()
    if name.startswith("PROXQP_")
}
_STATUS_NAMES[STATUS_INPUT_ERROR] = "INPUT_ERROR"
_STATUS_NAMES[STATUS_NON_FINITE] = "NON_FINITE_SOLUTION"
_STATUS_NAMES.update(DAQP_STATUS_NAMES)


def status_name(code: int) -> str:
    """The name of a status code (ProxSuite's ``PROXQP_*`` or ours)."""
    return _STATUS_NAMES.get(int(code), f"UNKNOWN({code})")


@dataclass(frozen=True)
class SolverSettings:
    """The level solvers' settings, all passed explicitly (ProxSuite's eps_abs = 1e-3 is lax).

    Attributes:
        solver: The back-end of every level, ``"proxsuite"`` (default) or ``"daqp"``
            (:mod:`hrsm.control.qp.solvers`; DAQP is the ``qp-daqp`` extra). The other
            settings are ProxSuite's; DAQP reads ``eps_abs`` and ``max_iter`` only.
        eps_abs: Absolute tolerance on the primal residual (rows scaled to unit norm, so in
            units of x: rad/s²) and on the dual residual (the cost's gradient). Default 1e-8:
            a level's x is then accurate to about eps_abs / ε = 1e-4 rad/s² in its damped
            directions. The priority tests use 1e-10.
        eps_rel: Relative tolerance. Default 0 (absolute only).
        max_iter: ProxSuite's outer (proximal) iterations per cold solve. Default 200.
        max_iter_warm: Outer iterations of a warm-started solve. Default 100: a warm start
            either converges in a few iterations or, rarely, stalls (measured on the former
            ``PrimalLDLT`` backend, which stalled far more often, in scenario 2:
            5 of 2400 warm level solves ran out of 200 × 50 iterations where a
            cold solve of the same problem took 7); a stalled warm solve is retried cold.
        cold_after_stall: Control ticks a level is solved cold after its warm start stalled.
            Default 50: stalls come in bursts (scenario 2, 27-30 s: a median of ~600
            iterations per warm solve of level 0), where a cold solve takes ~13 iterations.
        slow_warm_iterations: A warm solve that needs more (inner) iterations than this counts
            as a stall for ``cold_after_stall``, though it converged. Default 50: in scenario
            2's last 5 s, with barrier rows active, warm solves of level 0 converged in ~400
            iterations where cold ones take ~13.
        max_iter_in: Inner (semi-smooth Newton) iterations per outer one. Default 50. The
            two bound a solve's work: 10⁴ inner iterations for a level that cannot converge.
        eps_primal_inf: ProxSuite's primal-infeasibility threshold, used at level 0 (and by
            the weighted QP) only. Default 1e-8: it stops an infeasible level 0 within a few
            iterations; ProxSuite's 1e-4 misfires on feasible but tight unit-row problems.
            A lower level is feasible by construction (x*_{k−1} satisfies all its rows
            exactly) and on its degenerate lock sets (the locks and the active limits
            linearly dependent) the test misfires: it is switched off there (threshold 0).
        eps_dual_inf: ProxSuite's dual-infeasibility (unboundedness) threshold, at level 0
            only. Default 0: off. A least-squares cost has g = −Aᵀb in the range of H, so it
            is never unbounded, and on a nearly singular H = AᵀA + εI the test misfires.
        update_preconditioner: Recompute the Ruiz equilibration at each warm ``update``.
            Default False: the problems change smoothly from tick to tick and the
            equilibration costs as much as a warm solve; a cold retry after a failure always
            recomputes it.
        reset_penalties: At each warm ``update``, restart ProxSuite's augmented-Lagrangian
            penalties μ_eq, μ_in at their defaults while keeping the warm x, y, z. Default
            True: a warm start otherwise inherits μ at its floor (1e-9, 1e-8) tick after
            tick, an ill-conditioned start on which degenerate levels run out of iterations
            (measured on torque-limited N = 24 runs of 150 ticks: 59 and 92 failed solves
            without the reset, 7 and 10 with it; the reset costs some warm-start benefit,
            warm solves then take ~2/3 of the cold iterations instead of ~1/4).
        dense_backend: ProxSuite's dense factorisation, ``"primal_dual"`` (an LDLᵀ of the
            KKT matrix with the equality and active inequality rows), ``"primal"`` (an LDLᵀ of
            H + ρI + Aᵀ A / μ_eq + Cᵀ C / μ_in) or ``"automatic"`` (ProxSuite's pick: primal
            when n_in ≫ n, which is every level here). Default ``"primal_dual"``, chosen by
            measurement (benchmarks/bench_qp.py, 30 recorded ticks of both scenarios): see
            :data:`DENSE_BACKENDS`.
        verbose: ProxSuite's verbose output.
    """

    eps_abs: float = 1e-8
    eps_rel: float = 0.0
    max_iter: int = 200
    max_iter_warm: int = 100
    cold_after_stall: int = 50
    slow_warm_iterations: int = 50
    max_iter_in: int = 50
    eps_primal_inf: float = 1e-8
    eps_dual_inf: float = 0.0
    update_preconditioner: bool = False
    reset_penalties: bool = True
    dense_backend: str = "primal_dual"
    verbose: bool = False
    solver: str = "proxsuite"

    def __post_init__(self) -> None:
        positive("settings.eps_abs", self.eps_abs)
        for name in ("eps_primal_inf", "eps_dual_inf"):
            if finite(f"settings.{name}", getattr(self, name)) < 0.0:
                raise InvalidParameterError(f"settings.{name}", getattr(self, name), ">= 0")
        if finite("settings.eps_rel", self.eps_rel) < 0.0:
            raise InvalidParameterError("settings.eps_rel", self.eps_rel, "a number >= 0")
        for name in ("max_iter", "max_iter_warm", "max_iter_in"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise InvalidParameterError(f"settings.{name}", value, "an integer >= 1")
        if self.solver not in SOLVERS:
            raise InvalidParameterError(
                "settings.solver", self.solver, " or ".join(map(repr, SOLVERS))
            )
        if self.dense_backend not in DENSE_BACKENDS:
            raise InvalidParameterError(
                "settings.dense_backend", self.dense_backend, " or ".join(map(repr, DENSE_BACKENDS))
            )
        for name in ("cold_after_stall", "slow_warm_iterations"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InvalidParameterError(f"settings.{name}", value, "an integer >= 0")

    def apply(self, qp: _PROXQP.dense.QP, detect_infeasibility: bool = True) -> None:
        """Write these settings into a ProxSuite QP (``detect_infeasibility``: see above)."""
        qp.settings.eps_abs = float(self.eps_abs)
        qp.settings.eps_rel = float(self.eps_rel)
        qp.settings.max_iter = int(self.max_iter)
        qp.settings.max_iter_in = int(self.max_iter_in)
        qp.settings.eps_primal_inf = float(self.eps_primal_inf) if detect_infeasibility else 0.0
        qp.settings.eps_dual_inf = float(self.eps_dual_inf) if detect_infeasibility else 0.0
        qp.settings.verbose = bool(self.verbose)
        qp.settings.initial_guess = _PROXQP.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT


class LevelProblem(NamedTuple):
    """One level in ProxSuite's dense form: min ½ zᵀHz + gᵀz s.t. Az = b, l ≤ Cz ≤ u.

    Attributes:
        H: (nz, nz), symmetric positive semi-definite.
        g: (nz,).
        A: (n_eq, nz).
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


def _shaped(name: str, M: object, v: object, n_x: int) -> tuple[np.ndarray, np.ndarray]:
    """(M, v) as float arrays of shapes (m, n_x) and (m,), else QPDimensionError."""
    M = np.asarray(M, dtype=float)
    v = np.asarray(v, dtype=float).reshape(-1)
    if M.ndim != 2 or M.shape[1] != n_x or v.shape != (M.shape[0],):
        raise QPDimensionError(name, (M.shape, v.shape), f"(m, {n_x}) and (m,)")
    return M, v


#: Rows l ≤ C x ≤ u as checked arrays (C (m, n_x), l (m,), u (m,)).
_Rows = tuple[np.ndarray, np.ndarray, np.ndarray]


def _two_sided(name: str, rows: Constraint | Interval, n_x: int) -> _Rows:
    """(C, l, u) of a one-sided Constraint (l = −inf) or a two-sided Interval, checked."""
    if isinstance(rows, Interval):
        C, upper = _shaped(name, rows.C, rows.upper, n_x)
        lower = np.asarray(rows.lower, dtype=float).reshape(-1)
        if lower.shape != upper.shape:
            raise QPDimensionError(f"{name} lower", lower.shape, f"({upper.size},)")
        return C, lower, upper
    G, h = _shaped(name, rows.G, rows.h, n_x)
    return G, np.full(h.shape, -np.inf), h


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


def _check_rows(level: int, name: str, rows: _Rows) -> None:
    """:func:`_check_finite` of two-sided rows (l may be −inf, u +inf)."""
    C, lower, upper = rows
    _check_finite(level, name, C, upper, upper_bound=True)
    bad = np.isnan(lower) | (lower == np.inf)
    if bad.any():
        rows_bad = np.flatnonzero(bad)[:8].tolist()
        raise QPInputError(level, f"{name} lower vector", rows_bad, "finite values or -inf")


def _epsilon(value: object, n_x: int) -> float | np.ndarray:
    """ε as a finite number >= 0, or a vector (n_x,) of them (one per entry of x)."""
    if isinstance(value, float) and 0.0 <= value < np.inf:  # the per-tick case, checked once
        return value
    array = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if array is None or array.shape not in ((), (n_x,)):
        raise InvalidParameterError("epsilon", value, f"a number >= 0 or {n_x} of them")
    if not np.all(np.isfinite(array)) or np.any(array < 0.0):
        raise InvalidParameterError("epsilon", value, "finite numbers >= 0")
    return float(array) if array.shape == () else array.copy()


class LevelBuffer:
    """One level's problem arrays, allocated once at the reserved sizes, filled in place.

    H, g, A, b, C, l, u are views of one flat array, so one ``np.isfinite(flat).all()`` checks
    the assembled level. A filled buffer is a :class:`LevelProblem` of views (overwritten by
    the next fill: :func:`copy_problem` keeps one).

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
        sizes = [nz * nz, nz, n_eq * nz, n_eq, n_in * nz, n_in, n_in]
        self.flat = np.zeros(sum(sizes))
        views = np.split(self.flat, np.cumsum(sizes)[:-1])
        self.H = views[0].reshape(nz, nz)
        self.g = views[1]
        self.A = views[2].reshape(n_eq, nz)
        self.b = views[3]
        self.C = views[4].reshape(n_in, nz)
        self.lower = views[5]
        self.upper = views[6]
        self.problem = LevelProblem(
            self.H, self.g, self.A, self.b, self.C, self.lower, self.upper, n_x, level
        )
        self._Hx, self._gx = self.H[:n_x, :n_x], self.g[:n_x]
        flat_H = views[0]  # strided views of the diagonals of H's x and slack blocks
        self._diagonal = flat_H[: n_x * (nz + 1) : nz + 1]
        self._slack_diagonal = flat_H[n_x * (nz + 1) :: nz + 1]

    def fill(
        self,
        objective: tuple[np.ndarray, np.ndarray] | None,
        equalities: Sequence[tuple[np.ndarray, np.ndarray]],
        inequalities: Sequence[_Rows],
        soft: tuple[np.ndarray, np.ndarray] | None,
        penalties: Sequence[tuple[np.ndarray, np.ndarray]],
        epsilon: float | np.ndarray,
        soft_weight: float,
        penalty_weight: float,
        names: Callable[[], list[tuple[str, tuple, str]]] | None = None,
        normalized: bool = False,
    ) -> LevelProblem:
        """Assemble the level (module docstring) from checked arrays; one finiteness check.

        Args:
            objective: (A_k, b_k), or None.
            equalities: (A, b) pairs: the hard equalities, then the locks.
            inequalities: (C, l, u) triples: the hard limits, then the locked soft rows.
            soft: This level's (G, h), or None.
            penalties: (A, b) pairs moved into the cost with ``penalty_weight``.
            epsilon: ε, checked.
            soft_weight: ρ.
            penalty_weight: The penalties' weight.
            names: Called only when a value is not finite: (name, arrays, kind) of every
                input, kind ``"pair"``, ``"upper"`` (h may be +inf) or ``"rows"``, to name it.
            normalized: The equality and inequality rows are unit rows already (only the
                soft rows, which carry their slack's −1, are normalised here).

        Raises:
            QPDimensionError: More rows than reserved.
            QPInputError: A non-finite value (named through ``names``).
        """
        rows_eq = sum(M.shape[0] for M, _ in equalities)
        rows_soft = 0 if soft is None else soft[0].shape[0]
        rows_in = sum(rows[0].shape[0] for rows in inequalities) + rows_soft
        self._check_reserved(rows_eq, rows_in, rows_soft)
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite inputs: checked below
            self._fill(
                objective,
                equalities,
                inequalities,
                soft,
                penalties,
                epsilon,
                soft_weight,
                penalty_weight,
                normalized,
            )
        self._check_filled(names)
        return self.problem

    def fill_level(
        self,
        objective: tuple[np.ndarray, np.ndarray],
        hard_eq: tuple[np.ndarray, np.ndarray],
        hard_in: _Rows,
        locks: np.ndarray,
        soft_locks: tuple[np.ndarray, np.ndarray],
        soft: tuple[np.ndarray, np.ndarray],
        x: np.ndarray,
        through: bool,
        epsilon: np.ndarray,
        soft_weight: float,
        names: Callable[[], list[tuple[str, tuple, str]]],
    ) -> LevelProblem:
        """The cascade's level in one compiled call (:mod:`~hrsm.control.qp.level_kernel`).

        What :meth:`fill` assembles from ``[hard_eq, (L, L x)]`` and ``[hard_in, (G_s, −inf,
        max(h_s, G_s x))]`` with ``normalized=True``, the hard rows taken through x when
        ``through``; every block is one stacked array (zero rows: none).

        Args:
            objective: (A_k, b_k), (m, n_x), (m,).
            hard_eq: (E, e), unit rows.
            hard_in: (C, l, u), unit rows.
            locks: L, the locks' unit rows (their value L x).
            soft_locks: (G_s, h_s + w*), the locked soft rows, unit rows.
            soft: This level's (G_k, h_k).
            x: x*_{k−1} [rad/s²].
            through: Whether the hard rows and locked soft bounds go through x.
            epsilon: ε per entry of x, (n_x,).
            soft_weight: ρ.
            names: As in :meth:`fill`.

        Raises:
            QPDimensionError: More rows than reserved.
            QPInputError: A non-finite value (named through ``names``).
        """
        rows_soft = soft[0].shape[0]
        self._check_reserved(
            hard_eq[0].shape[0] + locks.shape[0],
            hard_in[0].shape[0] + soft_locks[0].shape[0] + rows_soft,
            rows_soft,
        )
        none = np.zeros(0)
        A_k, b_k = objective
        E, e = hard_eq
        C, lower, upper = hard_in
        G, bound = soft_locks
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite: checked below
            np.matmul(A_k.T, A_k, out=self._Hx)  # numpy's products (level_kernel's docstring)
            np.matmul(b_k, A_k, out=self._gx)
            if through:
                e = E @ x if E.shape[0] else e
                c_x = C @ x if C.shape[0] else none
            else:
                c_x = none
            l_x = locks @ x if locks.shape[0] else none
            g_x = G @ x if G.shape[0] else none
        finite = level_fill_kernel(
            self.H,
            self.g,
            self.A,
            self.b,
            self.C,
            self.lower,
            self.upper,
            E,
            e,
            C,
            lower,
            upper,
            c_x,
            locks,
            l_x,
            G,
            bound,
            g_x,
            *soft,
            through,
            epsilon,
            soft_weight,
        )
        self._check_filled(names, finite)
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

    def _check_filled(
        self, names: Callable[[], list[tuple[str, tuple, str]]] | None, finite: bool | None = None
    ) -> None:
        """One finiteness check of the filled level; a failure names the input (QPInputError).

        ``finite``: the level kernel's answer (its fill checked in the same call), or None
        for one ``np.isfinite`` pass over the buffer.
        """
        level = self.level
        if finite is None:
            finite = bool(np.isfinite(self.flat).all())
        if not finite:  # then find it
            for name, arrays, kind in [] if names is None else names():
                if kind == "rows":
                    _check_rows(level, name, arrays)
                else:
                    _check_finite(level, name, *arrays, upper_bound=kind == "upper")
            for name, array in zip("HgAbClu", self.problem[:7], strict=True):
                if not np.isfinite(array).all():  # finite inputs can still overflow in AᵀA
                    raise QPInputError(level, name, allowed="finite values (overflow)")

    def _fill(
        self,
        objective: tuple[np.ndarray, np.ndarray] | None,
        equalities: Sequence[tuple[np.ndarray, np.ndarray]],
        inequalities: Sequence[_Rows],
        soft: tuple[np.ndarray, np.ndarray] | None,
        penalties: Sequence[tuple[np.ndarray, np.ndarray]],
        epsilon: float | np.ndarray,
        soft_weight: float,
        penalty_weight: float,
        normalized: bool,
    ) -> None:
        n_x = self.n_x
        H, g, A, b, C = self.H, self.g, self.A, self.b, self.C
        lower, upper = self.lower, self.upper
        Hx, gx = H[:n_x, :n_x], g[:n_x]  # the slack blocks keep their constant values
        if objective is not None:
            A_k, b_k = objective
            np.matmul(A_k.T, A_k, out=Hx)
            np.matmul(b_k, A_k, out=gx)
            np.negative(gx, out=gx)
        else:
            Hx.fill(0.0)
            gx.fill(0.0)
        for M, v in penalties:
            Hx += penalty_weight * (M.T @ M)
            gx -= penalty_weight * (M.T @ v)
        self._diagonal += epsilon
        if self.n_soft:
            self._slack_diagonal[:] = soft_weight
        row = 0
        for M, v in equalities:
            A[row : row + M.shape[0], :n_x] = M
            b[row : row + M.shape[0]] = v
            row += M.shape[0]
        if row < A.shape[0]:  # padded rows (a zero-size fill still costs a call)
            A[row:].fill(0.0)
            b[row:].fill(0.0)
        row = 0
        for M, low, up in inequalities:
            m = M.shape[0]
            C[row : row + m, :n_x] = M
            np.maximum(low, -INFINITY, out=lower[row : row + m])
            np.minimum(up, INFINITY, out=upper[row : row + m])
            row += m
        first_soft = row
        if self.n_soft:
            C[:, n_x:].fill(0.0)
        if soft is not None:
            M, v = soft
            m = M.shape[0]
            C[row : row + m, :n_x] = M
            C[row + np.arange(m), n_x + np.arange(m)] = -1.0
            lower[row : row + m] = -INFINITY
            np.minimum(v, INFINITY, out=upper[row : row + m])
            row += m
        if row < C.shape[0]:
            C[row:].fill(0.0)
            lower[row:].fill(-INFINITY)
            upper[row:].fill(INFINITY)
        # Unit rows: the same feasible set, far better conditioned (torque rows carry M, ~1e3;
        # unscaled, ProxSuite's penalties crawl: hundreds of iterations instead of tens).
        # Rows the caller normalised (the cascade: once per tick) are left as they are.
        blocks = (
            ((A, (b,)), (C, (lower, upper)))
            if not normalized
            else ((C[first_soft:row], (upper[first_soft:row],)),)
        )
        for M, vectors in blocks:
            if not M.shape[0]:
                continue
            norms = np.sqrt(np.einsum("ij,ij->i", M, M))
            scale = np.where(norms > 0.0, norms, 1.0)
            M /= scale[:, None]
            for v in vectors:
                np.divide(v, scale, out=v, where=np.abs(v) < INFINITY)


def _unit_rows(M: np.ndarray, *vectors: np.ndarray) -> tuple[np.ndarray, ...]:
    """M and the vectors divided by M's row norms (zero rows kept; ±inf bounds stay ±inf).

    One compiled call for M (:func:`~hrsm.control.qp.rows_kernel.unit_rows_kernel`).
    """
    out = np.empty(M.shape)
    scale = np.empty(M.shape[0])
    unit_rows_kernel(M, out, scale)
    return (out, *(v / scale for v in vectors))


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
    pairs_eq = [_shaped(f"equalities[{i}]", e.A, e.b, n_x) for i, e in enumerate(equalities)]
    rows_in = [_two_sided(f"inequalities[{i}]", c, n_x) for i, c in enumerate(inequalities)]
    pairs_pen = [_shaped(f"penalties[{i}]", e.A, e.b, n_x) for i, e in enumerate(penalties)]
    soft_pair = None if soft is None else _shaped("soft", soft.G, soft.h, n_x)
    objective_pair = (
        None if objective is None else _shaped("objective", objective.A, objective.b, n_x)
    )

    def names() -> list[tuple[str, tuple, str]]:
        named: list[tuple[str, tuple, str]] = []
        named += [(f"equalities[{i}]", p, "pair") for i, p in enumerate(pairs_eq)]
        named += [(f"inequalities[{i}]", r, "rows") for i, r in enumerate(rows_in)]
        named += [(f"penalties[{i}]", p, "pair") for i, p in enumerate(pairs_pen)]
        if soft_pair is not None:
            named.append(("soft", soft_pair, "upper"))
        if objective_pair is not None:
            named.append(("objective", objective_pair, "pair"))
        return named

    rows_soft = 0 if soft_pair is None else soft_pair[0].shape[0]
    n_eq = sum(M.shape[0] for M, _ in pairs_eq) if n_eq is None else int(n_eq)
    n_soft = rows_soft if n_soft is None else int(n_soft)
    if n_in is None:
        n_in = sum(r[0].shape[0] for r in rows_in) + rows_soft
    buffer = LevelBuffer(n_x, n_eq, int(n_in), n_soft, level)
    return buffer.fill(
        objective_pair,
        pairs_eq,
        rows_in,
        soft_pair,
        pairs_pen,
        _epsilon(epsilon, n_x),
        soft_weight,
        penalty_weight,
        names,
    )


class QPEvent(NamedTuple):
    """One recorded failure.

    Attributes:
        time: Time of the tick [s].
        level: Priority level (0 = highest; -1 for the shared hard constraints).
        status: Status name, e.g. ``"PROXQP_MAX_ITER_REACHED"`` or ``"INPUT_ERROR"``.
        action: What was done: ``"retry"`` (re-solved cold with relaxed locks), ``"relaxed"``
            (the retry succeeded), ``"truncated"`` (stopped at the level above), ``"held"``
            (the previous solution was kept).
        message: Details (the error's message).
    """

    time: float
    level: int
    status: str
    action: str
    message: str


@dataclass
class CascadeResult:
    """The outcome of one :meth:`TaskCascade.solve`.

    Attributes:
        x: The solution, shape (n_x,) (the held one when ``held``).
        status: Status code per level, shape (K,): ProxSuite's (0 = solved, 5 = not run) or
            :data:`STATUS_INPUT_ERROR`, :data:`STATUS_NON_FINITE`. The final status of the
            level (after a successful relaxed retry: 0).
        iterations: ProxSuite iterations per level (retries included), shape (K,).
        residuals: ‖A_k x − b_k‖ (plus the soft violation ‖max(G_k x − h_k, 0)‖) of each
            level at the final x, shape (K,); NaN when held.
        solve_times: Wall time of each level's build and solve [s], shape (K,).
        held: True when x is the previous solution.
        levels_solved: Levels whose solution x includes.
    """

    x: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    residuals: np.ndarray
    solve_times: np.ndarray
    held: bool
    levels_solved: int


def _row_count(value: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 0:
        raise InvalidParameterError(name, value, "an integer >= 0")
    return int(value)


class TaskCascade:
    """Strict-priority (or weighted) QP cascade with one persistent ProxSuite QP per level.

    Args:
        n_x: Size of x.
        task_rows: Rows of each level's objective A_k, one entry per level (0 = highest).
        n_eq_hard: Hard equality rows to reserve.
        n_in_hard: Hard inequality rows to reserve.
        soft_rows: Soft inequality rows of each level (default none).
        mode: ``"strict"`` (one QP per level) or ``"weighted"`` (one QP).
        epsilon: ε of ½ ε ‖x‖², >= 0 (module docstring).
        level_weights: Weights w_k of ``"weighted"`` mode (default 10^(−3k)).
        settings: ProxSuite settings.
        soft_weight: ρ of the slacks.
        relaxation_weight: Penalty weight of the relaxed locks.
        max_events: Events kept in :attr:`events` (the counters keep counting).

    Attributes:
        qps: The ProxSuite QPs, one per level (one in weighted mode); created here, never
            rebuilt.
        problems: The last problem built for each QP (for inspection), or None.
        failures: Number of failed solves and input errors.
        holds: Number of ticks whose solution was held.
        warm_retries: Warm-started solves that stalled and were solved again from a cold
            start (recorded as events, not counted as failures).
        events: The recorded failures (at most ``max_events``).
        last_error: The last :class:`~hrsm.control.qp.errors.QPError` (with the problem).
        n_init, n_update: Calls of ``init`` and ``update`` per QP.
    """

    def __init__(
        self,
        n_x: int,
        task_rows: Sequence[int],
        n_eq_hard: int = 0,
        n_in_hard: int = 0,
        soft_rows: Sequence[int] | None = None,
        mode: str = "strict",
        epsilon: float = DEFAULT_EPSILON,
        level_weights: Sequence[float] | None = None,
        settings: SolverSettings | None = None,
        soft_weight: float = 1.0,
        relaxation_weight: float = 1e4,
        max_events: int = 1000,
    ) -> None:
        self.n_x = _row_count(n_x, "n_x")
        if self.n_x < 1:
            raise InvalidParameterError("n_x", n_x, "an integer >= 1")
        self.task_rows = [_row_count(r, "task_rows") for r in task_rows]
        K = len(self.task_rows)
        if K < 1:
            raise InvalidParameterError("task_rows", task_rows, "at least one level")
        self.soft_rows = (
            [0] * K if soft_rows is None else [_row_count(r, "soft_rows") for r in soft_rows]
        )
        if len(self.soft_rows) != K:
            raise InvalidParameterError("soft_rows", soft_rows, f"{K} entries (one per level)")
        for k, (rows, soft) in enumerate(zip(self.task_rows, self.soft_rows, strict=True)):
            if rows + soft == 0:
                raise InvalidParameterError(f"level {k}", "no rows", "a task or a soft row")
        self.n_eq_hard = _row_count(n_eq_hard, "n_eq_hard")
        self.n_in_hard = _row_count(n_in_hard, "n_in_hard")
        if mode not in ("strict", "weighted"):
            raise InvalidParameterError("mode", mode, "'strict' or 'weighted'")
        self.mode = mode
        self.epsilon = _epsilon(epsilon, n_x)
        weights = [10.0 ** (-3 * k) for k in range(K)] if level_weights is None else level_weights
        self.level_weights = np.asarray(weights, dtype=float)
        if self.level_weights.shape != (K,) or not np.all(self.level_weights > 0.0):
            raise InvalidParameterError("level_weights", weights, f"{K} weights > 0")
        self.settings = SolverSettings() if settings is None else settings
        if not isinstance(self.settings, SolverSettings):
            raise InvalidParameterError("settings", settings, "a SolverSettings")
        self.soft_weight = positive("soft_weight", soft_weight)
        self.relaxation_weight = positive("relaxation_weight", relaxation_weight)
        self.max_events = _row_count(max_events, "max_events")
        self.n_levels = K
        self.dimensions = self._dimensions()
        self.solvers: tuple[LevelSolver, ...] = tuple(
            make_level_solver(nz, n_eq, n_in, self.settings, detect_infeasibility=index == 0)
            for index, (nz, n_eq, n_in, _) in enumerate(self.dimensions)
        )
        self.qps = tuple(solver.handle for solver in self.solvers)
        self.buffers = [
            LevelBuffer(self.n_x, n_eq, n_in, n_soft, index)
            for index, (_, n_eq, n_in, n_soft) in enumerate(self.dimensions)
        ]
        self.problems: list[LevelProblem | None] = [None] * len(self.qps)
        self.n_init = [0] * len(self.qps)
        self.n_update = [0] * len(self.qps)
        self._cold = [False] * len(self.qps)
        self._cold_ticks = [0] * len(self.qps)  # ticks left to solve cold after a stall
        self.failures = 0
        self.holds = 0
        self.warm_retries = 0
        self.events: list[QPEvent] = []
        self.last_error: QPError | None = None
        self._x_held = np.zeros(self.n_x)
        self._x_zero = np.zeros(self.n_x)  # x*_{k-1} at level 0 (not read)
        self._no_rows, self._no_values = np.zeros((0, self.n_x)), np.zeros(0)
        self._epsilon_key: object = None
        self._epsilon_x = np.zeros(self.n_x)
        self._last_status, self._last_iterations, self._last_time = _NOT_RUN, 0, 0.0
        self._unit_buffers = (  # the hard rows' unit rows, written every tick
            _UnitRows(self.n_eq_hard, self.n_x),
            _UnitRows(self.n_in_hard, self.n_x),
        )

    def _epsilon_vector(self) -> np.ndarray:
        """ε per entry of x, (n_x,) (a number spread once, kept while ``epsilon`` is it)."""
        epsilon = self.epsilon
        if np.ndim(epsilon):
            return np.ascontiguousarray(epsilon, dtype=float)
        if epsilon is not self._epsilon_key:
            self._epsilon_x = np.full(self.n_x, float(epsilon))
            self._epsilon_key = epsilon
        return self._epsilon_x

    def _dimensions(self) -> list[tuple[int, int, int, int]]:
        """(nz, n_eq, n_in, n_soft) of each QP."""
        if self.mode == "weighted":
            soft = sum(self.soft_rows)
            return [(self.n_x + soft, self.n_eq_hard, self.n_in_hard + soft, soft)]
        dims = []
        for k in range(self.n_levels):
            soft = self.soft_rows[k]
            n_eq = self.n_eq_hard + sum(self.task_rows[:k])
            n_in = self.n_in_hard + sum(self.soft_rows[: k + 1])
            dims.append((self.n_x + soft, n_eq, n_in, soft))
        return dims

    # ------------------------------------------------------------------ events
    def record(
        self, time: float, level: int, status: int, action: str, error: QPError | None = None
    ) -> None:
        """Count a failure and keep its :class:`QPEvent` (public: the controller uses it)."""
        self.failures += 1
        if error is not None:
            self.last_error = error
        if len(self.events) < self.max_events:
            message = "" if error is None else str(error)
            self.events.append(QPEvent(float(time), level, status_name(status), action, message))

    def record_held(self, time: float, level: int, status: int, error: QPError | None) -> None:
        """Count a tick held before any solve (its inputs could not be built).

        One failure with the event action ``"held"`` (:meth:`record`) and one hold: the caller
        keeps its previous command.
        """
        self.record(time, level, status, "held", error)
        self.holds += 1

    # ------------------------------------------------------------------ solving
    def solve_problem(
        self, index: int, problem: LevelProblem, cold: bool = False
    ) -> tuple[int, int]:
        """Load a built problem into QP ``index`` and solve it: (status code, iterations).

        The first call on a QP sets it up, later ones update it; the solve is warm-started
        from the QP's previous result unless ``cold`` (or the previous solve failed), in which
        case (ProxSuite) the equilibration is recomputed and the solve starts from zero. Used
        by :meth:`solve`; public for tests and post-mortem (the solution is
        ``solvers[index].z``). It records no event.
        """
        if problem[0].shape[0] != self.dimensions[index][0]:
            raise QPDimensionError(
                f"problem for QP {index}", problem[0].shape, f"nz = {self.dimensions[index][0]}"
            )
        cold = cold or self._cold[index] or self._cold_ticks[index] > 0
        if self._cold_ticks[index] > 0:
            self._cold_ticks[index] -= 1
        first = self.n_init[index] == 0
        max_iter = self.settings.max_iter if cold or first else self.settings.max_iter_warm
        status, iterations = self.solvers[index].solve(problem, cold, first, max_iter)
        if first:
            self.n_init[index] += 1
        else:
            self.n_update[index] += 1
        if status == _SOLVED and not np.isfinite(self.solvers[index].z).all():
            status = STATUS_NON_FINITE
        self._cold[index] = status != _SOLVED  # after a failure, the next solve starts cold
        self.problems[index] = problem
        return status, iterations

    def solve(
        self,
        objectives: Sequence[Residual | None],
        equalities: Sequence[Equality] = (),
        inequalities: Sequence[Constraint | Interval] = (),
        soft: Sequence[Constraint | None] | None = None,
        time: float = 0.0,
    ) -> CascadeResult:
        """Solve the cascade; never raises on a numerical failure (module docstring).

        Args:
            objectives: Each level's stacked, weighted residual (A_k, b_k), or None.
            equalities: The hard equalities (the same at every level).
            inequalities: The hard inequalities, one-sided G x ≤ h or two-sided l ≤ C x ≤ u.
            soft: Each level's soft inequalities, or None.
            time: Time of the tick [s], for the events.

        Returns:
            The solution, per-level statuses, residuals and timings.
        """
        K = self.n_levels
        if len(objectives) != K:
            raise InvalidParameterError("objectives", len(objectives), f"{K} (one per level)")
        softs = [None] * K if soft is None else list(soft)
        if len(softs) != K:
            raise InvalidParameterError("soft", len(softs), f"{K} (one per level)")
        status = np.full(K, _NOT_RUN, dtype=int)
        iterations = np.zeros(K, dtype=int)
        times = np.zeros(K)
        start = _time.perf_counter()
        try:  # shapes checked once per tick, not per level
            inputs = _Inputs(
                self.n_x, objectives, equalities, inequalities, softs, self._unit_buffers
            )
        except QPError as error:
            status[0] = STATUS_INPUT_ERROR
            self.record(time, 0, STATUS_INPUT_ERROR, "held", error)
            times[0] = _time.perf_counter() - start
            inputs = None
        if inputs is None:
            x, levels = self._x_held, 0
        elif self.mode == "weighted":
            x, solved = self._solve_weighted(inputs, time)
            status[:] = self._last_status
            iterations[:] = self._last_iterations
            times[:] = self._last_time
            levels = K if solved else 0
        else:
            x, levels = self._solve_strict(inputs, time, status, iterations, times)
        held = levels == 0
        if held:
            self.holds += 1
            x = self._x_held.copy()
            residuals = np.full(K, np.nan)
        else:
            self._x_held = x.copy()
            residuals = self._residuals(x, inputs.objectives, inputs.softs)
        return CascadeResult(x, status, iterations, residuals, times, held, levels)

    def _fill(
        self,
        k: int,
        inputs: _Inputs,
        equalities: Sequence[tuple[np.ndarray, np.ndarray]],
        inequalities: Sequence[_Rows],
        penalties: Sequence[tuple[np.ndarray, np.ndarray]] = (),
        epsilon: float | np.ndarray | None = None,
        buffer: LevelBuffer | None = None,
    ) -> LevelProblem:
        """Level k's problem in its buffer (or ``buffer``), naming a non-finite input."""
        objective = inputs.objectives[k]
        soft = inputs.softs[k]

        def names() -> list[tuple[str, tuple, str]]:
            return _names(equalities, inequalities, penalties, soft, objective)

        return (self.buffers[k] if buffer is None else buffer).fill(
            objective,
            equalities,
            inequalities,
            soft,
            penalties,
            self.epsilon if epsilon is None else epsilon,
            self.soft_weight,
            self.relaxation_weight,
            names,
            normalized=True,
        )

    def _solve_strict(
        self,
        inputs: _Inputs,
        time: float,
        status: np.ndarray,
        iterations: np.ndarray,
        times: np.ndarray,
    ) -> tuple[np.ndarray, int]:
        """Levels 0..K-1 in turn; (x, number of levels solved)."""
        x = None
        locked_A: list[np.ndarray] = []  # objective rows of the solved levels
        locked_soft: list[tuple[np.ndarray, np.ndarray]] = []  # (G_j, h_j + w*_j)
        epsilon = self._epsilon_vector()
        none = (self._no_rows, self._no_values)
        hard_eq_rows = (inputs.E, inputs.e)
        hard_in_rows = (inputs.C, inputs.lower, inputs.upper)
        for k in range(self.n_levels):
            start = _time.perf_counter()
            objective = inputs.objectives[k]
            soft = inputs.softs[k]

            def names(k: int = k, x: np.ndarray | None = x) -> list[tuple[str, tuple, str]]:
                hard_eq, hard_in, locks, soft_locks = _level_rows(inputs, x, locked_A, locked_soft)
                return _names(
                    [*hard_eq, *locks],
                    [*hard_in, *soft_locks],
                    (),
                    inputs.softs[k],
                    inputs.objectives[k],
                )

            try:
                problem = self.buffers[k].fill_level(
                    none if objective is None else objective,
                    hard_eq_rows,
                    hard_in_rows,
                    _stack(locked_A, self._no_rows),
                    (
                        _stack([G for G, _ in locked_soft], self._no_rows),
                        _stack([h for _, h in locked_soft], self._no_values),
                    ),
                    none if soft is None else soft,
                    self._x_zero if x is None else x,
                    x is not None,
                    epsilon,
                    self.soft_weight,
                    names,
                )
            except QPError as error:
                status[k] = STATUS_INPUT_ERROR
                self.record(
                    time, k, STATUS_INPUT_ERROR, "held" if x is None else "truncated", error
                )
                times[k] = _time.perf_counter() - start
                break
            warm = not self._cold[k] and self._cold_ticks[k] == 0 and self.n_init[k] > 0
            code, iters = self.solve_problem(k, problem, cold=False)
            iterations[k] = iters
            if warm and code == _SOLVED and iters > self.settings.slow_warm_iterations:
                self._cold_ticks[k] = self.settings.cold_after_stall  # warm starts hurt here
            if code != _SOLVED and warm:
                # a warm start that stalled: the same problem from a cold start (not a failure)
                self.warm_retries += 1
                if len(self.events) < self.max_events:
                    message = f"warm start stalled after {iters} iterations"
                    self.events.append(
                        QPEvent(float(time), k, status_name(code), "cold retry", message)
                    )
                code, iters = self.solve_problem(k, problem, cold=True)
                iterations[k] += iters
                self._cold_ticks[k] = self.settings.cold_after_stall
            if code != _SOLVED:
                failed = copy_problem(problem)  # the buffer is refilled by the retry
                hard_eq, hard_in, locks, soft_locks = _level_rows(inputs, x, locked_A, locked_soft)
                self.record(
                    time, k, code, "retry", QPSolveError(k, status_name(code), failed, iters)
                )
                retry = self._fill(  # locks relaxed into the cost, more damping
                    k,
                    inputs,
                    hard_eq,
                    [*hard_in, *soft_locks],
                    penalties=locks,
                    epsilon=np.maximum(100.0 * self.epsilon, DEFAULT_EPSILON),
                )
                code, iters = self.solve_problem(k, retry, cold=True)
                iterations[k] += iters
                if code != _SOLVED:
                    status[k] = code
                    action = "held" if x is None else "truncated"
                    error = QPSolveError(k, status_name(code), copy_problem(retry), iters)
                    self.record(time, k, code, action, error)
                    times[k] = _time.perf_counter() - start
                    break
                if len(self.events) < self.max_events:
                    self.events.append(QPEvent(float(time), k, status_name(code), "relaxed", ""))
            status[k] = code
            z = np.array(self.solvers[k].z)
            x = z[: self.n_x]
            times[k] = _time.perf_counter() - start
            if k + 1 == self.n_levels:
                break  # the locks are read by lower levels only
            objective = inputs.objectives[k]
            if objective is not None and objective[0].shape[0]:
                locked_A.append(_unit_rows(objective[0])[0])
            soft_k = inputs.softs[k]
            if soft_k is not None and soft_k[0].shape[0]:
                rows = soft_k[0].shape[0]
                slack = np.maximum(z[self.n_x : self.n_x + rows], 0.0)
                locked_soft.append(_unit_rows(soft_k[0], soft_k[1] + slack))
            times[k] = _time.perf_counter() - start
        levels = int(np.count_nonzero(status == _SOLVED))
        return (self._x_held if x is None else x), levels

    def _solve_weighted(self, inputs: _Inputs, time: float) -> tuple[np.ndarray, bool]:
        """One QP with Σ_k w_k ‖A_k x − b_k‖²; (x, solved)."""
        start = _time.perf_counter()
        self._last_iterations = 0
        rows_A, rows_b, soft_G, soft_h = [], [], [], []
        for weight, objective, soft in zip(
            self.level_weights, inputs.objectives, inputs.softs, strict=True
        ):
            if objective is not None:
                rows_A.append(np.sqrt(weight) * objective[0])
                rows_b.append(np.sqrt(weight) * objective[1])
            if soft is not None:
                soft_G.append(soft[0])
                soft_h.append(soft[1])
        stacked = _Inputs(
            self.n_x,
            [Residual(np.vstack(rows_A), np.concatenate(rows_b)) if rows_A else None],
            (),
            (),
            [Constraint(np.vstack(soft_G), np.concatenate(soft_h)) if soft_G else None],
        )
        try:
            problem = self._fill(0, stacked, inputs.equalities, inputs.inequalities)
        except QPError as error:
            self._last_status = STATUS_INPUT_ERROR
            self._last_time = _time.perf_counter() - start
            self.record(time, 0, STATUS_INPUT_ERROR, "held", error)
            return self._x_held, False
        code, iters = self.solve_problem(0, problem, cold=False)
        self._last_iterations = iters
        if code != _SOLVED:
            failed = QPSolveError(0, status_name(code), copy_problem(problem), iters)
            self.record(time, 0, code, "retry", failed)
            code, iters = self.solve_problem(0, problem, cold=True)
            self._last_iterations += iters
        self._last_status = code
        self._last_time = _time.perf_counter() - start
        if code != _SOLVED:
            failed = QPSolveError(0, status_name(code), copy_problem(problem), iters)
            self.record(time, 0, code, "held", failed)
            return self._x_held, False
        return np.array(self.solvers[0].z)[: self.n_x], True

    def _residuals(
        self,
        x: np.ndarray,
        objectives: Sequence[tuple[np.ndarray, np.ndarray] | None],
        softs: Sequence[tuple[np.ndarray, np.ndarray] | None],
    ) -> np.ndarray:
        """Each level's ‖A_k x − b_k‖ with its soft rows' violation, (K,).

        One compiled call per level (:func:`~hrsm.control.qp.rows_kernel
        .level_residual_kernel`, its numpy form beside it).
        """
        residuals = np.zeros(len(objectives))
        no_rows, no_values = self._no_rows, self._no_values
        for k, (objective, soft) in enumerate(zip(objectives, softs, strict=True)):
            A, b = (no_rows, no_values) if objective is None else objective
            G, h = (no_rows, no_values) if soft is None else soft
            residuals[k] = level_residual_kernel(A, b, G, h, x)
        return residuals


def _stack(blocks: list[np.ndarray], empty: np.ndarray) -> np.ndarray:
    """The blocks stacked along their rows: ``empty`` for none, the block itself for one."""
    if not blocks:
        return empty
    return blocks[0] if len(blocks) == 1 else np.concatenate(blocks)


def _level_rows(
    inputs: _Inputs,
    x: np.ndarray | None,
    locked_A: list[np.ndarray],
    locked_soft: list[tuple[np.ndarray, np.ndarray]],
) -> tuple[list, list, list, list]:
    """A strict level's row blocks as lists (hard eq, hard in, locks, soft locks).

    The array form of what :func:`~hrsm.control.qp.level_kernel.level_fill_kernel` writes:
    at level 0 (x None) the hard rows as posed; below, x*_{k−1} made exactly feasible (its
    tolerance-sized violations are kept). For the relaxed retry and to name a bad input.
    """
    if x is None:
        return list(inputs.equalities), list(inputs.inequalities), [], []
    hard_eq = [(E, E @ x) for E, _ in inputs.equalities]
    hard_in = []
    for C, lower, upper in inputs.inequalities:
        Cx = C @ x
        hard_in.append((C, np.minimum(lower, Cx), np.maximum(upper, Cx)))
    locks = [(M, M @ x) for M in locked_A]
    soft_locks = [
        (G, np.full(bound.shape, -np.inf), np.maximum(bound, G @ x)) for G, bound in locked_soft
    ]
    return hard_eq, hard_in, locks, soft_locks


def _names(
    equalities: Sequence[tuple[np.ndarray, np.ndarray]],
    inequalities: Sequence[_Rows],
    penalties: Sequence[tuple[np.ndarray, np.ndarray]],
    soft: tuple[np.ndarray, np.ndarray] | None,
    objective: tuple[np.ndarray, np.ndarray] | None,
) -> list[tuple[str, tuple, str]]:
    """(name, arrays, kind) of every input of a level, to name a non-finite one."""
    named: list[tuple[str, tuple, str]] = [
        (f"equalities[{i}]", pair, "pair") for i, pair in enumerate(equalities)
    ]
    named += [(f"inequalities[{i}]", rows, "rows") for i, rows in enumerate(inequalities)]
    named += [(f"penalties[{i}]", pair, "pair") for i, pair in enumerate(penalties)]
    if soft is not None:
        named.append(("soft", soft, "upper"))
    if objective is not None:
        named.append(("objective", objective, "pair"))
    return named


class _UnitRows:
    """The hard rows' unit-row buffers of a cascade (reserved sizes), reused every tick.

    ``M`` (rows, n_x), ``first`` and ``second`` (rows,) (e, or l and u) and ``scale`` (rows,):
    :func:`_unit_rows` written in place (the same compiled call and division, no allocation).
    """

    def __init__(self, rows: int, n_x: int) -> None:
        self.M = np.zeros((rows, n_x))
        self.first = np.zeros(rows)
        self.second = np.zeros(rows)
        self.scale = np.ones(rows)

    def write(
        self, blocks: Sequence[tuple[np.ndarray, ...]]
    ) -> list[tuple[np.ndarray, ...]] | None:
        """The blocks as unit rows, one after the other in the buffers (views); None if too many."""
        if sum(block[0].shape[0] for block in blocks) > self.M.shape[0]:
            return None
        out = []
        row = 0
        for M, *vectors in blocks:
            end = row + M.shape[0]
            scale = self.scale[row:end]
            unit_rows_kernel(M, self.M[row:end], scale)
            views = [self.M[row:end]]
            for vector, buffer in zip(vectors, (self.first, self.second), strict=False):
                views.append(np.divide(vector, scale, out=buffer[row:end]))
            out.append(tuple(views))
            row = end
        return out


class _Inputs:
    """One tick's cascade inputs as checked float arrays (shapes checked once per tick).

    The hard rows are made unit rows here, once per tick (every level poses them), into the
    cascade's buffers when given (:class:`_UnitRows`), else into new arrays.
    """

    def __init__(
        self,
        n_x: int,
        objectives: Sequence[Residual | None],
        equalities: Sequence[Equality],
        inequalities: Sequence[Constraint | Interval],
        softs: Sequence[Constraint | None],
        buffers: tuple[_UnitRows, _UnitRows] | None = None,
    ) -> None:
        self.objectives = [
            None if o is None else _shaped(f"objectives[{k}]", o[0], o[1], n_x)
            for k, o in enumerate(objectives)
        ]
        shaped_eq = [_shaped(f"equalities[{i}]", e[0], e[1], n_x) for i, e in enumerate(equalities)]
        shaped_in = [_two_sided(f"inequalities[{i}]", c, n_x) for i, c in enumerate(inequalities)]
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite: named when filled
            unit_eq = None if buffers is None else buffers[0].write(shaped_eq)
            unit_in = None if buffers is None else buffers[1].write(shaped_in)
            self.equalities = (
                [_unit_rows(*pair) for pair in shaped_eq] if unit_eq is None else unit_eq
            )
            self.inequalities = (
                [_unit_rows(*rows) for rows in shaped_in] if unit_in is None else unit_in
            )
        self.softs = [
            None if c is None else _shaped(f"soft[{k}]", c[0], c[1], n_x)
            for k, c in enumerate(softs)
        ]
        # stacked for the level kernel (one block: itself, no copy)
        self.E = _stack([E for E, _ in self.equalities], np.zeros((0, n_x)))
        self.e = _stack([e for _, e in self.equalities], np.zeros(0))
        self.C = _stack([C for C, _, _ in self.inequalities], np.zeros((0, n_x)))
        self.lower = _stack([lower for _, lower, _ in self.inequalities], np.zeros(0))
        self.upper = _stack([upper for _, _, upper in self.inequalities], np.zeros(0))
