"""Strict task priority as a cascade of level QPs, with its retry policy; weighted mode.

Level k (0 = highest) is the QP of :mod:`hrsm.control.qp.problem`, locked to x*_{k−1} (which
satisfies every lock above it; at k ≥ 1 the hard rows are also taken through it), so a level
cannot change what the levels above achieved. Each level's QP
(:class:`~hrsm.control.qp.backends.LevelSolver`, ProxSuite or DAQP) is created at the first
tick and warm-started from the previous tick's result.

Failures never raise from :meth:`TaskCascade.solve`: non-finite input is a
:class:`~hrsm.control.qp.errors.QPInputError`; a stalled warm start is re-solved cold (and
the level solved cold for ``cold_after_stall`` ticks, counted in
:attr:`TaskCascade.warm_retries`); an unsolved level is re-solved with its locks relaxed into
the objective; if still unsolved the cascade keeps the level above's solution (at level 0, or
with no level solved, the previous solution is *held*). Each failure is counted
(:attr:`TaskCascade.failures`) and recorded as a :class:`QPEvent`.

``mode="weighted"`` solves one QP, Σ_k w_k ‖A_k x − b_k‖² with the hard constraints (soft
priority, ``level_weights`` default 10^(−3k)); its H is ill-conditioned by those weights.
After the solve each level's residual ‖A_k x − b_k‖ (with its soft rows' violation) is one
compiled call (:func:`~hrsm.control.qp.level_kernel.level_residual_kernel`).
"""

from __future__ import annotations

import time as _time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from hrsm.control.qp.backends import (
    NOT_RUN,
    SOLVED,
    STATUS_INPUT_ERROR,
    STATUS_NON_FINITE,
    LevelSolver,
    SolverSettings,
    make_level_solver,
    status_name,
)
from hrsm.control.qp.constraints import Constraint, Equality, Interval
from hrsm.control.qp.errors import QPDimensionError, QPError, QPSolveError
from hrsm.control.qp.level_kernel import level_residual_kernel, unit_rows_kernel
from hrsm.control.qp.problem import (
    DEFAULT_EPSILON,
    LevelBuffer,
    LevelProblem,
    LevelRows,
    copy_problem,
    epsilon_of,
    level_names,
    shaped,
    stack,
    two_sided,
    unit_rows,
)
from hrsm.control.qp.tasks import Residual
from hrsm.errors import InvalidParameterError
from hrsm.validation import positive

__all__ = ["CascadeResult", "QPEvent", "TaskCascade"]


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
        *,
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
        self.epsilon = epsilon_of(epsilon, n_x)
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
        self._no_rows, self._no_values = np.zeros((0, self.n_x)), np.zeros(0)
        self._epsilon_x = np.ascontiguousarray(np.broadcast_to(self.epsilon, (self.n_x,)))
        self._last_status, self._last_iterations, self._last_time = NOT_RUN, 0, 0.0
        self._unit_buffers = (  # the hard rows' unit rows, written every tick
            _UnitRows(self.n_eq_hard, self.n_x, "hard equality rows"),
            _UnitRows(self.n_in_hard, self.n_x, "hard inequality rows"),
        )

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
        """Count a tick held before any solve (its inputs could not be built): a failure, a hold."""
        self.record(time, level, status, "held", error)
        self.holds += 1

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
        if status == SOLVED and not np.isfinite(self.solvers[index].z).all():
            status = STATUS_NON_FINITE
        self._cold[index] = status != SOLVED  # after a failure, the next solve starts cold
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
        status = np.full(K, NOT_RUN, dtype=int)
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
        epsilon = self._epsilon_x
        no_rows, no_values = self._no_rows, self._no_values
        hard = LevelRows(
            no_rows, no_values, inputs.E, inputs.e, inputs.C, inputs.lower, inputs.upper
        )
        for k in range(self.n_levels):
            start = _time.perf_counter()
            A_k, b_k = inputs.objectives[k] or (no_rows, no_values)
            G_k, h_k = inputs.softs[k] or (no_rows, no_values)
            rows = hard._replace(
                A=A_k,
                b=b_k,
                L=stack(locked_A, no_rows),
                G_s=stack([G for G, _ in locked_soft], no_rows),
                h_s=stack([h for _, h in locked_soft], no_values),
                G_k=G_k,
                h_k=h_k,
            )

            def names(rows: LevelRows = rows, x: np.ndarray | None = x) -> list:
                return _strict_names(rows, x)

            try:
                problem = self.buffers[k].fill(rows, epsilon, self.soft_weight, names, x=x)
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
            if warm and code == SOLVED and iters > self.settings.slow_warm_iterations:
                self._cold_ticks[k] = self.settings.cold_after_stall  # warm starts hurt here
            if code != SOLVED and warm:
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
            if code != SOLVED:
                failed = copy_problem(problem)  # the buffer is refilled by the retry
                self.record(
                    time, k, code, "retry", QPSolveError(k, status_name(code), failed, iters)
                )
                retry = self.buffers[k].fill(  # locks relaxed into the cost, more damping
                    rows._replace(L=no_rows),
                    np.maximum(100.0 * epsilon, DEFAULT_EPSILON),
                    self.soft_weight,
                    names,
                    x=x,
                    penalties=[(M, M @ x) for M in locked_A],
                    penalty_weight=self.relaxation_weight,
                )
                code, iters = self.solve_problem(k, retry, cold=True)
                iterations[k] += iters
                if code != SOLVED:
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
                locked_A.append(unit_rows(objective[0])[0])
            soft_k = inputs.softs[k]
            if soft_k is not None and soft_k[0].shape[0]:
                rows = soft_k[0].shape[0]
                slack = np.maximum(z[self.n_x : self.n_x + rows], 0.0)
                locked_soft.append(unit_rows(soft_k[0], soft_k[1] + slack))
            times[k] = _time.perf_counter() - start
        levels = int(np.count_nonzero(status == SOLVED))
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
        no_rows, no_values = self._no_rows, self._no_values
        rows = LevelRows(
            np.vstack(rows_A) if rows_A else no_rows,
            np.concatenate(rows_b) if rows_A else no_values,
            inputs.E,
            inputs.e,
            inputs.C,
            inputs.lower,
            inputs.upper,
            G_k=np.vstack(soft_G) if soft_G else no_rows,
            h_k=np.concatenate(soft_h) if soft_G else no_values,
        )

        def names() -> list[tuple[str, tuple, str]]:
            objective = (rows.A, rows.b) if rows_A else None
            soft = (rows.G_k, rows.h_k) if soft_G else None
            return level_names(inputs.equalities, inputs.inequalities, soft, objective)

        try:
            problem = self.buffers[0].fill(rows, self._epsilon_x, self.soft_weight, names)
        except QPError as error:
            self._last_status = STATUS_INPUT_ERROR
            self._last_time = _time.perf_counter() - start
            self.record(time, 0, STATUS_INPUT_ERROR, "held", error)
            return self._x_held, False
        code, iters = self.solve_problem(0, problem, cold=False)
        self._last_iterations = iters
        if code != SOLVED:
            failed = QPSolveError(0, status_name(code), copy_problem(problem), iters)
            self.record(time, 0, code, "retry", failed)
            code, iters = self.solve_problem(0, problem, cold=True)
            self._last_iterations += iters
        self._last_status = code
        self._last_time = _time.perf_counter() - start
        if code != SOLVED:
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


