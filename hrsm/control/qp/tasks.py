"""Acceleration-level tasks: each gives a residual A x − b in x = [v̇; U_b].

A task is a small object (pink's contract): :meth:`Task.compute_error` e (the error of its
output y, *desired minus measured*), :meth:`Task.compute_jacobian` J (how x moves ÿ) and
:meth:`Task.compute_error_rate` ė. Its residual (:meth:`Task.compute_residual`) is

    A x − b,   A = J,   b = ÿ_d + K_p e + K_d ė − J̇ v

so A x = b is "the output accelerates as the PD law asks": ÿ = J v̇ + J̇ v = ÿ_d + K_p e + K_d ė.
The drift J̇ v (:meth:`Task.compute_drift`) and the feedforward ÿ_d
(:meth:`Task.compute_feedforward`) default to zero. Within a level a task's rows are scaled by
√weight, so the level minimises Σ weight ‖A x − b‖².

Units: joint tasks in [rad], [rad/s], [rad/s²]; point tasks in [m], [m/s], [m/s²]; gains K_p
[1/s²], K_d [1/s]. Adding a task: subclass :class:`Task`, implement the three methods and set
``n_rows``; one line in ``__init__``; one entry in the tests' task list.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.control.attitude import attitude_error
from hrsm.control.gains import gain_vector
from hrsm.control.state import ControlState
from hrsm.control.trajectory import Reference
from hrsm.errors import InvalidParameterError
from hrsm.model.robot import Robot
from hrsm.params import BaseMotion

__all__ = [
    "BaseAttitudeTask",
    "JointTrajectoryTask",
    "PointTask",
    "PostureTask",
    "Residual",
    "Task",
]


class Residual(NamedTuple):
    """A least-squares residual A x − b.

    Attributes:
        A: Shape (m, nx).
        b: Shape (m,).
    """

    A: np.ndarray
    b: np.ndarray


class Task(ABC):
    """An acceleration-level task (module docstring): e, J, ė, and the residual (A, b).

    Args:
        n_rows: Number of rows m of the task.
        kp: K_p [1/s²], scalar or shape (m,), >= 0.
        kd: K_d [1/s], scalar or shape (m,), >= 0.
        weight: Weight within its level, scalar or shape (m,), >= 0.

    Attributes:
        n_rows: m.
        kp, kd, weight: Shape (m,) each (a :class:`~hrsm.control.qp.controller.QPController`
            reads √weight once, when it is built).
        name: A label (set by whoever builds the task, e.g. the scenario's task name); a named
            task's ``signals()`` (when it has one) is logged by the controller.
    """

    name: str = ""

    def __init__(
        self, n_rows: int, kp: npt.ArrayLike, kd: npt.ArrayLike, weight: npt.ArrayLike = 1.0
    ) -> None:
        self.n_rows = int(n_rows)
        kind, m = type(self).__name__, self.n_rows
        self.kp = gain_vector(f"{kind}.kp", kp, m, allow_zero=True)
        self.kd = gain_vector(f"{kind}.kd", kd, m, allow_zero=True)
        self.weight = gain_vector(f"{kind}.weight", weight, m, allow_zero=True)

    @abstractmethod
    def compute_error(self, state: ControlState) -> np.ndarray:
        """The error e = y_d − y, shape (m,)."""

    @abstractmethod
    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """The Jacobian J with ÿ = J x + J̇ v, shape (m, nx)."""

    @abstractmethod
    def compute_error_rate(self, state: ControlState) -> np.ndarray:
        """The error rate ė = ẏ_d − ẏ, shape (m,)."""

    def compute_feedforward(self, state: ControlState) -> np.ndarray:
        """ÿ_d, shape (m,) (zero unless overridden)."""
        return np.zeros(self.n_rows)

    def compute_drift(self, state: ControlState) -> np.ndarray:
        """J̇ v, shape (m,) (zero unless overridden)."""
        return np.zeros(self.n_rows)

    def compute_desired_acceleration(self, state: ControlState) -> np.ndarray:
        """ÿ_d + K_p e + K_d ė, shape (m,)."""
        return (
            self.compute_feedforward(state)
            + self.kp * self.compute_error(state)
            + self.kd * self.compute_error_rate(state)
        )

    def compute_residual(self, state: ControlState) -> Residual:
        """(A, b) = (J, ÿ_d + K_p e + K_d ė − J̇ v), unweighted."""
        A = self.compute_jacobian(state)
        b = self.compute_desired_acceleration(state) - self.compute_drift(state)
        return Residual(A, b)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self._label()})"

    def _label(self) -> str:
        return f"n_rows={self.n_rows}"


def _joint_rows(
    robot: Robot, joints: Sequence[int] | None
) -> tuple[list[int], np.ndarray, np.ndarray]:
    """(1-based joints, their indices in v, in q) of a joint selection (None: every joint)."""
    if joints is None:
        chosen = list(range(1, robot.n_links + 1))
    else:
        chosen = list(joints)
        if not chosen or len(set(chosen)) != len(chosen):
            raise InvalidParameterError("joints", chosen, "distinct joint numbers")
    v_indices = robot.v_indices(chosen)
    q_indices = robot.joint_q_indices[np.asarray(chosen, dtype=int) - 1]
    return [int(j) for j in chosen], v_indices, q_indices


def _selection(nv: int, nx: int, indices: np.ndarray) -> np.ndarray:
    S = np.zeros((indices.size, nx))
    S[np.arange(indices.size), indices] = 1.0
    return S


class JointTrajectoryTask(Task):
    """θ̈ = θ̈_d + K_p (θ_d − θ) + K_d (θ̇_d − θ̇) on chosen joints.

    The acceleration inside the paper's position term of eq. (64),
    M (q̈_H + K_p1 (q_d − q) + K_d1 (q̇_H − q̇)) (paper gains: K_p1 = 10, K_d1 = 16).

    Args:
        robot: The arm.
        reference: An object with ``evaluate(t) -> Reference`` (e.g.
            :class:`~hrsm.control.trajectory.JointTrajectory`), either over the chosen joints
            (``n_joints == len(joints)``) or over the whole arm (``n_joints == n_links``, the
            chosen joints are picked from it).
        joints: Joints (1-based), default all.
        kp: [1/s²]. Default 100.
        kd: [1/s]. Default 20 (critical damping of kp = 100).
        weight: Weight in its level.
    """

    def __init__(
        self,
        robot: Robot,
        reference: Any,
        joints: Sequence[int] | None = None,
        kp: npt.ArrayLike = 100.0,
        kd: npt.ArrayLike = 20.0,
        weight: npt.ArrayLike = 1.0,
    ) -> None:
        self.joints, self._v, self._q = _joint_rows(robot, joints)
        super().__init__(len(self.joints), kp, kd, weight)
        if not callable(getattr(reference, "evaluate", None)):
            raise InvalidParameterError(
                "reference", type(reference).__name__, "an object with evaluate(t) -> Reference"
            )
        size = getattr(reference, "n_joints", None)
        if size == robot.n_links:
            self._pick: np.ndarray | None = np.asarray(self.joints) - 1
        elif size == len(self.joints):
            self._pick = None
        else:
            raise InvalidParameterError(
                "reference.n_joints",
                size,
                f"{len(self.joints)} (the chosen joints) or {robot.n_links} (the whole arm)",
            )
        self.reference = reference
        self._S = _selection(robot.nv, robot.nv + (3 if _attitude(robot) else 0), self._v)
        self._S.flags.writeable = False
        self._cache: tuple[float, Reference] | None = None
        self._full = np.zeros((2, size))
        m = self.n_rows  # the residual's arrays, refilled at each call
        self._b, self._error, self._rate = np.zeros(m), np.zeros(m), np.zeros(m)
        self._residual = Residual(self._S, self._b)

    def reference_at(self, t: float) -> Reference:
        """(θ_d, θ̇_d, θ̈_d) of the chosen joints at time t [s] (cached for one t)."""
        if self._cache is not None and self._cache[0] == t:
            return self._cache[1]
        value = self.reference.evaluate(t)
        self._full = np.array([value[0], value[1]], dtype=float)
        if self._pick is not None:
            value = Reference(*(np.asarray(part)[self._pick] for part in value))
        else:
            value = Reference(*(np.asarray(part, dtype=float) for part in value))
        self._cache = (t, value)
        return value

    def compute_error(self, state: ControlState) -> np.ndarray:
        """θ_d − θ [rad], shape (m,)."""
        return self.reference_at(state.time).position - state.q[self._q]

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """The selection of the chosen joints' accelerations, shape (m, nx)."""
        return self._S

    def compute_error_rate(self, state: ControlState) -> np.ndarray:
        """θ̇_d − θ̇ [rad/s], shape (m,)."""
        return self.reference_at(state.time).rate - state.v[self._v]

    def compute_feedforward(self, state: ControlState) -> np.ndarray:
        """θ̈_d [rad/s²], shape (m,)."""
        return self.reference_at(state.time).acceleration

    def compute_residual(self, state: ControlState) -> Residual:
        """(S, θ̈_d + K_p e + K_d ė) into the task's own b (refilled at each call).

        :meth:`Task.compute_residual`'s operations in its order (no drift: − 0 changes
        nothing), one reference evaluation, no new arrays; ``tests/test_qp_kernels.py``
        holds it to that assembly.
        """
        reference = self.reference_at(state.time)
        b, error, rate = self._b, self._error, self._rate
        np.subtract(reference.position, state.q[self._q], out=error)
        np.subtract(reference.rate, state.v[self._v], out=rate)
        np.multiply(self.kp, error, out=error)
        np.add(reference.acceleration, error, out=b)
        np.multiply(self.kd, rate, out=rate)
        np.add(b, rate, out=b)
        return self._residual

    def signals(self) -> dict[str, np.ndarray]:
        """The reference's (θ_d, θ̇_d) at the last evaluated time, over the reference's joints.

        Keys ``reference_q``, ``reference_v`` (the names the metrics read) when the reference
        covers the whole arm, else ``<name>_reference_q``, ``<name>_reference_v``.
        """
        prefix = "" if self._pick is not None else f"{self.name}_"
        return {f"{prefix}reference_q": self._full[0], f"{prefix}reference_v": self._full[1]}

    def _label(self) -> str:
        return f"joints={_joints_label(self.joints)}"


class PostureTask(Task):
    """A regulariser: θ̈ = K_p (θ_ref − θ) − K_d θ̇ with small gains, on every joint.

    Put it in the lowest level: it fixes the arm's remaining freedom (what the ε‖x‖² term of
    the cascade would otherwise decide, minimum-norm accelerations).

    Args:
        robot: The arm.
        posture: θ_ref [rad], shape (n_links,) (default: the straight arm, zeros).
        kp: [1/s²]. Default 1.
        kd: [1/s]. Default 2 (critical damping of kp = 1).
        weight: Weight in its level. Default 1e-2.
        joints: Joints (1-based), default all.
    """

    def __init__(
        self,
        robot: Robot,
        posture: npt.ArrayLike | None = None,
        kp: npt.ArrayLike = 1.0,
        kd: npt.ArrayLike = 2.0,
        weight: npt.ArrayLike = 1e-2,
        joints: Sequence[int] | None = None,
    ) -> None:
        self.joints, self._v, self._q = _joint_rows(robot, joints)
        super().__init__(len(self.joints), kp, kd, weight)
        target = np.zeros(robot.n_links) if posture is None else posture
        target = np.atleast_1d(np.asarray(target, dtype=float))
        if target.shape != (robot.n_links,) or not np.all(np.isfinite(target)):
            raise InvalidParameterError(
                "posture", target.tolist(), f"{robot.n_links} finite joint angles [rad]"
            )
        self.posture = target[np.asarray(self.joints) - 1]
        self._S = _selection(robot.nv, robot.nv + (3 if _attitude(robot) else 0), self._v)

    def compute_error(self, state: ControlState) -> np.ndarray:
        """θ_ref − θ [rad], shape (m,)."""
        return self.posture - state.q[self._q]

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """The selection of the joints' accelerations, shape (m, nx)."""
        return self._S

    def compute_error_rate(self, state: ControlState) -> np.ndarray:
        """−θ̇ [rad/s], shape (m,)."""
        return -state.v[self._v]


class PointTask(Task):
    """A point of a link follows a world reference: J_p v̇ + J̇_p v = p̈_d + K_p e + K_d ė.

    Args:
        robot: The arm.
        frame: Frame name carrying the point, e.g. ``"tip"`` or ``"link_12"``.
        target: A fixed world position [m], shape (3,), or an object with
            ``evaluate(t) -> Reference`` of 3-vectors (e.g.
            :class:`~hrsm.control.trajectory.CartesianLine`).
        point_local: The point in the frame [m], shape (3,) (default its origin).
        kp: [1/s²]. Default 100.
        kd: [1/s]. Default 20.
        weight: Weight in its level.
        axes: World axes to control, e.g. ``(0, 1)`` for x and y (default all three).
    """

    def __init__(
        self,
        robot: Robot,
        frame: str,
        target: Any,
        point_local: npt.ArrayLike = (0.0, 0.0, 0.0),
        kp: npt.ArrayLike = 100.0,
        kd: npt.ArrayLike = 20.0,
        weight: npt.ArrayLike = 1.0,
        axes: Sequence[int] = (0, 1, 2),
    ) -> None:
        axes = sorted({int(a) for a in axes})
        if not axes or axes[0] < 0 or axes[-1] > 2:
            raise InvalidParameterError("axes", axes, "world axes among 0, 1, 2")
        self.axes = np.asarray(axes)
        super().__init__(len(axes), kp, kd, weight)
        if not isinstance(frame, str) or not robot.model.existFrame(frame):
            raise InvalidParameterError("frame", frame, "a frame name of the robot")
        self.frame = frame
        self._frame_id = int(robot.model.getFrameId(frame))
        point = np.asarray(point_local, dtype=float)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise InvalidParameterError("point_local", point.tolist(), "three finite numbers [m]")
        self.point_local = point
        if callable(getattr(target, "evaluate", None)):
            self.target: Any = target
        else:
            fixed = np.asarray(target, dtype=float)
            if fixed.shape != (3,) or not np.all(np.isfinite(fixed)):
                raise InvalidParameterError(
                    "target", target, "a world position (3,) [m] or an object with evaluate(t)"
                )
            self.target = Reference(fixed, np.zeros(3), np.zeros(3))
        self._point: tuple[ControlState, int, tuple[int, np.ndarray]] | None = None

    def reference_at(self, t: float) -> Reference:
        """(p_d [m], ṗ_d [m/s], p̈_d [m/s²]) at time t [s], full 3-vectors."""
        if isinstance(self.target, Reference):
            return self.target
        return self.target.evaluate(t)

    def point(self, state: ControlState) -> tuple[int, np.ndarray]:
        """(parent joint id, world position of the point [m]), computed once per state."""
        cached = self._point
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        value = state.frame_point(self._frame_id, self.point_local)
        self._point = (state, state.stamp, value)
        return value

    def compute_error(self, state: ControlState) -> np.ndarray:
        """p_d − p [m], shape (m,)."""
        _, p = self.point(state)
        return (self.reference_at(state.time).position - p)[self.axes]

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """J_p rows of the controlled axes, shape (m, nx)."""
        joint, p = self.point(state)
        return state.to_x(state.point_jacobian(joint, p)[self.axes])

    def compute_error_rate(self, state: ControlState) -> np.ndarray:
        """ṗ_d − ṗ [m/s], shape (m,)."""
        joint, p = self.point(state)
        rate = self.reference_at(state.time).rate - state.point_velocity(joint, p)
        return rate[self.axes]

    def compute_feedforward(self, state: ControlState) -> np.ndarray:
        """p̈_d [m/s²], shape (m,)."""
        return np.asarray(self.reference_at(state.time).acceleration)[self.axes]

    def compute_drift(self, state: ControlState) -> np.ndarray:
        """J̇_p v [m/s²], shape (m,)."""
        joint, p = self.point(state)
        return state.point_drift(joint, p)[self.axes]

    def _label(self) -> str:
        return repr(self.frame)


class BaseAttitudeTask(Task):
    """The attitude-free base's attitude PD, at acceleration level: ω̇_B = K_p e_A + K_d ė_A.

    The paper's eq. (63) U = K_p e_A + K_d ė_A asks for a torque; here the PD asks for an
    angular acceleration and the QP finds the U_b (within its limit) that realises it together
    with the arm's reaction (eq. 62), instead of treating the arm's reaction as a disturbance.

    e_A = log(R_Bᵀ R_d) (or the quaternion error, see :func:`hrsm.control.attitude
    .attitude_error`) in the base frame [rad], ė_A = ω_d − ω_B [rad/s]; the Jacobian selects
    ω̇_B = v̇[0:3] (the spherical joint's velocity is ω_B in the base frame, so there is no
    drift). The base torque that realises it comes from the base rows of the dynamics.

    Args:
        robot: An arm on an attitude-free base.
        target: Desired attitude [x, y, z, w] (default identity).
        kp: [1/s²]. Default 4.
        kd: [1/s]. Default 4 (critical damping of kp = 4).
        weight: Weight in its level.
        error: ``"rotation_vector"`` or ``"quaternion"``.
    """

    def __init__(
        self,
        robot: Robot,
        target: npt.ArrayLike = (0.0, 0.0, 0.0, 1.0),
        kp: npt.ArrayLike = 4.0,
        kd: npt.ArrayLike = 4.0,
        weight: npt.ArrayLike = 1.0,
        error: str = "rotation_vector",
    ) -> None:
        if not _attitude(robot):
            raise InvalidParameterError(
                "robot.base_motion", robot.base_motion.value, "'attitude' for a BaseAttitudeTask"
            )
        super().__init__(3, kp, kd, weight)
        quaternion = np.asarray(target, dtype=float)
        if quaternion.shape != (4,) or not np.all(np.isfinite(quaternion)):
            raise InvalidParameterError("target", target, "a unit quaternion [x, y, z, w]")
        norm = float(np.linalg.norm(quaternion))
        if abs(norm - 1.0) > 1e-6:
            raise InvalidParameterError("target", target, f"a unit quaternion (norm {norm})")
        if error not in ("rotation_vector", "quaternion"):
            raise InvalidParameterError("error", error, "'rotation_vector' or 'quaternion'")
        self.target = quaternion / norm
        self.error = error
        self._S = _selection(robot.nv, robot.nv + 3, np.arange(3))

    def compute_error(self, state: ControlState) -> np.ndarray:
        """e_A [rad] in the base frame, shape (3,)."""
        return attitude_error(state.q[:4], self.target, self.error)

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """Selects ω̇_B, shape (3, nx)."""
        return self._S

    def compute_error_rate(self, state: ControlState) -> np.ndarray:
        """−ω_B [rad/s] (ω_d = 0), shape (3,)."""
        return -state.v[:3]


def _attitude(robot: Robot) -> bool:
    return robot.base_motion is BaseMotion.ATTITUDE


def _joints_label(joints: list[int]) -> str:
    if len(joints) > 2 and joints == list(range(joints[0], joints[-1] + 1)):
        return f"{joints[0]}-{joints[-1]}"
    return str(joints)
