"""The task-priority QP controller for :class:`hrsm.sim.Simulator`.

Each control period :meth:`QPController.compute`:

1. updates its :class:`~hrsm.control.state.ControlState` from the measurement (M, h,
   placements, Jacobians and drifts; the tasks read sensors through ``state.measurement``);
2. evaluates each level's tasks (rows scaled by √weight, stacked), then the hard limits (the
   base dynamics for the attitude base, the torque limit, and the given ``constraints``),
   which read τ_c, the state's generalised force of the measured contacts (the sum of the
   members' ``contact_torque(state)``, e.g.
   :class:`~hrsm.control.qp.force_task.ContactForceTask` once in contact);
3. solves the :class:`~hrsm.control.qp.priority.TaskCascade` for x* = [v̇*; U_b* / 1 kN m];
4. maps it to torques by the inverse dynamics with the measured contact forces,
   τ = M v̇* + h − τ_c: the joint rows give Γ_M, the base rows U_b (equal to U_b* through the
   base-dynamics equality). Contacts no sensor measures are not in τ_c.

Signals: besides the solver's (:meth:`QPController.signals`), every task with a ``name`` and a
``signals()`` method adds its own, e.g. ``reference_q`` of a whole-arm joint trajectory task,
``<name>_force_desired`` of a force task, ``object_reference`` of the object task.

Failures never raise from :meth:`QPController.compute` (a wrong measurement *shape* does: it is
a wiring error). A non-finite input, an unsolved level or an evaluation error is recorded in
the cascade's counters and events; when no level could be solved the previous command is held
(zero torques before the first success).
"""

from __future__ import annotations

import itertools
import time as _time
from collections.abc import Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from hrsm.control.qp.backends import STATUS_INPUT_ERROR, SolverSettings
from hrsm.control.qp.block_kernel import NO_SCALE, copy_interval_kernel, copy_rows_kernel
from hrsm.control.qp.constraints import (
    BaseDynamics,
    Constraint,
    Equality,
    Interval,
    Limit,
    SoftConstraint,
    TorqueLimit,
)
from hrsm.control.qp.errors import QPDimensionError, QPInputError
from hrsm.control.qp.priority import CascadeResult, TaskCascade
from hrsm.control.qp.problem import DEFAULT_EPSILON
from hrsm.control.qp.tasks import Residual, Task
from hrsm.control.state import ControlState
from hrsm.errors import HrsmError, InvalidParameterError, InvalidStateError
from hrsm.interface import Command, Measurement
from hrsm.model.robot import Robot

__all__ = ["QPController"]

LevelMember = Task | SoftConstraint


def _finite(level: int, name: str, array: np.ndarray, upper_bound: bool = False) -> None:
    bad = np.isnan(array) | (array == -np.inf) if upper_bound else ~np.isfinite(array)
    if bad.any():
        rows = np.flatnonzero(bad.reshape(array.shape[0], -1).any(axis=1))[:8].tolist()
        raise QPInputError(level, name, rows)


def _floats(array: object) -> np.ndarray:
    """``array`` itself when it is a float64 ndarray (the usual case), else a converted copy."""
    if type(array) is np.ndarray and array.dtype == np.float64:
        return array
    return np.asarray(array, dtype=float)


def _vector(values: object, m: int, limit: Limit) -> np.ndarray:
    """A limit's right-hand side as (m,) floats (a scalar is spread, as a slice assignment did)."""
    vector = _floats(values)
    if vector.shape != (m,):
        try:
            vector = np.ascontiguousarray(np.broadcast_to(vector, (m,)))
        except ValueError:
            raise QPDimensionError(f"{limit!r} right-hand side", vector.shape, f"({m},)") from None
    return vector


