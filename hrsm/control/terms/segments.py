"""The segments' term of eq. (64): PD through P and the hybrid force law through I − P.

    Σ_segments [P (M (q̈_H + K_p1 (q_d − q) + K_d1 (q̇_H − q̇))) + (I − P) Jᵀ (F_d + K_fp F_e
                + K_fi ∫F_e − K_damp ν)]                                         (33), (34)

per segment, by the compiled law of :mod:`hrsm.control.hybrid` (its ``SegmentParams`` and
``SegmentWork`` built here once per segment). The segments share one computed torque
M q̈_cmd: each adds the inertial coupling M_so q̈_cmd,o of the others' commanded accelerations.

Contact direction: the closest points of the sensor link's axis and the target cylinder's
axis give n̂ (link → axis) and p_c = (link-axis point) + r_link n̂; A = n̂ᵀ J_lin(p_c),
F_d = [f_d n̂; 0], F_ext = [f_ext n̂; 0]. A segment switches from eq. (33) to eq. (34) the
first time its sensor reads more than ``ForceTaskConfig.contact_threshold`` [N] (latched).

Options (all off by default): ``ForceTaskConfig.approach_speed`` bounds eq. (33)'s
pre-contact drive (the PI output limited to f_d − (f_d / v_a − k_n) v_n);
``SegmentConfig.impedance_sensing = "segment"`` reads τ_ext of eq. (23) from every impedance
link's sensor along its own push direction; ``PaperControllerConfig.force_control = False``
leaves the PD through P = I alone (no force law, no impedance).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hrsm.control import hybrid
from hrsm.control.hybrid import ACTIVE, BOUNDED, EXTERNAL, LATCHED, STEP_OK, segment_law
from hrsm.control.paper_config import PaperControllerConfig, SegmentConfig
from hrsm.control.state import ControlState, link_dof_support
from hrsm.control.terms.base import Term
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.interface import Measurement
from hrsm.jit import as_struct
from hrsm.model.robot import Robot

__all__ = ["SegmentsTerm"]

_FAILURES = {
    hybrid.STEP_NOT_SPD: ("M_joints", "a segment's block not SPD", "an SPD mass matrix"),
    hybrid.STEP_NON_FINITE: ("contact", "A M̂⁻¹ Aᵀ not finite", "a finite n̂ and J_p"),
}


@dataclass
class _Segment:
    """One segment: its configuration, its law as NamedTuples and as the kernels' structs."""

    config: SegmentConfig
    name: str
    params: hybrid.SegmentParams
    work: hybrid.SegmentWork
    kernel_params: Any = None
    kernel_work: Any = None


def _sensor_reading(measurement: Measurement, link: int) -> float:
    """``measurement.sensor_force(link)`` (the first sensor on the link), looked up in a list."""
    links = measurement.sensor_links.tolist()
    if link in links:
        return float(measurement.sensor_forces[links.index(link)])
    return measurement.sensor_force(link)  # raises, naming the link


def _check_partition(config: PaperControllerConfig, n: int) -> None:
    """Segments partition 1..n with distinct names; sensor links in 1..n."""
    owner: dict[int, int] = {}
    for index, segment in enumerate(config.segments):
        for joint in segment.joints:
            if joint > n or joint in owner:
                raise InvalidParameterError(
                    f"segments[{index}].joints",
                    segment.joints,
                    f"joints in 1..{n}, not already in segments[{owner.get(joint)}]",
                )
            owner[joint] = index
        if segment.force is not None and segment.force.sensor_link > n:
            raise InvalidParameterError(
                f"segments[{index}].force.sensor_link", segment.force.sensor_link, f"1..{n}"
            )
    missing = sorted(set(range(1, n + 1)) - set(owner))
    if missing:
        raise InvalidParameterError(
            "segments",
            [s.joints for s in config.segments],
            f"a partition of 1..{n} (joints {missing} are in no segment)",
        )
    names = [s.name or f"seg{i + 1}" for i, s in enumerate(config.segments)]
    if len(set(names)) != len(names):
        raise InvalidParameterError("segments.name", names, "distinct names")


