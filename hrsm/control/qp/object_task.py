"""The object task: the gripping links carry the measured object along a planned line.

The paper moves a grasped object through its virtual end-effector (eqs. 35-55): the links
wound around it act as one body, and the object follows them. Here the controlled point is
the *virtual end-effector* c(q), the mean of the axis midpoints of the gripping links, and the
error is the object's, measured:

    J_c v̇ + J̇_c v = p̈_d + K_p (p_d − p_obj) + K_d (ṗ_d − ṗ_obj)

with J_c the mean of the midpoints' point Jacobians. While the grip holds, c̈ ≈ p̈_obj, so
this is a PD on the object's position acting through the arm.

Reference. A straight line of eq. (36) with quintic timing over [t0, t1]: from the object's
measured position at the moment the task starts (latched, so there is no step at the start)
to ``goal``. The task starts at ``start_time`` (default t0); before it, its rows are zero (the
grip is being closed and the object is not held yet).

Axes: ``axes`` picks the controlled world axes (the paper's motion subspaces; scenario 2
controls x and y, the axis z along the object's axis being constrained by the wrap).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hrsm.control.qp.point_kernel import jacobian_rates, mean_point_kinematics_kernel
from hrsm.control.qp.tasks import Residual, Task
from hrsm.control.state import ControlState
from hrsm.control.trajectory import CartesianLine, Reference
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import quaternion_to_matrix
from hrsm.model.robot import Robot
from hrsm.validation import finite, vector3

__all__ = ["ObjectTrajectoryTask"]


class ObjectTrajectoryTask(Task):
    """The virtual end-effector carries the measured object along a line (module docstring).

    Args:
        robot: The arm.
        links: The gripping links (1-based), e.g. 15-24 in scenario 2.
        goal: Final object position p_f [m], shape (3,).
        t0: Start of the motion [s].
        t1: End of the motion [s], > t0.
        start_time: When the task starts [s] (default t0).
        kp: [1/s²]. Default 4.
        kd: [1/s]. Default 4.
        weight: Weight in its level.
        axes: World axes to control (default x and y).

    Attributes:
        line: The :class:`~hrsm.control.trajectory.CartesianLine` once started, else None.
        object_position: The last measured object position [m], shape (3,).
    """

    def __init__(
        self,
        robot: Robot,
        links: Sequence[int],
        goal: npt.ArrayLike,
        t0: float,
        t1: float,
        *,
        start_time: float | None = None,
        kp: npt.ArrayLike = 4.0,
        kd: npt.ArrayLike = 4.0,
        weight: npt.ArrayLike = 1.0,
        axes: Sequence[int] = (0, 1),
    ) -> None:
        chosen = sorted({int(a) for a in axes})
        if not chosen or chosen[0] < 0 or chosen[-1] > 2:
            raise InvalidParameterError("axes", list(axes), "world axes among 0, 1, 2")
        self.axes = np.asarray(chosen)
        super().__init__(len(chosen), kp, kd, weight)
        links = list(links)
        if (
            not links
            or len(set(links)) != len(links)
            or any(not 1 <= int(k) <= robot.n_links for k in links)
        ):
            raise InvalidParameterError("links", links, f"distinct link numbers 1..{robot.n_links}")
        self.links = np.asarray(links, dtype=int) - 1
        self.goal = vector3("goal", goal)
        self.t0 = finite("t0", t0)
        self.t1 = finite("t1", t1)
        if self.t1 <= self.t0:
            raise InvalidParameterError("t1", t1, f"a time after t0 = {t0}")
        self.start_time = self.t0 if start_time is None else finite("start_time", start_time)
        self._nx = robot.nv + (3 if robot.base_v_slice.stop > 0 else 0)
        self.line: CartesianLine | None = None
        self.object_position = np.full(3, np.nan)
        self._time = 0.0
        self._cache: tuple[ControlState, int, tuple] | None = None
        self._mean_jacobian = np.zeros((3, robot.nv))
        self._A = np.zeros((self.n_rows, self._nx))  # the residual's rows, refilled per call
        zero_A, zero_b = np.zeros((self.n_rows, self._nx)), np.zeros(self.n_rows)
        zero_A.flags.writeable = zero_b.flags.writeable = False
        self._zero_residual = Residual(zero_A, zero_b)  # before start_time
        self._mean_drift = np.zeros(3)
        self._kinematics: tuple[ControlState | None, int] = (None, -1)
        self._object_cache: tuple[ControlState, int, tuple] | None = None

    def reset(self) -> None:
        """Forget the latched start."""
        self.line = None

    def _object(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """(object position [m], velocity [m/s]) as measured, once per state."""
        cached = self._object_cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        measurement = state.measurement
        if measurement is None or measurement.object_pose is None:
            raise InvalidStateError(
                "measurement.object_pose", None, "an observed object pose for the object task"
            )
        pose = np.asarray(measurement.object_pose, dtype=float)
        twist = measurement.object_twist
        velocity = (
            np.zeros(3)
            if twist is None
            else quaternion_to_matrix(pose[3:7]) @ np.asarray(twist[:3], dtype=float)
        )
        self._object_cache = (state, state.stamp, (pose[:3], velocity))
        return pose[:3], velocity

    def _points(self, state: ControlState) -> tuple:
        """(joint ids, midpoints (k, 3)) of the gripping links (cached per state)."""
        cached = self._cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        starts, ends = state.link_axes()
        midpoints = 0.5 * (starts[self.links] + ends[self.links])
        value = (state.link_joints[self.links], midpoints)
        self._cache = (state, state.stamp, value)
        return value

    def reference_at(self, t: float) -> Reference:
        """(p_d, ṗ_d, p̈_d) [m, m/s, m/s²] of the started line (module docstring)."""
        if self.line is None:
            raise InvalidStateError("object task", "not started", f"t >= {self.start_time} s")
        return self.line.evaluate(t)

    def compute_error(self, state: ControlState) -> np.ndarray:
        """p_d − p_obj [m] on the controlled axes."""
        position, _ = self._object(state)
        return (self.reference_at(state.time).position - position)[self.axes]

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """J_c, the mean of the midpoints' point Jacobians, shape (m, nx)."""
        mean_jacobian, _ = self._mean_kinematics(state)
        return state.to_x(mean_jacobian[self.axes])

    def _mean_kinematics(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """(J_c (3, nv), J̇_c v (3,)) of the midpoints, one compiled call per state.

        :func:`~hrsm.control.qp.point_kernel.mean_point_kinematics_kernel` on the state's
        shared ``computeJointJacobiansTimeVariation`` pass
        (:func:`~hrsm.control.qp.point_kernel.jacobian_rates`, where
        ``ControlState.joint_motion`` converts each joint's motion in Python). The arrays are
        the task's, refilled at the next state; the array form is ``tests/reference/qp_tasks.py``.
        """
        if self._kinematics[0] is not state or self._kinematics[1] != state.stamp:
            joints, points = self._points(state)
            mean_point_kinematics_kernel(
                jacobian_rates(state),
                np.asarray(joints, dtype=np.int64),
                points,
                self._mean_jacobian,
                self._mean_drift,
            )
            self._kinematics = (state, state.stamp)
        return self._mean_jacobian, self._mean_drift

    def compute_error_rate(self, state: ControlState) -> np.ndarray:
        """ṗ_d − ṗ_obj [m/s] on the controlled axes."""
        _, velocity = self._object(state)
        return (self.reference_at(state.time).rate - velocity)[self.axes]

    def compute_feedforward(self, state: ControlState) -> np.ndarray:
        """p̈_d [m/s²] on the controlled axes."""
        return np.asarray(self.reference_at(state.time).acceleration)[self.axes]

    def compute_drift(self, state: ControlState) -> np.ndarray:
        """J̇_c v [m/s²] on the controlled axes."""
        _, mean_drift = self._mean_kinematics(state)
        return mean_drift[self.axes]

    def compute_residual(self, state: ControlState) -> Residual:
        """Zero rows before ``start_time``; the latched line from then on.

        A = J_c on the controlled axes (zero U_b columns) in the task's own array (refilled
        at each call), b = p̈_d + K_p e + K_d ė − J̇_c v from one evaluation of the line:
        the Task assembly's operations in its order (``tests/reference/qp_tasks.py``).
        """
        if state.time < self.start_time:
            return self._zero_residual
        position, velocity = self._start(state)
        reference = self.line.evaluate(state.time)
        mean_jacobian, mean_drift = self._mean_kinematics(state)
        axes = self.axes
        self._A[:, : state.nv] = mean_jacobian[axes]
        b = (
            np.asarray(reference.acceleration)[axes]
            + self.kp * (reference.position - position)[axes]
            + self.kd * (reference.rate - velocity)[axes]
        ) - mean_drift[axes]
        return Residual(self._A, b)

    def _start(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """The measured object (position [m], velocity [m/s]); latches the line at first."""
        position, velocity = self._object(state)
        self.object_position = position.copy()
        self._time = state.time
        if self.line is None:
            self.line = CartesianLine(position.copy(), self.goal, self.t0, self.t1)
        return position, velocity

    def signals(self) -> dict[str, np.ndarray]:
        """``object_reference``: p_d of the started line [m], zeros before (the metrics' key)."""
        if self.line is None:
            return {"object_reference": np.zeros(3)}
        return {"object_reference": np.asarray(self.line.evaluate(self._time).position)}

    def _label(self) -> str:
        return f"links {self.links[0] + 1}-{self.links[-1] + 1}"
