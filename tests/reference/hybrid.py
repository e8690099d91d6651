"""The numpy forms of the segments' hybrid law, eqs. (22)-(34): the kernels' reference.

:func:`segment_command_step`, :func:`contact_geometry_step`, :func:`skin_torque_step` and
:func:`segment_step` take the arguments of :mod:`hrsm.control.hybrid`'s kernels (the law's
``SegmentParams`` and ``SegmentWork`` NamedTuples) and compute the same by matrices, P formed.
:class:`SegmentHybridLaw` (with :class:`ForceLaw` and
:class:`~tests.reference.impedance.SegmentedImpedance`) is the law as objects, as the
tests of its behaviour use it.

For a segment of n joints with mass matrix M̂ (its block of the arm's M), a contact on one of
its links with unit push direction n̂ (world frame, from the link towards the target), contact
Jacobian J (6×n, world-aligned, at the contact point) and Pfaffian constraint A = n̂ᵀ J_lin:

    τ_position = M̂ (q̈_ref + K_p1 (q_ref − q) + K_d1 (q̇_ref − q̇)) [+ h]             (31)
    τ_force    = Jᵀ (F_d + K_fp F_e + K_fi ∫F_e dt − K_damp ν),   F_e = F_d − F_ext      (30)
    Γ_sec      = P τ_position + (I − P) τ_force,   P = I − Aᵀ (A M̂⁻¹ Aᵀ)⁻¹ A M̂⁻¹         (33)

Before the segment's first contact the references are the planned (q_d, q̇_d, q̈_d) (eq. 33);
from it on, the impedance-corrected (q̈_H, q̇_H) of eq. (25) replace them (eq. 34). Eq. (34)
keeps the **uncorrected** q_d in the stiffness term, K_p1 (q_d − q); that is the default here,
and ``corrected_position=True`` uses q_d + Δq instead (the reading of eq. 14).

Force convention (spec §4.3): forces are scalars along n̂, the direction in which the arm
pushes; the wrenches are F = [f n̂; 0]. The PI integral is kept as a scalar along n̂ (the
same as the 6-vector law of eq. (30) for a fixed normal, and it does not keep a stale
direction when n̂ turns), clamped to ±``ForceGains.integral_limit`` (anti-windup).

Bias forces: eq. (31) has no velocity-product term; eq. (32) writes the constrained dynamics
P τ = P (M q̈ + η). With ``bias_compensation=True`` (the default) h = C(q, q̇) q̇ is added to
τ_position, so the motion subspace is feedback-linearised as eq. (32) implies; False gives
eq. (31) literally.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.control import hybrid as kernels
from hrsm.control.gains import ForceGains, PositionGains
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.control.trajectory import Reference
from hrsm.errors import InvalidParameterError
from hrsm.geometry import closest_points_of_segment_pair
from tests.reference.impedance import SegmentedImpedance
from tests.reference.projection import (
    MassSolver,
    _damped_inverse_scalar,
    constraint_projector,
)

__all__ = [
    "ContactTask",
    "ForceLaw",
    "ForceOutput",
    "HybridOutput",
    "SegmentHybridLaw",
    "contact_geometry_step",
    "contact_jacobian_world",
    "contact_wrench",
    "position_torque",
    "segment_command_step",
    "segment_step",
    "skin_torque_step",
]


def contact_jacobian_world(
    model: pin.Model, data: pin.Data, frame_id: int, point_world: npt.ArrayLike
) -> np.ndarray:
    """Jacobian of the world-aligned frame at a point fixed on a body, shape (6, nv).

    Rows: [linear velocity of the material point at ``point_world``; angular velocity], both
    in world coordinates (Pinocchio's LOCAL_WORLD_ALIGNED shifted to the point):
    J_point = J_origin,lin − [r]× J_ang with r = point − frame origin.

    Kinematics must be fresh at the configuration of interest (``Robot.update(q)``: joint
    Jacobians and frame placements).

    Args:
        model: Pinocchio model.
        data: Its data, with fresh kinematics.
        frame_id: Frame of the body carrying the point (e.g. ``Robot.link_frame_ids[k - 1]``).
        point_world: The point in world coordinates [m], shape (3,).
    """
    point = np.asarray(point_world, dtype=float)
    if point.shape != (3,) or not all(map(math.isfinite, point.tolist())):
        raise InvalidParameterError("point_world", point.tolist(), "three finite numbers [m]")
    J = np.array(pin.getFrameJacobian(model, data, frame_id, pin.LOCAL_WORLD_ALIGNED))
    rx, ry, rz = (point - data.oMf[frame_id].translation).tolist()
    wx, wy, wz = J[3], J[4], J[5]
    J[0] -= ry * wz - rz * wy  # J_lin −= r × J_ang, column by column
    J[1] -= rz * wx - rx * wz
    J[2] -= rx * wy - ry * wx
    return J


def contact_wrench(direction: npt.ArrayLike, magnitude: float) -> np.ndarray:
    """The 6-vector [f n̂; 0] of a force of ``magnitude`` [N] along unit ``direction``."""
    wrench = np.zeros(6)
    wrench[:3] = float(magnitude) * np.asarray(direction, dtype=float)
    return wrench


def position_torque(
    M: npt.ArrayLike,
    reference: Reference,
    q: npt.ArrayLike,
    v: npt.ArrayLike,
    kp: npt.ArrayLike,
    kd: npt.ArrayLike,
    bias: npt.ArrayLike | None = None,
) -> np.ndarray:
    """τ_position = M̂ (q̈_ref + K_p1 (q_ref − q) + K_d1 (q̇_ref − q̇)) [+ h], eq. (31).

    Args:
        M: M̂ [kg m²], shape (n, n).
        reference: (q_ref [rad], q̇_ref [rad/s], q̈_ref [rad/s²]), each shape (n,).
        q: Joint angles [rad], shape (n,).
        v: Joint rates [rad/s], shape (n,).
        kp: K_p1 [1/s²], shape (n,) (diagonal).
        kd: K_d1 [1/s], shape (n,).
        bias: h(q, q̇) [N m] to add, shape (n,), or None.

    Returns:
        Torque [N m], shape (n,).
    """
    M = np.asarray(M, dtype=float)
    n = M.shape[0]
    acceleration = (
        np.asarray(reference.acceleration, dtype=float)
        + np.asarray(kp) * (np.asarray(reference.position, dtype=float) - np.asarray(q))
        + np.asarray(kd) * (np.asarray(reference.rate, dtype=float) - np.asarray(v))
    )
    if acceleration.shape != (n,):
        raise InvalidParameterError("reference", acceleration.shape, f"shape ({n},) to match M")
    torque = M @ acceleration
    if bias is not None:
        torque = torque + np.asarray(bias, dtype=float)
    return torque


class ForceOutput(NamedTuple):
    """What :meth:`ForceLaw.compute` produced.

    Attributes:
        torque: τ_force [N m], shape (n,).
        wrench: The commanded wrench F_d + K_fp F_e + K_fi ∫F_e − K_damp ν [N, N m], (6,).
        error: F_e = F_d − F_ext along n̂ [N].
        integral: ∫F_e dt after the step, clamped [N s].
    """

    torque: np.ndarray
    wrench: np.ndarray
    error: float
    integral: float


class ForceLaw:
    """PI force law with velocity damping, eqs. (28)-(30).

    Args:
        gains: K_fp, K_fi, K_damp and the anti-windup bound. Paper §6 by default.
    """

    def __init__(self, gains: ForceGains | None = None) -> None:
        self.gains = ForceGains() if gains is None else gains
        if not isinstance(self.gains, ForceGains):
            raise InvalidParameterError("gains", self.gains, "a ForceGains")
        self.damping = np.diag(self.gains.damping)
        self._limit = self.gains.integral_limit
        self._integral = 0.0

    @property
    def integral(self) -> float:
        """∫F_e dt [N s] (clamped to ±integral_limit)."""
        return self._integral

    @integral.setter
    def integral(self, value: float) -> None:
        """Set ∫F_e dt [N s] (a compiled step advanced it), clamped to ±integral_limit."""
        value = float(value)
        if not math.isfinite(value):
            raise InvalidParameterError("integral", value, "a finite value [N s]")
        self._integral = min(max(value, -self._limit), self._limit)

    def reset(self) -> None:
        """Zero the integral."""
        self._integral = 0.0

    def compute(
        self,
        J: npt.ArrayLike,
        direction: npt.ArrayLike,
        desired: float,
        measured: float,
        velocity: npt.ArrayLike,
        dt: float,
        magnitude_limit: float | None = None,
    ) -> ForceOutput:
        """Integrate F_e over dt, then return τ_force, eq. (30).

        Args:
            J: Contact Jacobian (world-aligned, at the contact point), shape (6, n).
            direction: n̂, unit push direction in the world, shape (3,).
            desired: f_d [N] along n̂.
            measured: f_ext [N] along n̂ (the sensor reading).
            velocity: ν, the contact frame's [linear; angular] velocity [m/s, rad/s], (6,).
            dt: Control period [s], >= 0 (forward Euler on the integral).
            magnitude_limit: Upper bound [N] on the PI output F_d + K_fp F_e + K_fi ∫F_e
                along n̂ (the bounded approach before contact, see
                :attr:`~hrsm.control.paper_config.ForceTaskConfig.approach_speed`); while the
                output is at the bound the integral is held (conditional-integration
                anti-windup). None: no bound, eq. (30) as printed.

        Returns:
            The torque, wrench, error and integral.
        """
        if magnitude_limit is not None:
            return self._compute_bounded(
                J, direction, desired, measured, velocity, dt, float(magnitude_limit)
            )
        J = np.asarray(J, dtype=float)
        if J.ndim != 2 or J.shape[0] != 6:
            raise InvalidParameterError("J", J.shape, "shape (6, n)")
        nu = np.asarray(velocity, dtype=float)
        if nu.shape != (6,):
            raise InvalidParameterError("velocity", nu.shape, "shape (6,)")
        error = float(desired) - float(measured)
        if not math.isfinite(error) or not math.isfinite(dt) or dt < 0.0:
            raise InvalidParameterError("force/dt", (desired, measured, dt), "finite, dt >= 0")
        limit = self._limit
        self._integral = min(max(self._integral + error * dt, -limit), limit)
        magnitude = float(desired) + self.gains.kp * error + self.gains.ki * self._integral
        wrench = contact_wrench(direction, magnitude) - self.damping @ nu
        return ForceOutput(J.T @ wrench, wrench, error, self._integral)

    def _compute_bounded(
        self,
        J: npt.ArrayLike,
        direction: npt.ArrayLike,
        desired: float,
        measured: float,
        velocity: npt.ArrayLike,
        dt: float,
        magnitude_limit: float,
    ) -> ForceOutput:
        """:meth:`compute` with the PI output bounded by ``magnitude_limit`` [N]."""
        J = np.asarray(J, dtype=float)
        if J.ndim != 2 or J.shape[0] != 6:
            raise InvalidParameterError("J", J.shape, "shape (6, n)")
        nu = np.asarray(velocity, dtype=float)
        if nu.shape != (6,):
            raise InvalidParameterError("velocity", nu.shape, "shape (6,)")
        error = float(desired) - float(measured)
        if not math.isfinite(error) or not math.isfinite(dt) or dt < 0.0:
            raise InvalidParameterError("force/dt", (desired, measured, dt), "finite, dt >= 0")
        if not math.isfinite(magnitude_limit):
            raise InvalidParameterError("magnitude_limit", magnitude_limit, "a finite force [N]")
        limit = self._limit
        candidate = min(max(self._integral + error * dt, -limit), limit)
        magnitude = float(desired) + self.gains.kp * error + self.gains.ki * candidate
        if magnitude >= magnitude_limit:
            magnitude = magnitude_limit  # saturated: hold the integral
        else:
            self._integral = candidate
        wrench = contact_wrench(direction, magnitude) - self.damping @ nu
        return ForceOutput(J.T @ wrench, wrench, error, self._integral)


class ContactTask(NamedTuple):
    """The force task of a segment at one control period.

    Attributes:
        jacobian: J at the contact point (world-aligned), restricted to the segment, (6, n).
        direction: n̂, unit push direction (world), shape (3,).
        desired: f_d [N].
        measured: f_ext [N] (sensor).
        velocity: ν [m/s, rad/s], shape (6,) (from the whole arm's velocity).
        magnitude_limit: Bound [N] on the PI output along n̂ (the bounded approach before
            contact), or None (eq. 30 as printed).
        external_torque: τ_ext of eq. (23) on the segment's joints [N m], shape (n,), when
            it is read from more than the force link (``impedance.sensing = "segment"``);
            None: f_ext Aᵀ from the force link's reading.
    """

    jacobian: np.ndarray
    direction: np.ndarray
    desired: float
    measured: float
    velocity: np.ndarray
    magnitude_limit: float | None = None
    external_torque: np.ndarray | None = None


class HybridOutput(NamedTuple):
    """What :meth:`SegmentHybridLaw.compute` produced (torques [N m], shape (n,)).

    Attributes:
        torque: Γ_sec = P τ_position + (I − P) τ_force (eq. 33 / 34).
        tau_position: τ_position of eq. (31) (before projection).
        tau_force: τ_force of eq. (30) (before projection); zeros without a contact task.
        projector: P, shape (n, n) (a read-only identity without a contact task).
        reference: The reference used: planned (eq. 33) or impedance-corrected (eq. 34).
        force: The force law's output, or None.
    """

    torque: np.ndarray
    tau_position: np.ndarray
    tau_force: np.ndarray
    projector: np.ndarray
    reference: Reference
    force: ForceOutput | None


class SegmentHybridLaw:
    """Γ_sec of eqs. (33)/(34) for one segment: hybrid motion/force with optional impedance.

    Args:
        n: Number of joints of the segment.
        position: K_p1, K_d1 (scalars or one per segment joint).
        force: PI force gains; None for a pure-position segment (P = I).
        impedance: The segment's impedance (its indices inside the segment), or None for no
            corrections (the paper's comparison case). Needs ``force``.
        corrected_position: Use q_d + Δq in the stiffness term (eq. 14) instead of eq. (34)'s
            q_d.
        bias_compensation: Add h to τ_position (module docstring).
        damping_threshold: Regularisation of the projector, see :mod:`hrsm.control.projection`.
    """

    def __init__(
        self,
        n: int,
        position: PositionGains | None = None,
        force: ForceGains | None = None,
        impedance: SegmentedImpedance | None = None,
        corrected_position: bool = False,
        bias_compensation: bool = True,
        damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
    ) -> None:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise InvalidParameterError("n", n, "an integer >= 1 (joints of the segment)")
        self.n = int(n)
        gains = PositionGains() if position is None else position
        self.kp, self.kd = gains.vectors(self.n)
        self.force_law = None if force is None else ForceLaw(force)
        if impedance is not None:
            if force is None:
                raise InvalidParameterError(
                    "impedance", "given", "no impedance on a segment without a force task"
                )
            if impedance.n != self.n:
                raise InvalidParameterError(
                    "impedance.n", impedance.n, f"the segment's joint count ({self.n})"
                )
        self.impedance = impedance
        self.corrected_position = bool(corrected_position)
        self.bias_compensation = bool(bias_compensation)
        self.damping_threshold = damping_threshold
        self._identity = np.eye(self.n)
        self._identity.flags.writeable = False
        self._contact_active = False

    @property
    def contact_active(self) -> bool:
        """Whether the first contact has happened (eq. 34 in force)."""
        return self._contact_active

    def activate(self) -> None:
        """Declare the segment's first contact: switch eq. (33) → (34) (idempotent)."""
        self._contact_active = True
        if self.impedance is not None:
            self.impedance.activate()

    def reset(self) -> None:
        """Back to before contact: integral and impedance state cleared."""
        self._contact_active = False
        if self.force_law is not None:
            self.force_law.reset()
        if self.impedance is not None:
            self.impedance.reset()

    def used_reference(self, reference: Reference) -> Reference:
        """The reference the PD tracks: planned before contact, impedance-corrected after (34)."""
        if self._contact_active and self.impedance is not None:
            corrected = self.impedance.corrected(reference)
            position = corrected.position if self.corrected_position else reference.position
            return Reference(np.asarray(position), corrected.rate, corrected.acceleration)
        return reference

    def acceleration_command(
        self, q: npt.ArrayLike, v: npt.ArrayLike, reference: Reference
    ) -> np.ndarray:
        """q̈_cmd = q̈_ref + K_p1 (q_ref − q) + K_d1 (q̇_ref − q̇) [rad/s²], shape (n,).

        With the impedance state as it is now (before this period's :meth:`compute` advances
        it). Other segments use it for their inertial coupling.
        """
        return self._command(self.used_reference(reference), q, v)

    def _command(self, used: Reference, q: npt.ArrayLike, v: npt.ArrayLike) -> np.ndarray:
        """q̈_ref + K_p1 (q_ref − q) + K_d1 (q̇_ref − q̇) of the reference used."""
        return (
            np.asarray(used.acceleration, dtype=float)
            + self.kp * (np.asarray(used.position, dtype=float) - np.asarray(q, dtype=float))
            + self.kd * (np.asarray(used.rate, dtype=float) - np.asarray(v, dtype=float))
        )

    def compute(
        self,
        M: npt.ArrayLike | MassSolver,
        q: npt.ArrayLike,
        v: npt.ArrayLike,
        reference: Reference,
        dt: float,
        bias: npt.ArrayLike | None = None,
        contact: ContactTask | None = None,
        coupling: npt.ArrayLike | None = None,
    ) -> HybridOutput:
        """Γ_sec for this period (and advance the force integral and the impedance by dt).

        Args:
            M: M̂, the segment's block of the mass matrix [kg m²], shape (n, n), or its
                :class:`~hrsm.control.projection.MassSolver` (its factorisation is reused).
            q: Segment joint angles [rad], shape (n,).
            v: Segment joint rates [rad/s], shape (n,).
            reference: Planned (q_d, q̇_d, q̈_d) of the segment, each shape (n,).
            dt: Control period [s].
            bias: h on the segment's joints [N m], shape (n,) (used if bias_compensation).
            contact: The force task, or None for pure position control.
            coupling: M_{s,o} q̈_cmd,o [N m], shape (n,): the inertial coupling of the other
                segments' commanded accelerations, added to τ_position before projection, so
                that the segments together apply the whole arm's computed torque M q̈_cmd
                (see :meth:`acceleration_command`); None for a segment controlled alone.
        """
        solver = M if isinstance(M, MassSolver) else None
        M = solver.matrix if solver is not None else np.asarray(M, dtype=float)
        if M.shape != (self.n, self.n):
            raise InvalidParameterError("M", M.shape, f"shape ({self.n}, {self.n})")
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.n,) or v.shape != (self.n,):
            raise InvalidParameterError("q, v", (q.shape, v.shape), f"shapes ({self.n},)")
        identity = self._identity
        P = identity
        force_output = None
        tau_force = np.zeros(self.n)
        if contact is not None and self.force_law is not None:
            J = np.asarray(contact.jacobian, dtype=float)
            if J.shape != (6, self.n):
                raise InvalidParameterError("contact.jacobian", J.shape, f"shape (6, {self.n})")
            direction = np.asarray(contact.direction, dtype=float)
            A = direction @ J[:3]
            P = constraint_projector(M if solver is None else solver, A, self.damping_threshold)
            force_output = self.force_law.compute(
                J,
                direction,
                contact.desired,
                contact.measured,
                contact.velocity,
                dt,
                contact.magnitude_limit,
            )
            tau_force = force_output.torque
            if self.impedance is not None:
                # Jᵀ [f n̂; 0] = f Aᵀ
                tau_d = float(contact.desired) * A
                tau_ext = (
                    float(contact.measured) * A
                    if contact.external_torque is None
                    else contact.external_torque
                )
                self.impedance.advance(P, tau_d, tau_ext, dt)
        used = self.used_reference(reference)
        acceleration = self._command(used, q, v)  # position_torque(), eq. (31)
        if acceleration.shape != (self.n,):
            raise InvalidParameterError(
                "reference", acceleration.shape, f"shape ({self.n},) to match M"
            )
        tau_position = M @ acceleration
        if self.bias_compensation and bias is not None:
            tau_position = tau_position + np.asarray(bias, dtype=float)
        if coupling is not None:
            tau_position = tau_position + np.asarray(coupling, dtype=float)
        if force_output is None:  # P = I: Γ_sec = τ_position
            torque = tau_position.copy()
        else:
            torque = P @ tau_position + (identity - P) @ tau_force
        return HybridOutput(torque, tau_position, tau_force, P, used, force_output)


# --------------------------------------------------------------------------------------------
# the kernels' references: same arguments (the law's NamedTuples), numpy arithmetic
# --------------------------------------------------------------------------------------------
def _used_reference(params, work, joints: np.ndarray) -> tuple[np.ndarray, ...]:
    """(q_ref, q̇_ref, q̈_ref) of the segment: planned, or corrected once latched (eq. 34)."""
    at = params.at
    position, rate, acceleration = (joints[row, at].copy() for row in range(3))
    if work.flags[kernels.LATCHED] and params.impedance:
        where = params.impedance_at
        rate[where] += work.dq_rate
        acceleration[where] += work.dq_acceleration
        if params.corrected_position:
            position[where] += work.dq
    return position, rate, acceleration


def _acceleration(params, work, joints: np.ndarray) -> np.ndarray:
    position, rate, acceleration = _used_reference(params, work, joints)
    at = params.at
    return (
        acceleration + params.kp * (position - joints[3, at]) + params.kd * (rate - joints[4, at])
    )


def segment_command_step(params, work, joints: np.ndarray, command: np.ndarray) -> None:
    """:func:`hrsm.control.hybrid.segment_command_step`: q̈_cmd of eq. (31) at ``at``."""
    command[params.at] = _acceleration(params, work, joints)


def push_direction(link_start, link_end, axis_start, axis_end, fallback):
    """(n̂, point on the link's axis) towards a target's axis (numpy, 3-vectors)."""
    p_link, p_axis = closest_points_of_segment_pair(link_start, link_end, axis_start, axis_end)
    offset = p_axis - p_link
    distance = float(np.sqrt(offset @ offset))
    if distance > 1e-9:
        return offset / distance, p_link
    if np.sqrt(fallback @ fallback) > 0.5:
        return np.array(fallback, dtype=float), p_link
    axis = np.asarray(axis_end) - np.asarray(axis_start)
    direction = np.cross(axis, [1.0, 0.0, 0.0])
    if np.linalg.norm(direction) < 1e-9 * np.linalg.norm(axis):
        direction = np.cross(axis, [0.0, 1.0, 0.0])
    return direction / np.linalg.norm(direction), p_link


def point_jacobian(jacobian: np.ndarray, support: np.ndarray, point: np.ndarray) -> np.ndarray:
    """J_p = [J_lin − [p]× J_ang; J_ang] on the degrees of freedom in ``support``, (6, nv)."""
    J = np.where(support != 0.0, jacobian, 0.0)
    linear = J[:3] - np.cross(point, J[3:].T).T  # v_o + ω × p = v_o − p × ω
    return np.vstack((linear, J[3:]))


def contact_geometry_step(params, work, link_start, link_end, axis_start, axis_end, jacobian, v):
    """:func:`hrsm.control.hybrid.contact_geometry_step` by the frame-point Jacobian."""
    direction, p_link = push_direction(link_start, link_end, axis_start, axis_end, work.normal)
    point = p_link + params.link_radius * direction
    J = point_jacobian(jacobian, params.dof_support, point)
    work.normal[:] = direction
    work.velocity[:] = J @ v
    work.row[:] = direction @ J[:3, params.joint_v]
    work.jacobian[:] = J[:, params.joint_v[params.at]]


def skin_torque_step(params, work, starts, ends, axis_start, axis_end, jacobian, readings):
    """:func:`hrsm.control.hybrid.skin_torque_step`: Σ_k f_k n̂_kᵀ J_lin,k(p_c,k)."""
    columns = params.joint_v[params.at]
    work.external_torque[:] = 0.0
    for m, link in enumerate(params.skin_links):
        if readings[m] == 0.0:
            continue
        direction, p_link = push_direction(
            starts[link], ends[link], axis_start, axis_end, np.zeros(3)
        )
        point = p_link + params.link_radius * direction
        J = point_jacobian(jacobian, params.skin_support[m], point)
        work.external_torque[:] += readings[m] * (direction @ J[:3, columns])


def skin_damping_step(params, work, starts, ends, target, jacobian, v):
    """:func:`hrsm.control.hybrid.skin_damping_step`: − Σ_k σ(g_k) B_k A_kᵀ ν_n,k."""
    columns = params.joint_v[params.at]
    axis_start, axis_end, origin, speed, spin = target
    work.skin_torque[:] = 0.0
    for m, link in enumerate(params.damped_links):
        p_link, p_axis = closest_points_of_segment_pair(
            starts[link], ends[link], axis_start, axis_end
        )
        distance = float(np.linalg.norm(p_axis - p_link))
        direction, _ = push_direction(starts[link], ends[link], axis_start, axis_end, np.zeros(3))
        gap = distance - params.link_radius - params.target_radius
        work.skin_gaps[m] = gap
        weight = float(np.clip(1.0 - gap / params.skin_window, 0.0, 1.0))
        if weight == 0.0:
            continue
        point = p_link + params.link_radius * direction
        J = point_jacobian(jacobian, params.damped_support[m], point)
        surface = speed + np.cross(spin, point - origin)
        rate = direction @ (J[:3] @ v - surface)
        work.skin_torque[:] += -weight * params.skin_damping * rate * (direction @ J[:3, columns])


def _force_magnitude(params, work, error: float, candidate: float) -> float:
    """φ: eq. (30)'s PI, or the target impedance's f_ext + (Λ/M_d)(F_e − B_d ν_n) + K_fi ∫."""
    kp, ki, _ = params.force_gains
    desired, measured = work.force_input[0], work.force_input[1]
    if params.force_law == kernels.FORCE_LAW_PI:
        return desired + kp * error + ki * candidate
    effective_mass = work.decoupling[0]
    inertia = params.target_inertia or effective_mass
    damping = params.target_damping or params.target_damping_rate * effective_mass
    normal_rate = work.normal @ work.velocity[:3]
    return measured + (effective_mass / inertia) * (error - damping * normal_rate) + ki * candidate


def segment_step(params, work, M, h, joints, command, out) -> int:
    """:func:`hrsm.control.hybrid.segment_step` by :func:`constraint_projector` and matrices."""
    at, others = params.at, params.others
    n = at.size
    M_block = M[np.ix_(at, at)]
    flags, (desired, measured, dt, bound) = work.flags, work.force_input.tolist()
    identity = np.eye(n)
    P = identity
    tau_force = np.zeros(n)
    if flags[kernels.ACTIVE]:
        if not (math.isfinite(desired - measured) and math.isfinite(dt)):
            return kernels.STEP_NON_FINITE_FORCE
        if flags[kernels.BOUNDED] and not math.isfinite(bound):
            return kernels.STEP_NON_FINITE_FORCE
        try:
            np.linalg.cholesky(M_block)
        except np.linalg.LinAlgError:
            return kernels.STEP_NOT_SPD
        J, direction = work.jacobian, work.normal
        A = direction @ J[:3]
        if not np.all(np.isfinite(A)):
            return kernels.STEP_NON_FINITE
        P = constraint_projector(M_block, A, params.damping_threshold)
        block_inverse = np.linalg.solve(M_block, A)
        work.decoupling[0] = _damped_inverse_scalar(A @ block_inverse, params.damping_threshold)
        if params.decoupling:
            padded = np.zeros(M.shape[0])
            padded[at] = A
            full_inverse = np.linalg.solve(M, padded)
            work.decoupling[1] = work.decoupling[0] * (padded @ full_inverse)
            if params.full_mass:
                work.decoupling[0] = _damped_inverse_scalar(
                    padded @ full_inverse, params.damping_threshold
                )
        _, _, limit = params.force_gains
        error = desired - measured
        candidate = min(max(work.integral[0] + error * dt, -limit), limit)
        magnitude = _force_magnitude(params, work, error, candidate)
        if flags[kernels.BOUNDED] and magnitude >= bound:
            magnitude = bound
        else:
            work.integral[0] = candidate
        if params.force_law == kernels.FORCE_LAW_TARGET_IMPEDANCE:
            tau_force = A * magnitude
        else:
            wrench = contact_wrench(direction, magnitude) - params.force_damping * work.velocity
            tau_force = J.T @ wrench
        if params.impedance:
            tau_d = desired * A
            tau_ext = work.external_torque if flags[kernels.EXTERNAL] else measured * A
            rhs = (tau_d - P @ tau_d - tau_ext)[params.impedance_at]
            work.rhs[:] = rhs
            if flags[kernels.LATCHED]:
                force = rhs - params.impedance_damping @ work.dq_rate
                work.dq_acceleration[:] = force / params.impedance_inertia
                work.dq_rate[:] = work.dq_rate + dt * work.dq_acceleration
                work.dq[:] = work.dq + dt * work.dq_rate
    motion = _acceleration(params, work, joints)
    tau_position = M_block @ motion
    if params.bias_compensation:
        tau_position = tau_position + h[at]
    if others.size:
        tau_position = tau_position + M[np.ix_(at, others)] @ command[others]
    if params.damped_links.size:
        out[at] += work.skin_torque
    if params.full_mass and flags[kernels.ACTIVE]:  # P = I − A_padᵀ Λ (M⁻¹ A_pad)ᵀ, all joints
        accelerations = np.array(command, dtype=float)
        accelerations[at] = motion
        tau_motion = M @ accelerations + (h if params.bias_compensation else 0.0)
        force = np.zeros(M.shape[0])
        force[at] = tau_force
        P_full = np.eye(M.shape[0]) - np.outer(padded, work.decoupling[0] * full_inverse)
        out += P_full @ tau_motion + (np.eye(M.shape[0]) - P_full) @ force
        return kernels.STEP_OK
    out[at] += P @ tau_position + (identity - P) @ tau_force
    return kernels.STEP_OK
