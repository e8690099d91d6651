"""The robot at one measured state, as every control law reads it (pink's ``Configuration``).

:class:`ControlState` owns the Pinocchio model and one ``pin.Data`` of its own (created once;
the Robot's ``data`` is left untouched). :meth:`ControlState.update` takes the tick's read-only
:class:`~hrsm.interface.Measurement` and runs the passes once (CRBA, RNEA, joint Jacobians,
frame placements); everything else is derived on demand and cached until the next update.

QP decision variable: x = [v̇ (nv); U_b / BASE_TORQUE_UNIT (3, attitude-free base only)],
with U_b counted in kN m so that the cascade's ½ ε ‖x‖² weighs it like the accelerations
(in N m, ε U_b² would fight the joint tasks through M_bθ ~ 10² kg m²).

Point kinematics (Pinocchio's WORLD convention: J_j maps v to the spatial velocity [v_o; ω]
of joint j's body at the world origin). For a world point p fixed on that body:

    ṗ = J_p v,   J_p = J_j[:3] − [p]× J_j[3:],   J̇_p v = a_o + α × p + ω × ṗ

with [a_o; α] the body's acceleration at v̇ = 0. A force f at p maps to the joint torque
J_pᵀ f = Σ_{joints j moving the body} J_jᵀ [f; p × f].
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.control.gains import index_or_slice
from hrsm.control.mass import MassSolver
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import axis_segment, cross, pose_axis_segment, skew
from hrsm.interface import Measurement
from hrsm.jit import njit
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder
from hrsm.params import BaseMotion

__all__ = [
    "BASE_TORQUE_UNIT",
    "ContactTorqueSource",
    "ControlState",
    "joint_column_support",
    "link_dof_support",
]

#: [N m] per unit of the U_b entries of the QP variable x (module docstring).
BASE_TORQUE_UNIT = 1000.0

#: Something that maps the tick's measured contact forces to a generalised force τ_c (nv,),
#: or None when it measures none (e.g. a QP contact-force task before the first contact).
ContactTorqueSource = Callable[["ControlState"], "np.ndarray | None"]


@njit(cache=True)
def _mirror_upper(M: np.ndarray) -> None:
    """Copy the upper triangle of a square matrix onto its lower one, in place (exact)."""
    for i in range(M.shape[0]):
        for j in range(i):
            M[i, j] = M[j, i]


def joint_column_support(model: pin.Model) -> np.ndarray:
    """support[j, c] = 1 when velocity column c moves joint j's body (0 for the world, j = 0).

    The columns Pinocchio's ``getJointJacobian(model, data, j, WORLD)`` copies from
    ``data.J`` (those of the joints supporting j); the others are zero.

    Returns:
        Shape (njoints, nv), float 0/1, read-only.
    """
    support = np.zeros((model.njoints, model.nv))
    for joint in range(1, model.njoints):
        for parent in model.supports[joint]:
            if parent == 0:
                continue
            start = int(model.idx_vs[parent])
            support[joint, start : start + int(model.nvs[parent])] = 1.0
    support.flags.writeable = False
    return support


def link_dof_support(robot: Robot) -> np.ndarray:
    """support[k, c] = 1.0 when degree of freedom c (of v) moves link k (0-based), else 0.

    The :func:`joint_column_support` rows of the links' parent joints.

    Returns:
        Shape (n_links, nv), read-only.
    """
    model = robot.model
    parents = [int(model.frames[frame].parentJoint) for frame in robot.link_frame_ids]
    support = joint_column_support(model)[parents]
    support.flags.writeable = False
    return support


class ControlState:
    """M, h, placements and Jacobians of the robot at the state of the last update.

    Args:
        robot: The arm (its model; an own ``pin.Data`` is created once).
        contact_torque_sources: Callables giving the generalised force of measured contact
            forces at a state (summed into :attr:`contact_torque`); default none.

    Attributes (fixed at construction):
        robot, model: The arm and its Pinocchio model.
        nq, nv: Configuration and velocity sizes; n_links: number of arm joints.
        n_base: 3 for the attitude-free base (the U_b entries of x), else 0; nx = nv + n_base.
        attitude_base: Whether the base is the attitude-free one.
        joint_v, joint_q: Index in v and q of each arm joint, shape (n_links,).
        base_v: Slice of v holding ω_B (empty for a fixed base).
        link_frames: Frame id of each link; link_joints: Pinocchio joint id of each link.
    """

    def __init__(
        self, robot: Robot, contact_torque_sources: Sequence[ContactTorqueSource] = ()
    ) -> None:
        if not isinstance(robot, Robot):
            raise InvalidParameterError("robot", type(robot).__name__, "an hrsm Robot")
        model = robot.model
        self.robot = robot
        self.model = model
        self._data = model.createData()
        self.nq, self.nv, self.n_links = robot.nq, robot.nv, robot.n_links
        self.attitude_base = robot.base_motion is BaseMotion.ATTITUDE
        self.n_base = 3 if self.attitude_base else 0
        self.nx = self.nv + self.n_base
        self.joint_v = robot.joint_v_indices.copy()
        self.joint_q = robot.joint_q_indices.copy()
        self.base_v = robot.base_v_slice
        self.link_frames = list(robot.link_frame_ids)
        self.link_joints = np.array(
            [int(model.frames[f].parentJoint) for f in self.link_frames], dtype=int
        )
        self.link_joints.flags.writeable = False
        self._sources = tuple(contact_torque_sources)
        for index, source in enumerate(self._sources):
            if not callable(source):
                raise InvalidParameterError(f"contact_torque_sources[{index}]", source, "callables")
        self._joint_block = index_or_slice(self.joint_v)
        self._zero = np.zeros(self.nv)
        self._next_joint = np.asarray(robot.arm.link.next_joint_position, dtype=float)
        self._tip_frame = robot.tip_frame_id
        self._chain = self._is_chain(robot)
        self._dof_support = link_dof_support(robot)
        # support[j, k] = 1 when arm joint j (its column of v) moves link k
        self._support = np.ascontiguousarray(self._dof_support[:, self.joint_v].T)
        self._support.flags.writeable = False
        self._fixed_axes: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._observed_axes: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._jacobians: dict[int, np.ndarray] = {}  # per update
        self._motions: dict[int, np.ndarray] = {}  # per update
        self._link_joint_list = [int(j) for j in self.link_joints]
        self._stamp = 0
        self.update_state(robot.neutral(), np.zeros(self.nv))

    def _is_chain(self, robot: Robot) -> bool:
        """Link frames at their joints and each next joint at ``next_joint_position``."""
        model = self.model
        parents = [int(j) for j in self.link_joints]
        tip = model.frames[robot.tip_frame_id]
        placements = [model.jointPlacements[joint] for joint in parents[1:]] + [tip.placement]
        return (
            all(model.frames[frame].placement.isIdentity() for frame in self.link_frames)
            and all(model.parents[b] == a for a, b in itertools.pairwise(parents))
            and tip.parentJoint == parents[-1]
            and all(
                placement.rotation.tolist() == np.eye(3).tolist()
                and placement.translation.tolist() == self._next_joint.tolist()
                for placement in placements
            )
        )

    # ------------------------------------------------------------------ update
    def update(self, measurement: Measurement) -> None:
        """Run the passes at the measured (q, v) and time; the measurement is kept read-only.

        Raises:
            InvalidStateError: ``arm_q``/``arm_v`` do not have the shapes (nq,), (nv,).
        """
        q, v = measurement.arm_q, measurement.arm_v
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise InvalidStateError(
                "measurement.arm_q/arm_v", (q.shape, v.shape), f"({self.nq},), ({self.nv},)"
            )
        self._run(q, v, float(measurement.time), measurement)

    def update_state(self, q: npt.ArrayLike, v: npt.ArrayLike, time: float = 0.0) -> None:
        """Run the passes at (q, v) and ``time`` [s] with no measurement (no sensors, no pose).

        Only shapes are checked: a non-finite state propagates into M, h and the Jacobians.
        """
        q = np.array(q, dtype=float)
        v = np.array(v, dtype=float)
        if q.shape != (self.nq,) or v.shape != (self.nv,):
            raise InvalidStateError("q, v", (q.shape, v.shape), f"({self.nq},), ({self.nv},)")
        q.flags.writeable = False
        v.flags.writeable = False
        self._run(q, v, float(time), None)

    def _run(self, q: np.ndarray, v: np.ndarray, time: float, measurement: Measurement | None):
        model, data = self.model, self._data
        self._stamp += 1
        self._q, self._v, self._time, self._measurement = q, v, time, measurement
        M = pin.crba(model, data, q)  # a new array, its upper triangle filled
        _mirror_upper(M)
        self._M = M
        self._h = pin.rnea(model, data, q, v, self._zero)  # a new array
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        self._M_joints: np.ndarray | None = None
        self._mass: MassSolver | None = None
        self._axes: tuple[np.ndarray, np.ndarray] | None = None
        self._world_jacobian_t: np.ndarray | None = None
        self._drift_pass = False
        self._jacobians.clear()
        self._motions.clear()
        self._observed_axes.clear()
        self._contact_torque: np.ndarray | None = None

    # ------------------------------------------------------------------ measured state
    @property
    def data(self) -> pin.Data:
        """The Pinocchio data of the last update (read it; never run passes on it)."""
        return self._data

    @property
    def stamp(self) -> int:
        """Number of updates so far (a cache key for per-state values)."""
        return self._stamp

    @property
    def time(self) -> float:
        """Time of the last update [s]."""
        return self._time

    @property
    def measurement(self) -> Measurement | None:
        """The measurement of the last update (None after :meth:`update_state`)."""
        return self._measurement

    @property
    def q(self) -> np.ndarray:
        """Configuration (nq,), read-only, Pinocchio layout (base quaternion [x, y, z, w] first)."""
        return self._q

    @property
    def v(self) -> np.ndarray:
        """Velocity (nv,), read-only."""
        return self._v

    @property
    def joint_angles(self) -> np.ndarray:
        """θ [rad], shape (n_links,)."""
        return self._q[self.joint_q]

    @property
    def joint_rates(self) -> np.ndarray:
        """θ̇ [rad/s], shape (n_links,)."""
        return self._v[self.joint_v]

    @property
    def base_quaternion(self) -> np.ndarray | None:
        """Base attitude [x, y, z, w] (None for a fixed base)."""
        return self._q[:4] if self.attitude_base else None

    @property
    def base_rate(self) -> np.ndarray | None:
        """ω_B in the base frame [rad/s], shape (3,) (None for a fixed base)."""
        return self._v[:3] if self.attitude_base else None

    # ------------------------------------------------------------------ dynamics
    @property
    def M(self) -> np.ndarray:
        """Mass matrix [kg m²], symmetric, shape (nv, nv)."""
        return self._M

    @property
    def h(self) -> np.ndarray:
        """Bias forces C(q, v) v [N m], shape (nv,) (zero gravity)."""
        return self._h

    @property
    def M_joints(self) -> np.ndarray:
        """Joint block M_θθ of the mass matrix [kg m²], shape (n_links, n_links), contiguous."""
        if self._M_joints is None:
            block = self._joint_block
            if isinstance(block, slice):
                self._M_joints = np.ascontiguousarray(self._M[block, block])
            else:
                self._M_joints = self._M[np.ix_(block, block)]
        return self._M_joints

    @property
    def h_joints(self) -> np.ndarray:
        """Bias forces on the arm joints [N m], shape (n_links,)."""
        return self._h[self._joint_block]

    @property
    def mass(self) -> MassSolver:
        """The :class:`MassSolver` (Cholesky factor) of :attr:`M_joints`, shared by the tick."""
        if self._mass is None:
            self._mass = MassSolver(self.M_joints)
        return self._mass

    @property
    def contact_torque(self) -> np.ndarray:
        """τ_c [N m], shape (nv,): the generalised force of the measured contact forces.

        The sum of the sources given at construction (zero without any), computed at the first
        read of the tick. The inverse dynamics is M v̇ + h − τ_c = [U_b; τ].
        """
        if self._contact_torque is None:
            total = np.zeros(self.nv)
            for source in self._sources:
                torque = source(self)
                if torque is not None:
                    torque = np.asarray(torque, dtype=float)
                    if torque.shape != (self.nv,):
                        raise InvalidStateError("contact_torque", torque.shape, f"({self.nv},)")
                    total = total + torque
            self._contact_torque = total
        return self._contact_torque

    # ------------------------------------------------------------------ link axes and targets
    def link_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """World start (its joint) and end (the next joint) of every link's axis [m].

        Returns:
            (starts, ends), shape (n_links, 3) each, read-only.
        """
        if self._axes is None:
            data = self._data
            if self._chain:  # the joint origins and the tip
                joints = data.oMi.tolist()
                points = [joints[joint].translation for joint in self._link_joint_list]
                points.append(data.oMf[self._tip_frame].translation)
                chain = np.array(points)
                chain.flags.writeable = False
                self._axes = (chain[:-1], chain[1:])
            else:
                frames = data.oMf.tolist()
                H = np.array([frames[frame].homogeneous for frame in self.link_frames])
                starts = np.ascontiguousarray(H[:, :3, 3])
                self._axes = (starts, H[:, :3, :3] @ self._next_joint + starts)
        return self._axes

    def link_axis(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World start and end of the axis of one link (1-based) [m], shape (3,) each."""
        if self._axes is not None:
            return self._axes[0][link - 1], self._axes[1][link - 1]
        placement = self._data.oMf[self.link_frames[link - 1]]
        return np.asarray(placement.translation), np.asarray(placement.act(self._next_joint))

    def target_axis(self, cylinder: Cylinder, follow: bool) -> tuple[np.ndarray, np.ndarray]:
        """World end points [m] of a cylinder's axis, shape (3,) each.

        Observed (``measurement.object_pose``, once per tick) when ``follow`` and a pose is
        measured; else the pose given in ``cylinder``.
        """
        measurement = self._measurement
        pose = None if measurement is None else measurement.object_pose
        key = id(cylinder)
        if follow and pose is not None:
            observed = self._observed_axes.get(key)
            if observed is None:
                observed = self._observed_axes[key] = pose_axis_segment(pose, cylinder.length)
            return observed
        fixed = self._fixed_axes.get(key)
        if fixed is None:
            fixed = self._fixed_axes[key] = axis_segment(
                cylinder.center, cylinder.axis, cylinder.length
            )
        return fixed

    # ------------------------------------------------------------------ Jacobians
    def to_x(self, J: np.ndarray) -> np.ndarray:
        """Pad a (m, nv) matrix with zero U_b columns to (m, nx)."""
        if not self.n_base:
            return J
        out = np.zeros((J.shape[0], self.nx))
        out[:, : self.nv] = J
        return out

    def frame_point(self, frame: int, point_local: np.ndarray) -> tuple[int, np.ndarray]:
        """(parent joint id, world position [m] (3,)) of a point given in a frame."""
        placement = self._data.oMf[frame]
        return int(self.model.frames[frame].parentJoint), np.asarray(placement.act(point_local))

    def joint_jacobian(self, joint: int) -> np.ndarray:
        """The joint's WORLD Jacobian [v_o; ω], shape (6, nv) (once per update; 0: zeros)."""
        J = self._jacobians.get(joint)
        if J is None:
            if joint == 0:
                J = np.zeros((6, self.nv))
            else:
                J = pin.getJointJacobian(self.model, self._data, joint, pin.ReferenceFrame.WORLD)
            self._jacobians[joint] = J
        return J

    @property
    def support(self) -> np.ndarray:
        """support[j, k] = 1 when arm joint j moves link k (0-based), (n, n), read-only."""
        return self._support

    @property
    def dof_support(self) -> np.ndarray:
        """dof_support[k, c] = 1 when entry c of v moves link k (0-based), (n_links, nv)."""
        return self._dof_support

    @property
    def joint_jacobians(self) -> np.ndarray:
        """Every degree of freedom's WORLD Jacobian column [v_o; ω] (``data.J``), (6, nv)."""
        return self._data.J

    @property
    def world_jacobian(self) -> np.ndarray:
        """Arm-joint columns of the joints' WORLD Jacobian, shape (6, n_links)."""
        if self._world_jacobian_t is None:
            self._world_jacobian_t = np.ascontiguousarray(self._data.J[:, self._joint_block].T)
        return self._world_jacobian_t.T

    def joint_motion(self, joint: int) -> np.ndarray:
        """[v_o, ω, a_o, α] of the joint's body (world, at the origin) at v̇ = 0, shape (4, 3).

        The first call of a tick runs ``forwardKinematics(q, v, 0)``. Zeros for joint 0.
        """
        motion = self._motions.get(joint)
        if motion is None:
            if joint == 0:
                motion = np.zeros((4, 3))
            else:
                data = self._data
                if not self._drift_pass:
                    pin.forwardKinematics(self.model, data, self._q, self._v, self._zero)
                    self._drift_pass = True
                placement = data.oMi[joint]
                twist = placement.act(data.v[joint])
                acceleration = placement.act(data.a[joint])
                motion = np.array(
                    [twist.linear, twist.angular, acceleration.linear, acceleration.angular]
                )
            self._motions[joint] = motion
        return motion

    def point_jacobian(self, joint: int, point: np.ndarray) -> np.ndarray:
        """J_p, shape (3, nv), of the world point ``point`` [m] fixed on ``joint``'s body."""
        if joint == 0:
            return np.zeros((3, self.nv))
        J = self.joint_jacobian(joint)
        return J[:3] - skew(point) @ J[3:]

    def point_velocity(self, joint: int, point: np.ndarray) -> np.ndarray:
        """ṗ = J_p v [m/s], shape (3,), of a world point fixed on ``joint``'s body."""
        if joint == 0:
            return np.zeros(3)
        v_o, omega = self.joint_motion(joint)[:2]
        return v_o + cross(omega, point)

    def point_drift(self, joint: int, point: np.ndarray) -> np.ndarray:
        """J̇_p v [m/s²], shape (3,): the classical acceleration of the point when v̇ = 0."""
        if joint == 0:
            return np.zeros(3)
        v_o, omega, a_o, alpha = self.joint_motion(joint)
        velocity = v_o + cross(omega, point)
        return a_o + cross(alpha, point) + cross(omega, velocity)
