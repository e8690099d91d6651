"""The solver back-ends of one cascade level: a persistent QP, loaded and solved every tick.

Each level of :class:`~hrsm.control.qp.cascade.TaskCascade` owns one :class:`LevelSolver`
of fixed dimensions (nz, n_eq, n_in), created once. :meth:`LevelSolver.solve` loads a
:class:`~hrsm.control.qp.cascade.LevelProblem` (min ½ zᵀHz + gᵀz s.t. Az = b, l ≤ Cz ≤ u)
and solves it, warm-started from the previous result unless ``cold``.

* :class:`ProxSuiteLevel` (the default, ``solver = "proxsuite"``): ``proxsuite.proxqp.dense
  .QP``, ``init`` once and ``update`` after, an augmented-Lagrangian method.
* :class:`DaqpLevel` (``solver = "daqp"``, the ``qp-daqp`` extra): ``daqp.Model``, a dual
  active-set method, ``setup`` once and ``update`` after (the previous active set is the warm
  start). The equalities are rows of sense 5; padded (all-zero) equality rows become free
  inequalities, as an active-set method cannot hold a zero row active.

Status codes are ProxSuite's (0 solved, …) for both; DAQP's failures get codes
``DAQP_STATUS_OFFSET - exitflag`` (named ``DAQP_*`` by :func:`~hrsm.control.qp.cascade
.status_name`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any

import numpy as np
import proxsuite

from hrsm.errors import InvalidParameterError

if TYPE_CHECKING:
    from hrsm.control.qp.cascade import LevelProblem, SolverSettings

__all__ = [
    "DAQP_STATUS_NAMES",
    "DAQP_STATUS_OFFSET",
    "DENSE_BACKENDS",
    "SOLVERS",
    "DaqpLevel",
    "LevelSolver",
    "ProxSuiteLevel",
    "make_level_solver",
]

_PROXQP = proxsuite.proxqp
_SOLVED = _PROXQP.QPSolverOutput.PROXQP_SOLVED.value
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
#: DAQP's exit flags (its documentation's names) by status code.
DAQP_STATUS_NAMES = {
    DAQP_STATUS_OFFSET - flag: f"DAQP_{name}"
    for flag, name in (
        (0, "SOFT_OPTIMAL_OR_NOT_RUN"),
        (-1, "INFEASIBLE"),
        (-2, "CYCLING"),
        (-3, "UNBOUNDED"),
        (-4, "ITERATION_LIMIT"),
        (-5, "NONCONVEX"),
        (-6, "OVERDETERMINED_INITIAL_ACTIVE_SET"),
        (-7, "SETUP_FAILED"),
    )
}
#: DAQP's sense flags: an equality row (active and immutable), a free inequality row.
_EQUALITY, _INEQUALITY = 5, 0


class LevelSolver(ABC):
    """One level's persistent QP (module docstring).

    Args:
        nz: Variables (x and the level's slacks).
        n_eq: Equality rows.
        n_in: Inequality rows.
        settings: The cascade's :class:`~hrsm.control.qp.cascade.SolverSettings`.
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
        # the backend is fixed at construction (ProxSuite's Automatic picks PrimalLDLT for
        # n_in >> n, every level here; PrimalDualLDLT measured 4-25x faster: SolverSettings)
        self.handle = _PROXQP.dense.QP(
            nz, n_eq, n_in, dense_backend=DENSE_BACKENDS[settings.dense_backend]
        )
        settings.apply(self.handle, detect_infeasibility)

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
            return _SOLVED, iterations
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
