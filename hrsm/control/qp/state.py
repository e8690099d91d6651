"""The robot's dynamics and kinematics at one measured state, as the QP tasks read them.

:class:`QPState` plays the part of pink's ``Configuration``: one object that owns a Pinocchio
data (its own, so the Robot's ``data`` is left untouched) and guarantees that everything it
hands out describes the state of the last :meth:`QPState.update`.

Decision variable of every QP level (``nx`` entries):

    x = [v̇ (nv); U_b / BASE_TORQUE_UNIT (3, attitude-free base only)]

with v̇ Pinocchio's acceleration (for the attitude-free base ``v̇ = [ω̇_B; θ̈]``, ω̇_B in the
base frame) and U_b the base torque in the base frame, counted in units of
``BASE_TORQUE_UNIT`` = 1 kN m. U_b is a variable (and not only ``M_b v̇ + h_b − τ_c,b``) so
that its limit is a box; the base rows of the dynamics tie it to v̇
(:class:`~hrsm.control.qp.constraints.BaseDynamics`).

Why kN m. Every QP level adds ½ ε ‖x‖² (damped least squares). Counted in N m, U_b ~ 20 N m
would carry a cost ε U_b² that the optimum trades against the joint tasks through the coupling
M_bθ ~ 10² kg m² (measured in scenario 2: a 1.39 rad/s² joint-trajectory residual with nothing
active); regularised at ε · 1e-6 instead, H's condition number reaches ~1e10 and ProxSuite
runs out of iterations. In kN m the same ε is harmless and H stays well conditioned.

Point kinematics use Pinocchio's WORLD convention: the joint Jacobian J_j maps v to the
spatial velocity of the body at the world origin, [v_o; ω]. For a body-fixed point p (world
coordinates) on the body of joint j:

    ṗ = J_p v,      J_p = J_j[:3] − [p]× J_j[3:]                                   (world)
    p̈ = J_p v̇ + (J̇_p v),  J̇_p v = a_o + α × p + ω × ṗ

where [a_o; α] is the body's spatial acceleration (world, at the origin) computed by
``pin.forwardKinematics(q, v, 0)``: the classical acceleration of p when v̇ = 0.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import cross as _cross
from hrsm.geometry import cross_rows, skew
from hrsm.model.robot import Robot
from hrsm.params import BaseMotion

__all__ = ["BASE_TORQUE_UNIT", "QPState"]

#: [N m] per unit of the U_b entries of x (module docstring).
BASE_TORQUE_UNIT = 1000.0


class QPState:
    """M, h, placements, Jacobians and drifts of the robot at one state.

    Args:
        robot: The arm (its model; an own ``pin.Data`` is created).

    Attributes:
        robot: The arm.
        model, data: Pinocchio model and this object's data.
        nq, nv: Configuration and velocity sizes.
        n_base: 3 for the attitude-free base (the U_b entries of x, in kN m), else 0.
        nx: Size of the decision variable x, ``nv + n_base``.
        time: Time of the last update [s].
        stamp: Number of updates so far (tasks cache per-state values on it).
        q: Configuration (nq,), Pinocchio layout (quaternion ``[x, y, z, w]`` first).
        v: Velocity (nv,).
        M: Mass matrix [kg m²], symmetric, shape (nv, nv).
        h: Bias forces C(q, v) v [N m], shape (nv,) (zero gravity).
        joint_v: Index in v of each arm joint, shape (n_links,).
        base_v: Slice of v holding ω_B (empty for a fixed base).
        measurement: The :class:`~hrsm.sim.interface.Measurement` of this tick, or None (set
            by the controller: force readings, observed object pose).
        contact_torque: τ_c [N m], shape (nv,): the generalised force of the *measured*
            contact forces on the arm (zero unless the controller's contact tasks set it);
            the inverse dynamics is M v̇ + h − τ_c = [U_b; τ].
    """

    def __init__(self, robot: Robot) -> None:
        if not isinstance(robot, Robot):
            raise InvalidParameterError("robot", type(robot).__name__, "an hrsm Robot")
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.nq = robot.nq
        self.nv = robot.nv
        self.attitude_base = robot.base_motion is BaseMotion.ATTITUDE
        self.n_base = 3 if self.attitude_base else 0
        self.nx = self.nv + self.n_base
        self.joint_v = robot.joint_v_indices.copy()
        self.joint_q = robot.joint_q_indices.copy()
        self.base_v = robot.base_v_slice
        self._upper = np.triu(np.ones((self.nv, self.nv), dtype=bool))
        self._zero = np.zeros(self.nv)
        self.time = 0.0
        self.stamp = 0
        self.q = robot.neutral()
        self.v = np.zeros(self.nv)
        self.M = np.eye(self.nv)
        self.h = np.zeros(self.nv)
        self.measurement = None
        self.contact_torque = np.zeros(self.nv)
        self._link_frames = list(robot.link_frame_ids)
        self._next_joint = np.asarray(robot.arm.link.next_joint_position, dtype=float)
        self._link_joints = np.array(
            [int(robot.model.frames[f].parentJoint) for f in self._link_frames], dtype=int
        )
        self._axes: tuple[int, np.ndarray, np.ndarray] | None = None
        self.update(self.q, self.v)

    def update(self, q: npt.ArrayLike, v: npt.ArrayLike, time: float = 0.0) -> None:
        """Compute everything at (q, v) and time ``time`` [s].

        Only shapes are checked: a non-finite state propagates into M, h and the Jacobians,
        where the QP input check names it (a controller must keep running).

        Args:
            q: Configuration, shape (nq,).
            v: Velocity, shape (nv,).
            time: Time [s] (read by the tasks' references).
        """
        q = np.array(q, dtype=float)
        v = np.array(v, dtype=float)
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise InvalidStateError("q, v", (q.shape, v.shape), f"({self.nq},), ({self.nv},)")
        model, data = self.model, self.data
        self.time = float(time)
        self.stamp += 1
        self.q, self.v = q, v
        self.contact_torque = np.zeros(self.nv)
        self._jacobians: dict[int, np.ndarray] = {}
        self._motions: dict[int, np.ndarray] = {}
        upper = pin.crba(model, data, q)
        self.M = np.where(self._upper, upper, upper.T)
        self.h = np.array(pin.rnea(model, data, q, v, self._zero))
        pin.forwardKinematics(model, data, q, v, self._zero)  # data.v, data.a: the drifts
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)

    # ------------------------------------------------------------------ measured state
    @property
    def joint_angles(self) -> np.ndarray:
        """θ [rad], shape (n_links,)."""
        return self.q[self.joint_q]

    @property
    def joint_rates(self) -> np.ndarray:
        """θ̇ [rad/s], shape (n_links,)."""
        return self.v[self.joint_v]

    @property
    def base_quaternion(self) -> np.ndarray | None:
        """Base attitude [x, y, z, w] (None for a fixed base)."""
        return self.q[:4] if self.attitude_base else None

    @property
    def base_rate(self) -> np.ndarray | None:
        """ω_B in the base frame [rad/s], shape (3,) (None for a fixed base)."""
        return self.v[:3] if self.attitude_base else None

    @property
    def link_joints(self) -> np.ndarray:
        """Pinocchio joint id carrying each link, shape (n_links,)."""
        return self._link_joints

    def link_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """World start (its joint) and end (the next joint) of every link's axis [m].

        Returns:
            (starts, ends), shape (n_links, 3) each; computed once per update.
        """
        cached = self._axes
        if cached is not None and cached[0] == self.stamp:
            return cached[1], cached[2]
        frames = self.data.oMf.tolist()
        H = np.array([frames[frame].homogeneous for frame in self._link_frames])
        starts = np.ascontiguousarray(H[:, :3, 3])
        ends = H[:, :3, :3] @ self._next_joint + starts
        self._axes = (self.stamp, starts, ends)
        return starts, ends

    # ------------------------------------------------------------------ helpers
    def to_x(self, J: np.ndarray) -> np.ndarray:
        """Pad a (m, nv) matrix with zero U_b columns to (m, nx)."""
        if not self.n_base:
            return J
        out = np.zeros((J.shape[0], self.nx))
        out[:, : self.nv] = J
        return out

    def frame_point(self, frame: int, point_local: np.ndarray) -> tuple[int, np.ndarray]:
        """(parent joint id, world position [m] (3,)) of a point given in a frame."""
        placement = self.data.oMf[frame]
        return int(self.model.frames[frame].parentJoint), np.asarray(placement.act(point_local))

    def joint_jacobian(self, joint: int) -> np.ndarray:
        """The joint's WORLD Jacobian [v_o; ω], shape (6, nv) (computed once per update)."""
        J = self._jacobians.get(joint)
        if J is None:
            if joint == 0:
                J = np.zeros((6, self.nv))
            else:
                J = pin.getJointJacobian(self.model, self.data, joint, pin.ReferenceFrame.WORLD)
            self._jacobians[joint] = J
        return J

    def joint_motion(self, joint: int) -> np.ndarray:
        """[v_o, ω, a_o, α] of the joint's body (world, at the origin), shape (4, 3).

        a_o, α: the spatial acceleration when v̇ = 0 (the drift). Zeros for joint 0.
        """
        motion = self._motions.get(joint)
        if motion is None:
            if joint == 0:
                motion = np.zeros((4, 3))
            else:
                placement = self.data.oMi[joint]
                twist = placement.act(self.data.v[joint])
                acceleration = placement.act(self.data.a[joint])
                motion = np.array(
                    [twist.linear, twist.angular, acceleration.linear, acceleration.angular]
                )
            self._motions[joint] = motion
        return motion

    def point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """J_p, shape (3, nv), of the world point ``point`` [m] fixed on ``joint``'s body.

        Joint 0 (the universe) gives zeros: a point fixed in the world.
        """
        if joint == 0:
            return np.zeros((3, self.nv))
        J = self.joint_jacobian(joint)
        return J[:3] - skew(point) @ J[3:]

    def point_velocity(self, joint: int, point: np.ndarray) -> np.ndarray:
        """ṗ = J_p v [m/s], shape (3,), of a world point fixed on ``joint``'s body."""
        if joint == 0:
            return np.zeros(3)
        v_o, omega = self.joint_motion(joint)[:2]
        return v_o + _cross(omega, point)

    def point_drift(self, joint: int, point: np.ndarray) -> np.ndarray:
        """J̇_p v [m/s²], shape (3,): the classical acceleration of the point when v̇ = 0."""
        if joint == 0:
            return np.zeros(3)
        v_o, omega, a_o, alpha = self.joint_motion(joint)
        velocity = v_o + _cross(omega, point)
        return a_o + _cross(alpha, point) + _cross(omega, velocity)

    def normal_rows(
        self, joints: npt.ArrayLike, points: np.ndarray, normals: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """nᵀ J_p, nᵀ ṗ and nᵀ J̇_p v of many body-fixed points at once.

        Args:
            joints: Joint id of each point (0: fixed in the world), shape (m,).
            points: World points [m], shape (m, 3).
            normals: World directions, shape (m, 3).

        Returns:
            (rows (m, nv), rates (m,) [m/s], drifts (m,) [m/s²]).
        """
        joints = np.asarray(joints, dtype=int)
        J = np.array([self.joint_jacobian(int(j)) for j in joints])  # (m, 6, nv)
        motion = np.array([self.joint_motion(int(j)) for j in joints])  # (m, 4, 3)
        moment = cross_rows(normals, points)  # nᵀ [p]× w = (n × p)ᵀ w
        rows = np.einsum("mi,min->mn", normals, J[:, :3]) - np.einsum(
            "mi,min->mn", moment, J[:, 3:]
        )
        v_o, omega, a_o, alpha = (motion[:, k] for k in range(4))
        velocity = v_o + cross_rows(omega, points)
        rates = np.einsum("mi,mi->m", normals, velocity)
        acceleration = a_o + cross_rows(alpha, points) + cross_rows(omega, velocity)
        drifts = np.einsum("mi,mi->m", normals, acceleration)
        return rows, rates, drifts