def _strict_names(rows: LevelRows, x: np.ndarray | None) -> list[tuple[str, tuple, str]]:
    """:func:`~hrsm.control.qp.problem.level_names` of a strict level's blocks as posed.

    At level 0 (x None) the hard rows as given; below, the hard rows, the locks and the
    locked soft rows through x*_{k−1}. To name a non-finite input.
    """
    E, e, C, lower, upper = rows.E, rows.e, rows.C, rows.lower, rows.upper
    locks: list = []
    soft_locks: list = []
    if x is not None:
        e, c_x = E @ x, C @ x
        lower, upper = np.minimum(lower, c_x), np.maximum(upper, c_x)
        locks = [(rows.L, rows.L @ x)]
        bound = np.maximum(rows.h_s, rows.G_s @ x)
        soft_locks = [(rows.G_s, np.full(bound.shape, -np.inf), bound)]
    soft = (rows.G_k, rows.h_k) if rows.G_k.shape[0] else None
    equalities, inequalities = [(E, e), *locks], [(C, lower, upper), *soft_locks]
    return level_names(equalities, inequalities, soft, (rows.A, rows.b))


class _UnitRows:
    """The hard rows' unit-row buffers of a cascade (reserved sizes), reused every tick.

    ``M`` (rows, n_x), ``first`` and ``second`` (rows,) (e, or l and u) and ``scale`` (rows,):
    :func:`~hrsm.control.qp.problem.unit_rows` written in place (no allocation).
    """

    def __init__(self, rows: int, n_x: int, what: str) -> None:
        self.M = np.zeros((rows, n_x))
        self.first = np.zeros(rows)
        self.second = np.zeros(rows)
        self.scale = np.ones(rows)
        self.what = what

    def write(self, blocks: Sequence[tuple[np.ndarray, ...]]) -> list[tuple[np.ndarray, ...]]:
        """The blocks as unit rows, one after the other in the buffers (views)."""
        rows = sum(block[0].shape[0] for block in blocks)
        if rows > self.M.shape[0]:
            raise QPDimensionError(self.what, rows, f"at most {self.M.shape[0]} (reserved)")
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

    def stacked(self, blocks: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
        """The written blocks as one block (views of the buffers)."""
        rows = sum(block[0].shape[0] for block in blocks)
        return (self.M[:rows], self.first[:rows], self.second[:rows])


class _Inputs:
    """One tick's cascade inputs as checked float arrays (shapes checked once per tick).

    The hard rows are made unit rows here, once per tick (every level poses them), into the
    cascade's buffers (:class:`_UnitRows`), and stacked there for the level kernel.
    """

    def __init__(
        self,
        n_x: int,
        objectives: Sequence[Residual | None],
        equalities: Sequence[Equality],
        inequalities: Sequence[Constraint | Interval],
        softs: Sequence[Constraint | None],
        buffers: tuple[_UnitRows, _UnitRows],
    ) -> None:
        self.objectives = [
            None if o is None else shaped(f"objectives[{k}]", o[0], o[1], n_x)
            for k, o in enumerate(objectives)
        ]
        shaped_eq = [shaped(f"equalities[{i}]", e[0], e[1], n_x) for i, e in enumerate(equalities)]
        shaped_in = [two_sided(f"inequalities[{i}]", c, n_x) for i, c in enumerate(inequalities)]
        with np.errstate(invalid="ignore", over="ignore"):  # non-finite: named when filled
            self.equalities = buffers[0].write(shaped_eq)
            self.inequalities = buffers[1].write(shaped_in)
        self.softs = [
            None if c is None else shaped(f"soft[{k}]", c[0], c[1], n_x)
            for k, c in enumerate(softs)
        ]
        self.E, self.e, _ = buffers[0].stacked(self.equalities)
        self.C, self.lower, self.upper = buffers[1].stacked(self.inequalities)