class _LevelBlock:
    """One level's rows, preallocated, and the views the cascade is given.

    The task rows A (m, nx) and b (m,) are views of one flat array, ``task_views`` each
    task's rows of them; ``scales`` holds each task's √weight (taken at construction, when
    :class:`Task` checked it); the soft rows G, h have their reserved size and
    ``soft_views[r]`` is the :class:`Constraint` of their first r rows.
    """

    def __init__(self, level: Sequence[LevelMember], nx: int) -> None:
        self.tasks = [m for m in level if isinstance(m, Task)]
        self.softs = [m for m in level if isinstance(m, SoftConstraint)]
        self.scales = [np.ascontiguousarray(np.sqrt(m.weight), dtype=float) for m in self.tasks]
        rows = sum(m.n_rows for m in self.tasks)
        self.task_flat = np.zeros(rows * nx + rows)
        self.A = self.task_flat[: rows * nx].reshape(rows, nx)
        self.b = self.task_flat[rows * nx :]
        soft_rows = sum(m.max_rows for m in self.softs)
        self.G = np.zeros((soft_rows, nx))
        self.h = np.zeros(soft_rows)
        starts = np.cumsum([0] + [m.n_rows for m in self.tasks])
        self.task_views = [
            (self.A[start:end], self.b[start:end])
            for start, end in itertools.pairwise(starts.tolist())
        ]
        self.objective = Residual(self.A, self.b) if self.tasks else None
        self.soft_views = [Constraint(self.G[:r], self.h[:r]) for r in range(soft_rows + 1)]


class _HardBlock:
    """The hard limits' rows, preallocated: equalities E x = e, intervals l ≤ C x ≤ u.

    ``equality_views[r]`` and ``interval_views[r]`` are the first r rows as the cascade's
    :class:`Equality` and :class:`Interval` (built once).
    """

    def __init__(self, nx: int, n_eq: int, n_in: int) -> None:
        self.E = np.zeros((n_eq, nx))
        self.e = np.zeros(n_eq)
        self.C = np.zeros((n_in, nx))
        self.lower = np.zeros(n_in)
        self.upper = np.zeros(n_in)
        self.equality_views = [Equality(self.E[:r], self.e[:r]) for r in range(n_eq + 1)]
        self.interval_views = [
            Interval(self.C[:r], self.lower[:r], self.upper[:r]) for r in range(n_in + 1)
        ]


