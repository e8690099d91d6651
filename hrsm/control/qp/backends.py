"""The level back-ends: their settings, status codes, and one persistent QP per level.

Each level of :class:`~hrsm.control.qp.priority.TaskCascade` owns one :class:`LevelSolver`
of fixed dimensions (nz, n_eq, n_in), created once. :meth:`LevelSolver.solve` loads a
:class:`~hrsm.control.qp.problem.LevelProblem` (min ½ zᵀHz + gᵀz s.t. Az = b, l ≤ Cz ≤ u)
and solves it, warm-started from the previous result unless ``cold``.

* :class:`ProxSuiteLevel` (the default, ``solver = "proxsuite"``): ``proxsuite.proxqp.dense
  .QP``, ``init`` once and ``update`` after, an augmented-Lagrangian method.
* :class:`DaqpLevel` (``solver = "daqp"``, the ``qp-daqp`` extra): ``daqp.Model``, a dual
  active-set method, ``setup`` once and ``update`` after (the previous active set is the warm
  start). The equalities are rows of sense 5; padded (all-zero) equality rows become free
  inequalities, as an active-set method cannot hold a zero row active.

Status codes are ProxSuite's (0 solved, …) for both; DAQP's failures get codes
``DAQP_STATUS_OFFSET - exitflag``; ours are :data:`STATUS_INPUT_ERROR` and
:data:`STATUS_NON_FINITE`. :func:`status_name` names each.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np
import proxsuite

from hrsm.control.qp.problem import LevelProblem
from hrsm.errors import InvalidParameterError
from hrsm.validation import finite, positive

__all__ = [
    "DAQP_STATUS_OFFSET",
    "DENSE_BACKENDS",
    "NOT_RUN",
    "SOLVED",
    "SOLVERS",
    "STATUS_INPUT_ERROR",
    "STATUS_NON_FINITE",
    "DaqpLevel",
    "LevelSolver",
    "ProxSuiteLevel",
    "SolverSettings",
    "make_level_solver",
    "status_name",
]

_PROXQP = proxsuite.proxqp
#: ProxSuite's status of a solved level, and of a level not run this tick.
SOLVED = _PROXQP.QPSolverOutput.PROXQP_SOLVED.value
NOT_RUN = _PROXQP.QPSolverOutput.PROXQP_NOT_RUN.value
#: Status code of a level whose inputs were not finite (ProxSuite's codes are 0..5).
STATUS_INPUT_ERROR = -1
#: Status code of a level whose solution was not finite.
STATUS_NON_FINITE = -2
#: ProxSuite's dense backends by their settings name (:attr:`SolverSettings.dense_backend`).
DENSE_BACKENDS = {
    "primal_dual": _PROXQP.dense.DenseBackend.PrimalDualLDLT,
    "primal": _PROXQP.dense.DenseBackend.PrimalLDLT,
    "automatic": _PROXQP.dense.DenseBackend.Automatic,
}
#: The back-ends by their settings name (:attr:`SolverSettings.solver`).
SOLVERS = ("proxsuite", "daqp")
#: A DAQP failure (exitflag < 1) has status code DAQP_STATUS_OFFSET − exitflag.
DAQP_STATUS_OFFSET = 100
_DAQP_FLAGS = (
    "SOFT_OPTIMAL_OR_NOT_RUN",
    "INFEASIBLE",
    "CYCLING",
    "UNBOUNDED",
    "ITERATION_LIMIT",
    "NONCONVEX",
    "OVERDETERMINED_INITIAL_ACTIVE_SET",
    "SETUP_FAILED",
)
_STATUS_NAMES = {
    member.value: name
    for name, member in vars(_PROXQP.QPSolverOutput).items()
    if name.startswith("PROXQP_")
}
_STATUS_NAMES[STATUS_INPUT_ERROR] = "INPUT_ERROR"
_STATUS_NAMES[STATUS_NON_FINITE] = "NON_FINITE_SOLUTION"
_STATUS_NAMES.update(
    {DAQP_STATUS_OFFSET + flag: f"DAQP_{name}" for flag, name in enumerate(_DAQP_FLAGS)}
)
#: DAQP's sense flags: an equality row (active and immutable), a free inequality row.
_EQUALITY, _INEQUALITY = 5, 0


def status_name(code: int) -> str:
    """The name of a status code (ProxSuite's ``PROXQP_*``, DAQP's ``DAQP_*`` or ours)."""
    return _STATUS_NAMES.get(int(code), f"UNKNOWN({code})")


@dataclass(frozen=True)
class SolverSettings:
    """The level solvers' settings, all passed explicitly (ProxSuite's eps_abs = 1e-3 is lax).

    Attributes:
        solver: The back-end of every level, ``"proxsuite"`` (default) or ``"daqp"`` (the
            ``qp-daqp`` extra). The other settings are ProxSuite's; DAQP reads ``eps_abs`` and
            ``max_iter`` only.
        eps_abs: Absolute tolerance on the primal residual (rows scaled to unit norm, so in
            units of x: rad/s²) and on the dual residual (the cost's gradient). Default 1e-8:
            a level's x is then accurate to about eps_abs / ε = 1e-4 rad/s² in its damped
            directions.
        eps_rel: Relative tolerance. Default 0 (absolute only).
        max_iter: ProxSuite's outer (proximal) iterations per cold solve. Default 200.
        max_iter_warm: Outer iterations of a warm-started solve. Default 100: a warm start
            either converges in a few iterations or, rarely, stalls; a stalled warm solve is
            retried cold.
        cold_after_stall: Control ticks a level is solved cold after its warm start stalled.
            Default 50: stalls come in bursts, where a cold solve takes few iterations.
        slow_warm_iterations: A warm solve that needs more (inner) iterations than this counts
            as a stall for ``cold_after_stall``, though it converged. Default 50.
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
            Default False: the problems change smoothly from tick to tick; a cold retry after
            a failure always recomputes it.
        reset_penalties: At each warm ``update``, restart ProxSuite's augmented-Lagrangian
            penalties μ_eq, μ_in at their defaults while keeping the warm x, y, z. Default
            True: a warm start otherwise inherits μ at its floor (1e-9, 1e-8) tick after
            tick, an ill-conditioned start on which degenerate levels run out of iterations.
        dense_backend: ProxSuite's dense factorisation, ``"primal_dual"`` (an LDLᵀ of the
            KKT matrix with the equality and active inequality rows), ``"primal"`` (an LDLᵀ of
            H + ρI + Aᵀ A / μ_eq + Cᵀ C / μ_in) or ``"automatic"`` (ProxSuite's pick: primal
            when n_in ≫ n, which is every level here). Default ``"primal_dual"``
            (benchmarks/bench_qp.py compares them).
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
        for name in ("eps_primal_inf", "eps_dual_inf", "eps_rel"):
            if finite(f"settings.{name}", getattr(self, name)) < 0.0:
                raise InvalidParameterError(f"settings.{name}", getattr(self, name), ">= 0")
        for name, least in (
            ("max_iter", 1),
            ("max_iter_warm", 1),
            ("max_iter_in", 1),
            ("cold_after_stall", 0),
            ("slow_warm_iterations", 0),
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < least:
                raise InvalidParameterError(f"settings.{name}", value, f"an integer >= {least}")
        for name, allowed in (("solver", SOLVERS), ("dense_backend", DENSE_BACKENDS)):
            if getattr(self, name) not in allowed:
                raise InvalidParameterError(
                    f"settings.{name}", getattr(self, name), " or ".join(map(repr, allowed))
                )


class LevelSolver(ABC):
    """One level's persistent QP (module docstring).

    Args:
        nz: Variables (x and the level's slacks).
        n_eq: Equality rows.
        n_in: Inequality rows.
        settings: The cascade's :class:`SolverSettings`.
        detect_infeasibility: Whether the solver may stop on an infeasibility test (level 0).

    Attributes:
        handle: The underlying solver object (a ProxSuite ``QP``, a ``daqp.Model``).
    """

    name = ""

    def __init__(
        self, nz: int, n_eq: int, n_in: int, settings: SolverSettings, detect_infeasibility: bool
    ) -> None:
        self.nz, self.n_eq, self.n_in = nz, n_eq, n_in
        self.settings = settings
        self.detect_infeasibility = detect_infeasibility
        self.handle: Any = None

    @abstractmethod
    def solve(
        self, problem: LevelProblem, cold: bool, first: bool, max_iter: int
    ) -> tuple[int, int]:
        """Load ``problem`` (set up on the ``first`` call, updated after) and solve it.

        Returns:
            (status code, iterations).
        """

    @property
    @abstractmethod
    def z(self) -> np.ndarray:
        """The last solution z = [x; w], shape (nz,) (a view: copy to keep it)."""


class ProxSuiteLevel(LevelSolver):
    """``proxsuite.proxqp.dense.QP`` with the settings' dense backend (module docstring)."""

    name = "proxsuite"

    def __init__(
        self, nz: int, n_eq: int, n_in: int, settings: SolverSettings, detect_infeasibility: bool
    ) -> None:
        super().__init__(nz, n_eq, n_in, settings, detect_infeasibility)
        # the backend is fixed at construction (SolverSettings.dense_backend)
        qp = self.handle = _PROXQP.dense.QP(
            nz, n_eq, n_in, dense_backend=DENSE_BACKENDS[settings.dense_backend]
        )
        qp.settings.eps_abs = float(settings.eps_abs)
        qp.settings.eps_rel = float(settings.eps_rel)
        qp.settings.max_iter = int(settings.max_iter)
        qp.settings.max_iter_in = int(settings.max_iter_in)
        qp.settings.eps_primal_inf = float(settings.eps_primal_inf) if detect_infeasibility else 0.0
        qp.settings.eps_dual_inf = float(settings.eps_dual_inf) if detect_infeasibility else 0.0
        qp.settings.verbose = bool(settings.verbose)
        qp.settings.initial_guess = _PROXQP.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT

    def solve(
        self, problem: LevelProblem, cold: bool, first: bool, max_iter: int
    ) -> tuple[int, int]:
        """``init`` or ``update``, then ``solve`` (warm unless ``cold``)."""
        qp = self.handle
        H, g, A, b, C, lower, upper = problem[:7]
        A_in = (A, b) if A.shape[0] else (None, None)
        C_in = (C, lower, upper) if C.shape[0] else (None, None, None)
        guess = _PROXQP.InitialGuess
        # Before init/update: ProxSuite's setup, which they run, applies the initial guess (a
        # cold one clears the previous results *and* the penalty parameters μ, ρ there; set
        # only before solve, a failed solve's μ would leak into the next one).
        qp.settings.initial_guess = (
            guess.NO_INITIAL_GUESS if cold else guess.WARM_START_WITH_PREVIOUS_RESULT
        )
        qp.settings.max_iter = int(max_iter)
        if first:
            qp.init(H, g, *A_in, *C_in)
        else:
            settings = self.settings
            refresh = cold or settings.update_preconditioner
            if settings.reset_penalties:
                qp.update(
                    H,
                    g,
                    *A_in,
                    *C_in,
                    update_preconditioner=refresh,
                    mu_eq=qp.settings.default_mu_eq,
                    mu_in=qp.settings.default_mu_in,
                )
            else:
                qp.update(H, g, *A_in, *C_in, update_preconditioner=refresh)
        qp.solve()
        qp.settings.initial_guess = guess.WARM_START_WITH_PREVIOUS_RESULT
        info = qp.results.info
        return int(info.status.value), int(info.iter)

    @property
    def z(self) -> np.ndarray:
        """ProxSuite's ``results.x``."""
        return self.handle.results.x


def _daqp() -> Any:
    try:
        import daqp
    except ImportError:
        raise InvalidParameterError(
            "controller.qp.solver",
            "daqp",
            "an installed solver: DAQP is not installed (pip install 'hrsm[qp-daqp]', "
            "or choose solver = 'proxsuite')",
        ) from None
    if not hasattr(daqp, "Model"):
        raise InvalidParameterError(
            "controller.qp.solver", "daqp", "DAQP >= 0.8.2 (daqp.Model): pip install -U daqp"
        )
    return daqp


class DaqpLevel(LevelSolver):
    """``daqp.Model``: dual active set, warm-started from the previous active set.

    DAQP needs H positive definite; with ε = 0 its automatic proximal regularisation
    (``eps_prox`` < 0, its default) handles a singular H. ``primal_tol`` is the settings'
    ``eps_abs`` (rows are unit-norm, so in the units of x), ``iter_limit`` is 100 × their
    ``max_iter`` (an active-set iteration adds or drops one row).
    """

    name = "daqp"

    def __init__(
        self, nz: int, n_eq: int, n_in: int, settings: SolverSettings, detect_infeasibility: bool
    ) -> None:
        super().__init__(nz, n_eq, n_in, settings, detect_infeasibility)
        daqp = _daqp()
        self.handle = daqp.Model()
        rows = n_eq + n_in
        self._A = np.zeros((rows, nz))
        self._upper = np.zeros(rows)
        self._lower = np.zeros(rows)
        self._sense = np.zeros(rows, dtype=np.intc)
        self._used_eq = np.zeros(n_eq, dtype=bool)
        self._z = np.zeros(nz)
        self._set_up = False

    def _load(self, problem: LevelProblem) -> bool:
        """Fill DAQP's stacked rows; True when the sense flags changed."""
        A, b, C, lower, upper = problem[2:7]
        n_eq = self.n_eq
        self._A[:n_eq] = A
        self._A[n_eq:] = C
        used = np.any(A != 0.0, axis=1)
        self._upper[:n_eq] = np.where(used, b, 1e30)
        self._lower[:n_eq] = np.where(used, b, -1e30)
        self._upper[n_eq:] = upper
        self._lower[n_eq:] = lower
        changed = not np.array_equal(used, self._used_eq)
        if changed or not self._set_up:
            self._used_eq[:] = used
            self._sense[:n_eq] = np.where(used, _EQUALITY, _INEQUALITY)
            self._sense[n_eq:] = _INEQUALITY
            return True
        return False

    def solve(
        self, problem: LevelProblem, cold: bool, first: bool, max_iter: int
    ) -> tuple[int, int]:
        """``setup`` on the first or a cold call (or a new equality pattern), else ``update``."""
        H, g = problem[0], problem[1]
        model = self.handle
        changed = self._load(problem)
        if not self._set_up or cold or changed:
            flag, _ = model.setup(H, g, self._A, self._upper, self._lower, self._sense)
            if flag < 0:
                return DAQP_STATUS_OFFSET + 7, 0
            self._set_up = True
            model.settings = {
                "primal_tol": float(self.settings.eps_abs),
                "iter_limit": 100 * int(max_iter),
            }
        else:
            model.update(H=H, f=g, A=self._A, bupper=self._upper, blower=self._lower)
        x, _, exitflag, info = model.solve()
        iterations = int(info.get("iterations", 0))
        if exitflag >= 1:
            self._z[:] = x
            return SOLVED, iterations
        return DAQP_STATUS_OFFSET - int(exitflag), iterations

    @property
    def z(self) -> np.ndarray:
        """The last solved z."""
        return self._z


def make_level_solver(
    nz: int, n_eq: int, n_in: int, settings: SolverSettings, detect_infeasibility: bool
) -> LevelSolver:
    """The settings' back-end for one level (``settings.solver``)."""
    kind = ProxSuiteLevel if settings.solver == "proxsuite" else DaqpLevel
    return kind(nz, n_eq, n_in, settings, detect_infeasibility)
