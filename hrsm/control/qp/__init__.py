"""Strict task-priority QP control (the "[qp]" issue): tasks, limits, cascade, controller.

* :class:`~hrsm.control.state.ControlState` (shared with the paper's controller): M, h,
  Jacobians and drifts at one state; the decision variable x = [v̇ (nv); U_b / 1 kN m (3,
  attitude base)].
* :mod:`~hrsm.control.qp.tasks`: acceleration tasks, each a residual A x − b.
* :mod:`~hrsm.control.qp.force_task`: :class:`ContactForceTask`, eq. (23) along the contact
  normal, with the measured force in the inverse dynamics.
* :mod:`~hrsm.control.qp.object_task`: :class:`ObjectTrajectoryTask`, the virtual
  end-effector carrying the measured object.
* :mod:`~hrsm.control.qp.barrier_pairs`: :class:`CapsulePairs`, the witness pairs of the
  collision barriers.
* :mod:`~hrsm.control.qp.constraints`: hard limits, each ``Constraint(G, h)`` (G x ≤ h) or
  ``Equality(A, b)``, or None; posed two-sided, ``Interval(C, lower, upper)``.
* :mod:`~hrsm.control.qp.problem`: :class:`LevelProblem`, its buffer and its one fill path,
  :func:`build_level` (inspectable problems).
* :mod:`~hrsm.control.qp.backends`: :class:`SolverSettings`, the status codes and the level
  back-ends, ProxSuite (default) and DAQP.
* :mod:`~hrsm.control.qp.priority`: :class:`TaskCascade`, the strict priority loop (one
  persistent, warm-started QP per level) with its retry policy, and weighted mode.
* :mod:`~hrsm.control.qp.controller`: :class:`QPController`, ``compute(measurement)``.
* :mod:`~hrsm.control.qp.errors`: :class:`QPError` and its subclasses.

Adding a task: subclass :class:`Task` in ``tasks.py`` (``compute_error``,
``compute_jacobian``, ``compute_error_rate``, ``n_rows``; optionally ``compute_drift`` and
``compute_feedforward``), export it here, add it to the task list of ``tests/test_qp_tasks.py``.
Adding a limit: subclass :class:`Limit` (``compute`` → ``Constraint``/``Equality``/None,
``max_rows``) in ``constraints.py``.
"""

from hrsm.control.qp.backends import STATUS_INPUT_ERROR, SolverSettings, status_name
from hrsm.control.qp.barrier_pairs import CapsulePairs
from hrsm.control.qp.constraints import (
    AccelerationLimit,
    BaseDynamics,
    Constraint,
    DistanceBarrier,
    Equality,
    Interval,
    Limit,
    SoftConstraint,
    TorqueLimit,
    WitnessPair,
    WitnessRows,
)
from hrsm.control.qp.controller import QPController
from hrsm.control.qp.errors import QPDimensionError, QPError, QPInputError, QPSolveError
from hrsm.control.qp.force_task import ContactForceTask
from hrsm.control.qp.object_task import ObjectTrajectoryTask
from hrsm.control.qp.priority import CascadeResult, QPEvent, TaskCascade
from hrsm.control.qp.problem import INFINITY, LevelProblem, build_level
from hrsm.control.qp.tasks import (
    BaseAttitudeTask,
    JointTrajectoryTask,
    PointTask,
    PostureTask,
    Residual,
    Task,
)
from hrsm.control.state import BASE_TORQUE_UNIT, ControlState

__all__ = [
    "BASE_TORQUE_UNIT",
    "INFINITY",
    "STATUS_INPUT_ERROR",
    "AccelerationLimit",
    "BaseAttitudeTask",
    "BaseDynamics",
    "CapsulePairs",
    "CascadeResult",
    "Constraint",
    "ContactForceTask",
    "ControlState",
    "DistanceBarrier",
    "Equality",
    "Interval",
    "JointTrajectoryTask",
    "LevelProblem",
    "Limit",
    "ObjectTrajectoryTask",
    "PointTask",
    "PostureTask",
    "QPController",
    "QPDimensionError",
    "QPError",
    "QPEvent",
    "QPInputError",
    "QPSolveError",
    "Residual",
    "SoftConstraint",
    "SolverSettings",
    "Task",
    "TaskCascade",
    "TorqueLimit",
    "WitnessPair",
    "WitnessRows",
    "build_level",
    "status_name",
]
