"""The contact-force task of a leaning segment: eqs. (23) and (30) along the contact normal.

The paper's hybrid split (eqs. 32-34: P for the motion, I − P for the force) in two parts:

1. An acceleration row (the task's residual), the impedance of eq. (23) along the normal:

       n̂ᵀ (J_p v̇ + J̇_p v) = (F_d(t) − F_ext − B_d n̂ᵀ ṗ_c) / M_d               (15), (23)

   At a high priority it takes the normal away from the lower levels (the cascade's P) and
   lets the contact point yield by the impedance (paper: M_H,d = 100 / 400 kg, B_H,d = 2000 /
   5000 N s/m along the normal; ``inertia=None`` takes the arm's Λ_n = (J_n M⁻¹ J_nᵀ)⁻¹).

2. The normal force itself, in the inverse dynamics τ = M v̇* + h − τ_c, with
   (:meth:`ContactForceTask.contact_torque`)

       τ_c = −J_nᵀ (F_ext + K_fp F_e + K_fi ∫F_e dt − K_damp ẋ_n),   F_e = F_d − F_ext   (30)

   (paper: K_fp = 15, K_fi = 7, K_damp = 10 N s/m); without ``force_gains`` the measured force
   alone. The row alone has too little force authority (Λ_n / M_d ~ 1 % with M_d = 400 kg).

The task switches on at the first contact (the raw reading above ``contact_threshold``,
latched), as the paper controller switches from eq. (33) to (34): before, its row and τ_c are
zero. n̂ and p_c come from the closest points of the sensor link's axis and the target's axis
(:meth:`~hrsm.control.state.ControlState.target_axis`), as in the paper controller.

Units: forces [N], M_d [kg], B_d and K_damp [N s/m], K_fi [1/s]; the row in [m/s²].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hrsm.control.force_schedule import ForceSchedule
from hrsm.control.gains import ForceGains
from hrsm.control.qp.point_kernel import (
    ContactParams,
    ContactWork,
    contact_kinematics_kernel,
    jacobian_rates,
    projected_point_kinematics_kernel,
)
from hrsm.control.qp.tasks import Residual, Task
from hrsm.control.state import ControlState
from hrsm.errors import InvalidParameterError
from hrsm.geometry import closest_points_of_segment_pair
from hrsm.jit import as_struct
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder
from hrsm.validation import finite, positive

__all__ = ["ContactForceTask"]

#: No reference links (the kernel's empty index set).
_NO_LINKS = np.zeros(0, dtype=np.int64)


class ContactForceTask(Task):
    """One row: the normal admittance M_d ẍ_n + B_d ẋ_n = F_d − F_ext (module docstring).

    Args:
        robot: The arm.
        sensor_link: Link (1-based) whose force sensor reads F_ext [N].
        target: The cylinder pushed on.
        schedule: F_d(t) [N].
        inertia: M_d [kg], > 0, or None for the arm's inertia Λ_n along the normal
            (module docstring).
        damping: B_d [N s/m], > 0 (the paper's B_H,d read along the normal).
        follow_object: Take the target's axis from ``measurement.object_pose``.
        contact_threshold: Reading [N] that declares the first contact (latched).
        force_gains: K_fp, K_fi, K_damp (its first, linear entry is used along the normal)
            and the integral's anti-windup bound of eq. (30), or None (no correction).
        joints: The leaning segment's joints (1-based) that carry the row and the force
            law's correction, default all (and the base). The paper's force law acts through
            the segment's Jacobian J_sec1 (eq. 30).
        filter_time_constant: τ_f [s] of a first-order low-pass on the reading used by the
            row and the force law (0: none; the latch reads the raw value).
        relative_links: For a free target held by a wrap: links (1-based) whose mean axis
            midpoint c stands for the target's motion; the row and ẋ_n are then relative,
            n̂ᵀ (p̈_c − c̈), so the row does not forbid carrying the wrap and its object along
            n̂ (the QP does not model the object's acceleration). Default None (fixed target).
        weight: Weight in its level.

    Attributes:
        active: Whether the first contact has been declared.
        normal: The last push direction n̂ (world), shape (3,).
        desired, measured: F_d and F_ext of the last tick [N].
        integral: ∫F_e dt [N s] of eq. (30).
        last_inertia: M_d of the last active tick [kg].
    """

    def __init__(
        self,
        robot: Robot,
        sensor_link: int,
        target: Cylinder,
        schedule: ForceSchedule,
        inertia: float | None,
        damping: float,
        *,
        follow_object: bool = False,
        contact_threshold: float = 1.0,
        force_gains: ForceGains | None = None,
        joints: Sequence[int] | None = None,
        relative_links: Sequence[int] | None = None,
        filter_time_constant: float = 0.0,
        weight: npt.ArrayLike = 1.0,
    ) -> None:
        super().__init__(1, 0.0, 0.0, weight)
        if isinstance(sensor_link, bool) or not 1 <= int(sensor_link) <= robot.n_links:
            raise InvalidParameterError(
                "sensor_link", sensor_link, f"a link number 1..{robot.n_links}"
            )
        if not isinstance(target, Cylinder):
            raise InvalidParameterError("target", type(target).__name__, "a Cylinder")
        if not isinstance(schedule, ForceSchedule):
            raise InvalidParameterError("schedule", type(schedule).__name__, "a ForceSchedule")
        self.sensor_link = int(sensor_link)
        self.target = target
        self.schedule = schedule
        self.inertia = None if inertia is None else positive("inertia", inertia)
        self.damping = positive("damping", damping)
        self.follow_object = bool(follow_object)
        if force_gains is not None and not isinstance(force_gains, ForceGains):
            raise InvalidParameterError("force_gains", force_gains, "ForceGains or None")
        self.force_gains = force_gains
        self.integral = 0.0
        self._last_time: float | None = None
        self.contact_threshold = positive("contact_threshold", contact_threshold)
        self._radius = float(robot.arm.link.capsule_radius)
        self._frame = robot.link_frame_ids[self.sensor_link - 1]
        self._nx = robot.nv + (3 if robot.base_v_slice.stop > 0 else 0)
        self._A = np.zeros((1, self._nx))  # the residual's arrays, refilled at each tick
        self._row = self._A[0, : robot.nv]
        self._b = np.zeros(1)
        self._residual = Residual(self._A, self._b)
        zero_A, zero_b = np.zeros((1, self._nx)), np.zeros(1)
        zero_A.flags.writeable = zero_b.flags.writeable = False
        self._zero_residual = Residual(zero_A, zero_b)  # before the first contact
        self._mask = np.ones(robot.nv)
        if joints is not None:
            chosen = [int(j) for j in joints]
            if not chosen or any(not 1 <= j <= robot.n_links for j in chosen):
                raise InvalidParameterError(
                    "joints", list(joints), f"joint numbers 1..{robot.n_links}"
                )
            self._mask = np.zeros(robot.nv)
            self._mask[robot.v_indices(chosen)] = 1.0
        self.joints = None if joints is None else tuple(int(j) for j in joints)
        self._relative: np.ndarray | None = None
        if relative_links is not None:
            chosen = [int(k) for k in relative_links]
            if not chosen or any(not 1 <= k <= robot.n_links for k in chosen):
                raise InvalidParameterError(
                    "relative_links", list(relative_links), f"link numbers 1..{robot.n_links}"
                )
            self._relative = np.asarray(chosen, dtype=np.int64) - 1
        self._contact_params = as_struct(
            ContactParams(
                self.sensor_link - 1,
                self._radius,
                _NO_LINKS if self._relative is None else self._relative,
            )
        )
        self.filter_time_constant = finite("filter_time_constant", filter_time_constant)
        if self.filter_time_constant < 0.0:
            raise InvalidParameterError(
                "filter_time_constant", filter_time_constant, "a time >= 0 [s]"
            )
        self._filtered: tuple[float, float] | None = None  # (time, value)
        self._reading_cache: tuple[ControlState, int, float] | None = None
        self.active = False
        self.normal = np.zeros(3)
        self.desired = 0.0
        self.measured = 0.0
        self.last_inertia = float("nan") if inertia is None else float(inertia)
        self._cache: tuple[ControlState, int, tuple[int, np.ndarray, np.ndarray]] | None = None
        self._kinematics_cache: tuple[ControlState, int, tuple] | None = None
        self._advanced: tuple[ControlState | None, int] = (None, -1)  # the last state advanced

    def reset(self) -> None:
        """Forget the first contact, the integral and the filter."""
        self.active = False
        self.normal = np.zeros(3)
        self.integral = 0.0
        self._last_time = None
        self._filtered = None
        self._reading_cache = None
        self._kinematics_cache = None
        self._advanced = (None, -1)

    def contact(self, state: ControlState) -> tuple[int, np.ndarray, np.ndarray]:
        """(joint id, contact point p_c [m], push direction n̂) at this state (cached).

        One compiled call (:func:`~hrsm.control.qp.point_kernel.contact_kinematics_kernel`)
        gives it and the normal kinematics (:meth:`_normal_kinematics`) together; on the
        target's axis (no direction there) n̂ is the history, or a normal of the axis.
        """
        cached = self._cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        starts, ends = state.link_axes()
        axis_start, axis_end = state.target_axis(self.target, self.follow_object)
        work = ContactWork(
            np.empty(3), np.empty(3), np.empty((1, state.nv)), np.empty(1), np.empty(1)
        )
        distance = contact_kinematics_kernel(
            self._contact_params,
            work,
            jacobian_rates(state),
            starts,
            ends,
            state.link_joints,
            np.asarray(axis_start, dtype=float),
            np.asarray(axis_end, dtype=float),
        )
        k = self.sensor_link - 1
        joint = int(state.link_joints[k])
        if distance > 1e-9:
            value = (joint, work.point, work.direction)
            kinematics = (work.rows[0], float(work.rates[0]), float(work.drifts[0]))
            self._kinematics_cache = (state, state.stamp, kinematics)
        else:  # on the target's axis: the history, or any direction normal to the axis
            p_link, _ = closest_points_of_segment_pair(starts[k], ends[k], axis_start, axis_end)
            direction = self.normal
            if not direction @ direction > 0.25:
                axis = axis_end - axis_start
                direction = np.cross(axis, [1.0, 0.0, 0.0])
                if np.linalg.norm(direction) < 1e-9 * np.linalg.norm(axis):
                    direction = np.cross(axis, [0.0, 1.0, 0.0])
                direction = direction / np.linalg.norm(direction)
            value = (joint, p_link + self._radius * direction, direction)
        self._cache = (state, state.stamp, value)
        return value

    def _reading(self, state: ControlState) -> float:
        """F_ext [N]: the sensor reading, low-passed when τ_f > 0 (once per state)."""
        cached = self._reading_cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        raw = self._raw(state)
        value = raw
        if self.filter_time_constant > 0.0:
            if self._filtered is not None and state.time > self._filtered[0]:
                dt = state.time - self._filtered[0]
                previous = self._filtered[1]
                value = previous + dt / (self.filter_time_constant + dt) * (raw - previous)
            elif self._filtered is not None and state.time == self._filtered[0]:
                value = self._filtered[1]
            self._filtered = (state.time, value)
        self._reading_cache = (state, state.stamp, value)
        return value

    def compute_error(self, state: ControlState) -> np.ndarray:
        """F_d − F_ext [N], shape (1,)."""
        return np.array([self.schedule(state.time) - self._reading(state)])

    def compute_jacobian(self, state: ControlState) -> np.ndarray:
        """n̂ᵀ J_p at the contact point, shape (1, nx)."""
        return state.to_x(self._normal_jacobian(state)[None, :])

    def _reference_points(self, state: ControlState) -> list[tuple[int, np.ndarray]]:
        """(joint id, world point) of the midpoints of ``relative_links`` (empty: none)."""
        if self._relative is None:
            return []
        starts, ends = state.link_axes()
        midpoints = 0.5 * (starts[self._relative] + ends[self._relative])
        joints = state.link_joints[self._relative]
        return [(int(j), p) for j, p in zip(joints, midpoints, strict=True)]

    def _normal_kinematics(self, state: ControlState) -> tuple[np.ndarray, float, float]:
        """(n̂ᵀ (J_p − J_c) (nv,), ẋ_n [m/s], n̂ᵀ (J̇_p v − J̇_c v) [m/s²]), once per state.

        The row, the damping, the force law and the inverse dynamics all read these (five
        reads a tick): one compiled call
        (:func:`~hrsm.control.qp.point_kernel.projected_point_kinematics_kernel`, the contact
        point with weight 1 and the reference points with −1/K) on the state's shared
        Jacobian pass; its array form is ``tests/reference/qp_tasks.py``.
        """
        cached = self._kinematics_cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        joint, point, direction = self.contact(state)  # usually with the kinematics
        cached = self._kinematics_cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        reference = self._reference_points(state)
        K = len(reference)
        joints = np.array([joint] + [j for j, _ in reference], dtype=np.int64)
        points = np.array([point] + [p for _, p in reference], dtype=float)
        weights = np.array([1.0] + ([-1.0 / K] * K if K else []))
        rows, rates, drifts = np.empty((1, state.nv)), np.empty(1), np.empty(1)
        projected_point_kinematics_kernel(
            jacobian_rates(state), joints, points, weights, direction[None, :], rows, rates, drifts
        )
        value = (rows[0], float(rates[0]), float(drifts[0]))
        self._kinematics_cache = (state, state.stamp, value)
        return value

    def _normal_jacobian(self, state: ControlState) -> np.ndarray:
        """J_n = n̂ᵀ (J_p − J_c) on the task's joints, shape (nv,) (J_c: see relative_links)."""
        return self._normal_kinematics(state)[0] * self._mask

    def _normal_rate(self, state: ControlState) -> float:
        """ẋ_n = n̂ᵀ (ṗ_c − ċ) [m/s]."""
        return self._normal_kinematics(state)[1]

    def compute_error_rate(self, state: ControlState) -> np.ndarray:
        """−ẋ_n [m/s], shape (1,) (no rate reference: no stiffness)."""
        return np.array([-self._normal_rate(state)])

    def compute_drift(self, state: ControlState) -> np.ndarray:
        """n̂ᵀ (J̇_p v − J̇_c v) [m/s²], shape (1,)."""
        return np.array([self._normal_kinematics(state)[2]])

    def normal_inertia(self, state: ControlState) -> float:
        """M_d [kg]: the given inertia, or Λ_n = (J_n M⁻¹ J_nᵀ)⁻¹ of the arm (natural)."""
        if self.inertia is not None:
            return self.inertia
        J_n = self._normal_jacobian(state)
        mobility = float(J_n @ np.linalg.solve(state.M, J_n))
        return 1.0 / max(mobility, 1e-9)

    def compute_desired_acceleration(self, state: ControlState) -> np.ndarray:
        """ẍ_n,d = (F_d − F_ext − B_d ẋ_n) / M_d [m/s²], shape (1,)."""
        error = self.compute_error(state)
        rate = self.compute_error_rate(state)
        self.last_inertia = self.normal_inertia(state)
        return (error + self.damping * rate) / self.last_inertia

    def _raw(self, state: ControlState) -> float:
        """The sensor's raw reading [N] (0 without a measurement)."""
        measurement = state.measurement
        if measurement is None:
            return 0.0
        return finite("sensor reading", measurement.sensor_force(self.sensor_link))

    def _advance(self, state: ControlState) -> None:
        """Once per state: latch the first contact and integrate F_e (eq. 30)."""
        if self._advanced[0] is state and self._advanced[1] == state.stamp:
            return
        self._advanced = (state, state.stamp)
        measured = self._reading(state)
        self.desired = float(self.schedule(state.time))
        self.measured = measured
        if not self.active and self._raw(state) > self.contact_threshold:
            self.active = True
        if not self.active:
            self._last_time = state.time
            return
        gains = self.force_gains
        if gains is not None and self._last_time is not None and state.time > self._last_time:
            bound = gains.integral_force_limit / gains.ki
            integral = self.integral + (self.desired - measured) * (state.time - self._last_time)
            self.integral = float(min(max(integral, -bound), bound))  # np.clip's value, no dispatch
        self._last_time = state.time
        _, _, self.normal = self.contact(state)

    def compute_residual(self, state: ControlState) -> Residual:
        """The row once the contact is declared; a zero row before (no constraint).

        A = n̂ᵀ J (the task's joints, zero U_b columns), shape (1, nx), and b = ẍ_n,d − n̂ᵀ J̇ v
        [m/s²], shape (1,), from the state's one kinematics evaluation, written into the
        task's own arrays (refilled at each call: copy to keep them). The same operations in
        the same order as the :class:`Task` assembly from e, J, ė, J̇ v
        (``tests/reference/qp_tasks.py``).
        """
        self._advance(state)
        if not self.active:
            return self._zero_residual
        row, rate, drift = self._normal_kinematics(state)
        np.multiply(row, self._mask, out=self._row)
        error = self.schedule(state.time) - self._reading(state)
        self.last_inertia = self.normal_inertia(state)
        self._b[0] = (error + self.damping * -rate) / self.last_inertia - drift
        return self._residual

    def commanded_force(self, state: ControlState) -> float:
        """F_ext + K_fp F_e + K_fi ∫F_e − K_damp ẋ_n [N] (F_ext alone without force gains)."""
        measured = self._reading(state)
        gains = self.force_gains
        if gains is None:
            return measured
        rate = self._normal_rate(state)
        error = self.schedule(state.time) - measured
        return measured + gains.kp * error + gains.ki * self.integral - gains.damping[0] * rate

    def contact_torque(self, state: ControlState) -> np.ndarray | None:
        """τ_c = −J_nᵀ (commanded force) [N m], shape (nv,), once active; None before.

        The measured part acts through the whole chain (it is a physical force on the link);
        the force law's correction through the task's joints. With ``relative_links`` J_n is
        relative, n̂ᵀ (J_p − J_c): the target's push on the link is taken as balanced by the
        wrap's unmeasured contacts (an internal squeeze, as it is for a held free object), so
        the joints before the wrap are not loaded with an unbalanced 10 N.
        """
        self._advance(state)
        if not self.active:
            return None
        J_full = self._normal_kinematics(state)[0]
        measured = self._reading(state)
        correction = self.commanded_force(state) - measured
        return -measured * J_full - correction * (J_full * self._mask)

    def signals(self) -> dict[str, float | bool | np.ndarray]:
        """``<name>_force_desired``, ``_force_measured`` [N], ``_contact_active``, ``_normal``."""
        return {
            f"{self.name}_force_desired": self.desired,
            f"{self.name}_force_measured": self.measured,
            f"{self.name}_contact_active": self.active,
            f"{self.name}_normal": self.normal.copy(),
            f"{self.name}_inertia": self.last_inertia,
            f"{self.name}_force_integral": self.integral,
        }

    def _label(self) -> str:
        return f"link {self.sensor_link} on {self.target.name!r}"