class SegmentsTerm(Term):
    """Eqs. (31)-(34) on every segment, with the joint reference and the force tasks.

    Args:
        robot: The arm.
        config: The controller's configuration (segments, reference, law options).

    Signals: per force segment ``<name>_force_desired``, ``_force_measured``,
    ``_force_integral``, ``_contact_active``, ``_normal`` and (with an impedance)
    ``_impedance_dq``, ``_impedance_dq_rate``; ``reference_q``, ``reference_v``.
    """

    def __init__(self, robot: Robot, config: PaperControllerConfig) -> None:
        self.config = config
        self.n_links = n = robot.n_links
        _check_partition(config, n)
        support = (robot.joint_v_indices, link_dof_support(robot))
        forced = config.force_control
        self._segments = []
        for index, segment in enumerate(config.segments):
            task = segment.force if forced else None
            impedance = segment.impedance if (config.impedance and task is not None) else None
            skin = (
                segment.impedance.joints
                if impedance and segment.impedance_sensing == "segment"
                else ()
            )
            params, work = segment_law(
                np.asarray(segment.joints) - 1,
                segment.position,
                support,
                force=None if task is None else task.gains,
                impedance=impedance,
                sensor_link=0 if segment.force is None else segment.force.sensor_link,
                skin=tuple(skin),
                bias_compensation=config.bias_compensation,
                corrected_position=config.corrected_position,
                damping_threshold=config.damping_threshold,
                link_radius=float(robot.arm.link.capsule_radius),
            )
            name = segment.name or f"seg{index + 1}"
            self._segments.append(
                _Segment(segment, name, params, work, as_struct(params), as_struct(work))
            )
        self._joints = np.zeros((5, n))  # q_d, q̇_d, q̈_d, q, q̇
        self._command = np.zeros(n)
        self._previous_time: float | None = None
        self._rows: tuple[np.ndarray, ...] = ()
        self._signals: dict[str, Any] = {}
        self.reset()

    # ------------------------------------------------------------------ Term
    def reset(self) -> None:
        """No contact, zero force integrals and impedance states, no previous time."""
        signals: dict[str, Any] = {}
        for segment in self._segments:
            for array in segment.work:
                array[...] = 0
            if segment.config.force is not None:
                signals.update(self._record(segment, 0.0, 0.0))
        signals["reference_q"] = np.zeros(self.n_links)
        signals["reference_v"] = np.zeros(self.n_links)
        self._signals = signals
        self._previous_time = None
        self._rows = ()

    def signals(self) -> dict[str, Any]:
        """The force tasks' and the reference's values of the last tick (class docstring)."""
        return self._signals

    def summary(self) -> dict[str, Any]:
        """``<segment>_contact_latched`` per force segment: its first contact was declared."""
        return {
            f"{s.name}_contact_latched": bool(s.work.flags[LATCHED])
            for s in self._segments
            if s.config.force is not None
        }

    @property
    def primary_rows(self) -> tuple[np.ndarray, ...]:
        """n̂ᵀ J_lin(p_c) of each force task (its constraint row A), shape (n_links,) each."""
        return self._rows

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """Σ over segments of the hybrid law's torque [N m], shape (n_links,).

        Raises:
            InvalidStateError: A non-finite force input or time step, a mass-matrix block
                that is not SPD, a non-finite contact Jacobian.
        """
        t = state.time
        dt = 0.0 if self._previous_time is None else max(t - self._previous_time, 0.0)
        self._previous_time = t
        reference = self.config.reference.evaluate(t)
        joints, command = self._joints, self._command
        joints[0], joints[1], joints[2] = reference
        joints[3], joints[4] = measurement.joint_angles, measurement.joint_rates
        self._signals["reference_q"] = joints[0].copy()
        self._signals["reference_v"] = joints[1].copy()
        for segment in self._segments:
            hybrid.segment_command_step(segment.kernel_params, segment.kernel_work, joints, command)
        torque = np.zeros(self.n_links)
        rows = []
        for segment in self._segments:
            desired = measured = 0.0
            if segment.config.force is not None:
                desired, measured = self._force_task(state, measurement, segment, t)
                if self.config.force_control:
                    rows.append(segment.work.row.copy())
            segment.work.force_input[:3] = desired, measured, dt
            status = hybrid.segment_step(
                segment.kernel_params,
                segment.kernel_work,
                state.M_joints,
                state.h_joints,
                joints,
                command,
                torque,
            )
            if status != STEP_OK:
                self._raise(segment, status)
            if segment.config.force is not None:
                self._signals.update(self._record(segment, desired, measured))
        self._rows = tuple(rows)
        return torque

    def _force_task(self, state, measurement, segment: _Segment, t: float) -> tuple[float, float]:
        """The force task's geometry, latch, mode and skin torque of the tick; (f_d, f_ext)."""
        task, work, config = segment.config.force, segment.work, self.config
        desired = task.schedule(t)
        measured = _sensor_reading(measurement, task.sensor_link)
        axis_start, axis_end = state.target_axis(task.target, task.follow_object)
        link_start, link_end = state.link_axis(task.sensor_link)
        hybrid.contact_geometry_step(
            segment.kernel_params,
            segment.kernel_work,
            link_start,
            link_end,
            axis_start,
            axis_end,
            state.joint_jacobians,
            state.v,
        )
        flags = work.flags
        if not flags[LATCHED] and measured > task.contact_threshold:
            flags[LATCHED] = True
        latched = bool(flags[LATCHED])
        approach = task.approach_speed is not None and not latched and t >= task.approach_start
        flags[ACTIVE] = config.force_control and (
            config.force_before_contact or latched or approach
        )
        flags[BOUNDED] = flags[ACTIVE] and approach
        flags[EXTERNAL] = flags[ACTIVE] and segment.params.skin_links.size > 0
        if flags[BOUNDED]:  # f_d − (f_d / v_a − k_n) v_n, k_n = n̂ᵀ K_damp,lin n̂
            direction = work.normal
            damping = segment.params.force_damping[:3]
            k_normal = float(direction @ (damping * direction))
            speed = float(direction @ work.velocity[:3])
            work.force_input[3] = (
                desired - (desired / float(task.approach_speed) - k_normal) * speed
            )
        if flags[EXTERNAL]:
            links = segment.params.skin_links + 1
            readings = np.array([_sensor_reading(measurement, int(k)) for k in links])
            starts, ends = state.link_axes()
            hybrid.skin_torque_step(
                segment.kernel_params,
                segment.kernel_work,
                starts,
                ends,
                axis_start,
                axis_end,
                state.joint_jacobians,
                readings,
            )
        return desired, measured

    def _raise(self, segment: _Segment, status: int) -> None:
        if status == hybrid.STEP_NON_FINITE_FORCE:
            desired, measured, dt, bound = segment.work.force_input.tolist()
            raise InvalidStateError(
                f"{segment.name} force input (f_d, f_ext, dt, bound)",
                (desired, measured, dt, bound),
                "finite values",
            )
        field, value, allowed = _FAILURES[status]
        raise InvalidStateError(f"{segment.name} {field}", value, allowed)

    @staticmethod
    def _record(segment: _Segment, desired: float, measured: float) -> dict[str, Any]:
        work, name = segment.work, segment.name
        active = bool(work.flags[ACTIVE])
        signals = {
            f"{name}_force_desired": desired,
            f"{name}_force_measured": measured,
            f"{name}_force_integral": float(work.integral[0]) if active else 0.0,
            f"{name}_contact_active": bool(work.flags[LATCHED]),
            f"{name}_normal": work.normal.copy(),
        }
        if segment.params.impedance:
            signals[f"{name}_impedance_dq"] = work.dq.copy()
            signals[f"{name}_impedance_dq_rate"] = work.dq_rate.copy()
        return signals