class QPController:
    """``compute(measurement) -> Command`` by a strict task-priority QP cascade.

    Args:
        robot: The arm (its model; its ``data`` is left untouched).
        levels: The priority levels, highest first; each a list of :class:`Task` and
            :class:`~hrsm.control.qp.constraints.SoftConstraint`.
        constraints: Hard limits besides the torque limit and the base dynamics (e.g.
            :class:`~hrsm.control.qp.constraints.AccelerationLimit`,
            :class:`~hrsm.control.qp.constraints.DistanceBarrier`).
        torque_limit: |τ| bound of the joints [N m], scalar or (n_links,); None for the arm's
            ``joint_torque_limit`` (the simulator's default saturation); inf for none.
        base_torque_limit: |U_b| bound per base axis [N m] (attitude base); default 50, the
            simulator's default; None for none.
        mode: ``"strict"`` or ``"weighted"`` (:class:`TaskCascade`).
        epsilon: ε of the cascade's ½ ε ‖x‖² (U_b in kN m: see :mod:`hrsm.control.state`).
        level_weights: Weights of ``"weighted"`` mode.
        settings: ProxSuite settings.

    Attributes:
        state: The :class:`ControlState` of the last tick.
        cascade: The :class:`TaskCascade`.
        limits: The hard limits, in order.
        last_result: The :class:`~hrsm.control.qp.priority.CascadeResult` of the last tick.
    """

    def __init__(
        self,
        robot: Robot,
        levels: Sequence[Sequence[LevelMember]],
        constraints: Sequence[Limit] = (),
        torque_limit: npt.ArrayLike | None = None,
        base_torque_limit: npt.ArrayLike | None = 50.0,
        *,
        mode: str = "strict",
        epsilon: float = DEFAULT_EPSILON,
        level_weights: Sequence[float] | None = None,
        settings: SolverSettings | None = None,
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidParameterError("robot", type(robot).__name__, "an hrsm Robot")
        self.robot = robot
        self.levels = [list(level) for level in levels]
        if not self.levels:
            raise InvalidParameterError("levels", levels, "at least one level")
        for k, level in enumerate(self.levels):
            if not level:
                raise InvalidParameterError(f"levels[{k}]", level, "at least one task")
            for member in level:
                if not isinstance(member, Task | SoftConstraint):
                    raise InvalidParameterError(
                        f"levels[{k}]", type(member).__name__, "Task or SoftConstraint objects"
                    )
        limit = robot.arm.joint_torque_limit if torque_limit is None else torque_limit
        self.limits: list[Limit] = [
            BaseDynamics(robot),
            TorqueLimit(robot, limit, base_torque_limit),
        ]
        for index, extra in enumerate(constraints):
            if not isinstance(extra, Limit):
                raise InvalidParameterError(f"constraints[{index}]", extra, "a Limit")
            self.limits.append(extra)
        members = [m for level in self.levels for m in level]
        self.state = ControlState(
            robot,
            [m.contact_torque for m in members if callable(getattr(m, "contact_torque", None))],
        )
        self.cascade = TaskCascade(
            self.state.nx,
            [sum(m.n_rows for m in level if isinstance(m, Task)) for level in self.levels],
            n_eq_hard=sum(c.max_rows for c in self.limits if c.is_equality),
            n_in_hard=sum(c.interval_rows for c in self.limits if not c.is_equality),
            soft_rows=[
                sum(m.max_rows for m in level if isinstance(m, SoftConstraint))
                for level in self.levels
            ],
            mode=mode,
            epsilon=epsilon,
            level_weights=level_weights,
            settings=settings,
        )
        self._blocks = [_LevelBlock(level, self.state.nx) for level in self.levels]
        self._hard = _HardBlock(
            self.state.nx,
            self.cascade.n_eq_hard,
            self.cascade.n_in_hard,
        )
        self._objectives = [block.objective for block in self._blocks]
        self._softs: list[Constraint | None] = [None] * len(self._blocks)
        self._joint_v = robot.joint_v_indices.copy()
        self._attitude = self.state.n_base == 3
        self._task_signals = [
            m for m in members if getattr(m, "name", "") and callable(getattr(m, "signals", None))
        ]
        self._held = Command(np.zeros(robot.n_links), np.zeros(3))
        self.last_result: CascadeResult | None = None
        K = len(self.levels)
        self._signals: dict[str, Any] = {
            "qp_residual": np.zeros(K),
            "qp_status": np.zeros(K, dtype=int),
            "qp_iterations": np.zeros(K, dtype=int),
            "qp_failures": 0,
            "qp_held": False,
            "qp_solve_time": 0.0,
        }
        self._evaluate(self.state)  # shapes checked once, at the neutral state

    def _evaluate(
        self, state: ControlState
    ) -> tuple[list[Residual | None], list[Equality], list[Interval], list[Constraint | None]]:
        """Hard rows and level rows at ``state`` (raises QPInputError / QPDimensionError).

        Every member's rows are written into the level's preallocated block and checked in
        the same compiled pass (:mod:`~hrsm.control.qp.block_kernel`: scaled by the √weight
        taken at construction, soft and hard rows copied); only a failed check goes back to
        the array forms to name the member and its rows.
        """
        nx = state.nx
        objectives = self._objectives
        softs = self._softs
        for k, block in enumerate(self._blocks):
            bad = None
            for member, scale, (out_A, out_b) in zip(
                block.tasks, block.scales, block.task_views, strict=True
            ):
                A, b = member.compute_residual(state)
                A, b = _floats(A), _floats(b)
                m = member.n_rows
                if A.shape != (m, nx) or b.shape != (m,):
                    raise QPDimensionError(
                        f"{member!r} residual", (A.shape, b.shape), f"({m}, {nx})"
                    )
                if not copy_rows_kernel(A, b, scale, out_A, out_b, False) and bad is None:
                    bad = (member, out_A, out_b)  # named once the level's rows are written
            if bad is not None:
                member, out_A, out_b = bad
                _finite(k, f"{member!r}.A", out_A)
                _finite(k, f"{member!r}.b", out_b)
            row = 0
            for member in block.softs:
                rows = member.compute(state)
                if rows is None:
                    continue
                G, h = _floats(rows[0]), _floats(rows[1])
                m = G.shape[0] if G.ndim == 2 else -1
                if m < 0 or G.shape[1] != nx or m > member.max_rows or h.shape != (m,):
                    raise QPDimensionError(
                        f"{member!r}.G", G.shape, f"(<= {member.max_rows}, {nx})"
                    )
                end = row + m
                if not copy_rows_kernel(G, h, NO_SCALE, block.G[row:end], block.h[row:end], True):
                    _finite(k, f"{member!r}.G", block.G[row:end])
                    _finite(k, f"{member!r}.h", block.h[row:end], upper_bound=True)
                row = end
            softs[k] = block.soft_views[row] if row else None
        if not np.isfinite(state.contact_torque).all():
            _finite(-1, "contact_torque", state.contact_torque[:, None])
        hard = self._hard
        row_eq = row_in = 0
        valid = True
        for limit in self.limits:
            rows = limit.two_sided(state)
            if rows is None:
                continue
            first = _floats(rows[0])
            equality = isinstance(rows, Equality)
            size = limit.max_rows if equality else limit.interval_rows
            m = first.shape[0] if first.ndim == 2 else -1
            if m < 0 or first.shape[1] != nx or m > size:
                raise QPDimensionError(f"{limit!r} rows", first.shape, f"(<= {size}, {nx})")
            if equality:
                end = row_eq + m
                valid &= copy_rows_kernel(
                    first,
                    _vector(rows.b, m, limit),
                    NO_SCALE,
                    hard.E[row_eq:end],
                    hard.e[row_eq:end],
                    False,
                )
                row_eq = end
            else:
                end = row_in + m
                valid &= copy_interval_kernel(
                    Interval(first, _vector(rows.lower, m, limit), _vector(rows.upper, m, limit)),
                    Interval(hard.C[row_in:end], hard.lower[row_in:end], hard.upper[row_in:end]),
                )
                row_in = end
        if not valid:  # find the limit to name
            self._name_bad_limit(state)
        equalities = [hard.equality_views[row_eq]] if row_eq else []
        inequalities = [hard.interval_views[row_in]] if row_in else []
        return objectives, equalities, inequalities, softs

    def _name_bad_limit(self, state: ControlState) -> None:
        """Raise the QPInputError naming the limit whose rows are not valid."""
        for limit in self.limits:
            rows = limit.two_sided(state)
            if rows is None:
                continue
            if isinstance(rows, Equality):
                _finite(-1, f"{limit!r}.A", np.asarray(rows.A, dtype=float))
                _finite(-1, f"{limit!r}.b", np.asarray(rows.b, dtype=float))
            else:
                _finite(-1, f"{limit!r}.G", np.asarray(rows.C, dtype=float))
                _finite(-1, f"{limit!r}.h", np.asarray(rows.upper, dtype=float), True)
                _finite(-1, f"{limit!r}.lower", -np.asarray(rows.lower, dtype=float), True)
        raise QPInputError(-1, "hard constraints", allowed="finite values")

    def compute(self, measurement: Measurement) -> Command:
        """Torques of the cascade's solution at the measured state (module docstring)."""
        robot = self.robot
        q = np.asarray(measurement.arm_q, dtype=float)
        v = np.asarray(measurement.arm_v, dtype=float)
        if q.shape != (robot.nq,) or v.shape != (robot.nv,):
            raise InvalidStateError(
                "measurement.arm_q/arm_v", (q.shape, v.shape), f"({robot.nq},), ({robot.nv},)"
            )
        t = float(measurement.time)
        start = _time.perf_counter()
        cascade = self.cascade
        K = len(self.levels)
        try:
            with np.errstate(invalid="ignore", over="ignore"):  # a NaN state is checked below
                self.state.update(measurement)
                objectives, equalities, inequalities, softs = self._evaluate(self.state)
        except (HrsmError, ArithmeticError, ValueError, RuntimeError) as error:
            level = error.level if isinstance(error, QPInputError) else -1
            wrapped = error if isinstance(error, QPInputError) else QPInputError(level, str(error))
            cascade.record_held(t, level, STATUS_INPUT_ERROR, wrapped)
            status = np.full(K, STATUS_INPUT_ERROR, dtype=int)
            self._update_signals(status, np.zeros(K, dtype=int), np.full(K, np.nan), True, start)
            self.last_result = None
            return self._held
        result = cascade.solve(objectives, equalities, inequalities, softs, time=t)
        self.last_result = result
        command = self._held
        if not result.held:
            state = self.state
            tau = state.M @ result.x[: state.nv] + state.h - state.contact_torque
            joint = tau[self._joint_v]
            base = tau[:3].copy() if self._attitude else np.zeros(3)
            if np.isfinite(joint).all() and np.isfinite(base).all():
                command = Command(joint, base)
                self._held = command
        self._update_signals(result.status, result.iterations, result.residuals, result.held, start)
        return command

    def _update_signals(
        self,
        status: np.ndarray,
        iterations: np.ndarray,
        residuals: np.ndarray,
        held: bool,
        start: float,
    ) -> None:
        signals = self._signals
        signals["qp_residual"] = np.asarray(residuals, dtype=float).copy()
        signals["qp_status"] = np.asarray(status, dtype=int).copy()
        signals["qp_iterations"] = np.asarray(iterations, dtype=int).copy()
        signals["qp_failures"] = self.cascade.failures
        signals["qp_held"] = bool(held)
        signals["qp_solve_time"] = _time.perf_counter() - start

    def signals(self) -> dict[str, Any]:
        """Values of fixed shape to log (copies).

        ``qp_residual`` (K,): ‖A_k x − b_k‖ per level (NaN when held); ``qp_status`` (K,):
        status codes (0 solved, 5 not run, −1 input error; :func:`~hrsm.control.qp.priority
        .status_name`); ``qp_iterations`` (K,); ``qp_failures``: failures so far;
        ``qp_held``: the command was held; ``qp_solve_time``: this tick's wall time [s].
        """
        values = dict(self._signals)
        for task in self._task_signals:
            values.update(task.signals())
        return {
            key: value.copy() if isinstance(value, np.ndarray) else value
            for key, value in values.items()
        }

    def summary(self) -> dict[str, Any]:
        """The cascade's counters and first events, for ``metrics.json`` (like a solver's stats).

        ``failures``: failed level solves and input errors; ``holds``: ticks whose command was
        held; ``warm_retries``: stalled warm starts solved again cold; ``events``: the first 20
        recorded :class:`~hrsm.control.qp.priority.QPEvent` as dicts.
        """
        cascade = self.cascade
        return {
            "failures": int(cascade.failures),
            "holds": int(cascade.holds),
            "warm_retries": int(cascade.warm_retries),
            "events": [event._asdict() for event in cascade.events[:20]],
        }

    def reset(self) -> None:
        """Forget the held command and the tasks' latches (the QPs and counters are kept)."""
        self._held = Command(np.zeros(self.robot.n_links), np.zeros(3))
        self.last_result = None
        for level in self.levels:
            for member in level:
                if callable(getattr(member, "reset", None)):
                    member.reset()
