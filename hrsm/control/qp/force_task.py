"""The contact-force task of a leaning segment: eq. (23) along the contact normal.

The paper's hybrid impedance (eqs. 15, 23-25) asks the leaning segment to behave, in the
force-controlled direction, as a mass-damper driven by the force error:

    M_d ẍ_n + B_d ẋ_n = F_d − F_ext                                                 (15), (23)

with no stiffness (F_ext → F_d at rest). As an acceleration task of one row, for the contact
point p_c of the sensor link and the unit push direction n̂:

    n̂ᵀ (J_p v̇ + J̇_p v) = (F_d(t) − F_ext − B_d n̂ᵀ ṗ_c) / M_d

Desired inertia. By default M_d is the arm's own inertia along the normal, the operational
space mass Λ_n = (J_n M⁻¹ J_nᵀ)⁻¹ with J_n = n̂ᵀ J_p (``inertia=None``, "natural"): the row
then asks for the torque J_nᵀ (F_d − F_ext − B_d ẋ_n), and with the measured F_ext added by
the inverse dynamics (below) the link pushes with F_d − B_d ẋ_n: F_ext → F_d at rest, without
an integral, and a free link approaches at F_d / B_d (eq. 16: 5 mm/s for the paper's 10 N and
2000 N s/m). A fixed M_d ≫ Λ_n (the paper's M_H,d = 100 or 400 read along the normal, Λ_n
being a few kg) divides the loop gain by M_d / Λ_n: measured in scenario 2 with M_d = 400, the
grip force drifted to 59 N against its 10 N target.

The task is switched on at the first contact (the sensor reading above
``contact_threshold``, latched), as the paper controller switches from eq. (33) to (34). Until
then its row is zero and the lower levels (the joint trajectory) bring the link to the target.

Contact geometry. The controller does not know the true contact point: as the paper
controller does, the closest points of the sensor link's axis segment and of the target
cylinder's axis give n̂ (from the link towards the target's axis) and p_c = (link-axis point)
+ r_link n̂. A followed object's axis comes from ``measurement.object_pose``.

Measured contact force. From the first contact on, the sensor's reading f enters the inverse
dynamics: the target pushes the link with −f n̂ at p_c, so τ_c = −f J_pᵀ n̂ is added to
:attr:`QPState.contact_torque` (:meth:`ContactForceTask.contact_torque`). Contacts without a
sensor (the other wrapped links) are not measured and act as disturbances on the lower levels.

Units: forces [N], M_d [kg], B_d [N s/m]; the row in [m/s²].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hrsm.control.attitude import quaternion_to_matrix
from hrsm.control.avoidance import closest_points_of_segment_pair
from hrsm.control.gains import ForceSchedule
from hrsm.control.qp.state import QPState
from hrsm.control.qp.tasks import Residual, Task
from hrsm.errors import InvalidParameterError
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder
from hrsm.validation import finite, positive

__all__ = ["ContactForceTask", "target_axis"]


def target_axis(cylinder: Cylinder, follow: bool, state: QPState) -> tuple[np.ndarray, np.ndarray]:
    """World end points [m] of a cylinder's axis: observed when ``follow`` and a pose is measured.

    Args:
        cylinder: The target (its pose at construction is the fallback).
        follow: Read the axis from ``state.measurement.object_pose`` when there is one.
        state: The state of this tick.

    Returns:
        (start, end), shape (3,) each.
    """
    measurement = state.measurement
    pose = None if measurement is None else measurement.object_pose
    if follow and pose is not None:
        axis = quaternion_to_matrix(pose[3:7])[:, 2]
        center = np.asarray(pose[:3], dtype=float)
    else:
        axis = np.asarray(cylinder.axis, dtype=float)
        center = np.asarray(cylinder.center, dtype=float)
    half = 0.5 * cylinder.length * axis
    return center - half, center + half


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
        joints: The leaning segment's joints (1-based) that realise the row, default all (and
            the base). The paper's force law acts through the segment's joints only (eq. 30 on
            J_sec1); restricted, the row reads "these joints' share of the normal
            acceleration", and the other joints are left to the lower levels.
        filter_time_constant: τ_f [s] of a first-order low-pass on the sensor reading (0: none).
            With M_d = Λ_n of a few kg, 0.5 N of sensor noise asks for ~0.1 m/s² of
            acceleration noise.
        weight: Weight in its level.

    Attributes:
        active: Whether the first contact has been declared.
        normal: The last push direction n̂ (world), shape (3,).
        desired, measured: F_d and F_ext of the last tick [N].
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
        joints: Sequence[int] | None = None,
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
        self.contact_threshold = positive("contact_threshold", contact_threshold)
        self._radius = float(robot.arm.link.capsule_radius)
        self._frame = robot.link_frame_ids[self.sensor_link - 1]
        self._nx = robot.nv + (3 if robot.base_v_slice.stop > 0 else 0)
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
        self.filter_time_constant = finite("filter_time_constant", filter_time_constant)
        if self.filter_time_constant < 0.0:
            raise InvalidParameterError(
                "filter_time_constant", filter_time_constant, "a time >= 0 [s]"
            )
        self._filtered: tuple[float, float] | None = None  # (time, value)
        self._reading_cache: tuple[QPState, int, float] | None = None
        self.active = False
        self.normal = np.zeros(3)
        self.desired = 0.0
        self.measured = 0.0
        self.last_inertia = float("nan") if inertia is None else float(inertia)
        self._cache: tuple[QPState, int, tuple[int, np.ndarray, np.ndarray]] | None = None

    def reset(self) -> None:
        """Forget the first contact and the filter."""
        self.active = False
        self.normal = np.zeros(3)
        self._filtered = None
        self._reading_cache = None

    # ------------------------------------------------------------------ geometry
    def contact(self, state: QPState) -> tuple[int, np.ndarray, np.ndarray]:
        """(joint id, contact point p_c [m], push direction n̂) at this state (cached)."""
        cached = self._cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        starts, ends = state.link_axes()
        k = self.sensor_link - 1
        axis_start, axis_end = target_axis(self.target, self.follow_object, state)
        p_link, p_axis = closest_points_of_segment_pair(starts[k], ends[k], axis_start, axis_end)
        offset = p_axis - p_link
        distance = float(np.sqrt(offset @ offset))
        if distance > 1e-9:
            direction = offset / distance
        elif self.normal @ self.normal > 0.25:
            direction = self.normal
        else:  # on the target's axis, no history: any direction normal to the axis
            axis = axis_end - axis_start
            direction = np.cross(axis, [1.0, 0.0, 0.0])
            if np.linalg.norm(direction) < 1e-9 * np.linalg.norm(axis):
                direction = np.cross(axis, [0.0, 1.0, 0.0])
            direction = direction / np.linalg.norm(direction)
        joint = int(state.link_joints[k])
        value = (joint, p_link + self._radius * direction, direction)
        self._cache = (state, state.stamp, value)
        return value

    def _reading(self, state: QPState) -> float:
        """F_ext [N]: the sensor reading, low-passed when τ_f > 0 (once per state)."""
        cached = self._reading_cache
        if cached is not None and cached[0] is state and cached[1] == state.stamp:
            return cached[2]
        measurement = state.measurement
        raw = (
            0.0
            if measurement is None
            else finite("sensor reading", measurement.sensor_force(self.sensor_link))
        )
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

    # ------------------------------------------------------------------ task contract
    def compute_error(self, state: QPState) -> np.ndarray:
        """F_d − F_ext [N], shape (1,)."""
        return np.array([self.schedule(state.time) - self._reading(state)])

    def compute_jacobian(self, state: QPState) -> np.ndarray:
        """n̂ᵀ J_p at the contact point, shape (1, nx)."""
        return state.to_x(self._normal_jacobian(state)[None, :])

    def _normal_jacobian(self, state: QPState) -> np.ndarray:
        """J_n = n̂ᵀ J_p on the task's joints, shape (nv,)."""
        joint, point, direction = self.contact(state)
        return (direction @ state.point_jacobian(joint, point)) * self._mask

    def compute_error_rate(self, state: QPState) -> np.ndarray:
        """−ẋ_n = −n̂ᵀ ṗ_c [m/s], shape (1,) (no rate reference: no stiffness)."""
        joint, point, direction = self.contact(state)
        return np.array([-(direction @ state.point_velocity(joint, point))])

    def compute_drift(self, state: QPState) -> np.ndarray:
        """n̂ᵀ J̇_p v [m/s²], shape (1,)."""
        joint, point, direction = self.contact(state)
        return np.array([direction @ state.point_drift(joint, point)])

    def normal_inertia(self, state: QPState) -> float:
        """M_d [kg]: the given inertia, or Λ_n = (J_n M⁻¹ J_nᵀ)⁻¹ of the arm (natural)."""
        if self.inertia is not None:
            return self.inertia
        J_n = self._normal_jacobian(state)
        mobility = float(J_n @ np.linalg.solve(state.M, J_n))
        return 1.0 / max(mobility, 1e-9)

    def compute_desired_acceleration(self, state: QPState) -> np.ndarray:
        """ẍ_n,d = (F_d − F_ext − B_d ẋ_n) / M_d [m/s²], shape (1,)."""
        error = self.compute_error(state)
        rate = self.compute_error_rate(state)
        self.last_inertia = self.normal_inertia(state)
        return (error + self.damping * rate) / self.last_inertia

    def compute_residual(self, state: QPState) -> Residual:
        """The row once the contact is declared; a zero row before (no constraint)."""
        measured = self._reading(state)
        self.desired = float(self.schedule(state.time))
        self.measured = measured
        if not self.active and measured > self.contact_threshold:
            self.active = True
        if not self.active:
            return Residual(np.zeros((1, self._nx)), np.zeros(1))
        _, _, self.normal = self.contact(state)
        return super().compute_residual(state)

    def contact_torque(self, state: QPState) -> np.ndarray | None:
        """τ_c = −F_ext J_pᵀ n̂ [N m], shape (nv,), once active; None before."""
        if not self.active:
            return None
        joint, point, direction = self.contact(state)
        return -self._reading(state) * (direction @ state.point_jacobian(joint, point))

    def signals(self) -> dict[str, float | bool | np.ndarray]:
        """``<name>_force_desired``, ``_force_measured`` [N], ``_contact_active``, ``_normal``."""
        return {
            f"{self.name}_force_desired": self.desired,
            f"{self.name}_force_measured": self.measured,
            f"{self.name}_contact_active": self.active,
            f"{self.name}_normal": self.normal.copy(),
            f"{self.name}_inertia": self.last_inertia,
        }

    def _label(self) -> str:
        return f"link {self.sensor_link} on {self.target.name!r}"
