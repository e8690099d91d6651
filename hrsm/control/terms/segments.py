"""The segments' term of eq. (64): PD through P and the hybrid force law through I − P.

    Σ_segments [P (M (q̈_H + K_p1 (q_d − q) + K_d1 (q̇_H − q̇))) + (I − P) Jᵀ (F_d + K_fp F_e
                + K_fi ∫F_e − K_damp ν)]                                         (33), (34)

per segment, by the compiled law of :mod:`hrsm.control.hybrid` (one ``SegmentParams`` and
``SegmentWork`` per segment, built here). A segment switches from eq. (33) to eq. (34) the
first time its sensor reads more than ``ForceTaskConfig.contact_threshold`` [N] (latched).

Options (all off by default): ``ForceTaskConfig.approach_speed`` bounds eq. (33)'s
pre-contact drive (the PI output limited to f_d − (f_d / v_a − k_n) v_n, k_n = n̂ᵀ K_damp n̂);
``SegmentConfig.impedance_sensing = "segment"`` reads τ_ext of eq. (23) from every impedance
link's sensor; ``PaperControllerConfig.force_control = False`` leaves the PD through P = I.
Beyond the paper: ``ForceTaskConfig.law = "target_impedance"``, ``SegmentConfig.skin``
(skin damping) and ``PaperControllerConfig.projector_mass = "full"`` (the laws in
:mod:`hrsm.control.hybrid`; with it, the other segments' motion torques are part of the force
segment's full projection once its force task is active).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from hrsm.control import hybrid
from hrsm.control.hybrid import ACTIVE, BOUNDED, EXTERNAL, LATCHED, STEP_OK
from hrsm.control.paper_config import PaperControllerConfig, SegmentConfig
from hrsm.control.state import ControlState, link_dof_support
from hrsm.control.terms.base import Term
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import quaternion_to_matrix
from hrsm.interface import Measurement
from hrsm.jit import as_struct
from hrsm.model.robot import Robot

__all__ = ["SegmentsTerm"]

#: What a failed :func:`~hrsm.control.hybrid.segment_step` met: (field, allowed).
_FAILURES = {
    hybrid.STEP_NOT_SPD: ("M_joints block of joints", "an SPD block of M"),
    hybrid.STEP_NON_FINITE: ("A M̂⁻¹ Aᵀ of joints", "a finite n̂ and J_p"),
    hybrid.STEP_NON_FINITE_FORCE: ("force input (f_d, f_ext, dt, bound)", "finite values"),
}


_KEYS = ("force_desired", "force_measured", "force_integral", "contact_active", "normal")
_KEYS += ("impedance_dq", "impedance_dq_rate", "effective_mass", "decoupling_ratio", "skin_gaps")


class _Segment(NamedTuple):
    """A segment's configuration, its law's NamedTuples and their structs (the kernels')."""

    config: SegmentConfig
    name: str
    params: hybrid.SegmentParams
    work: hybrid.SegmentWork
    structs: tuple[Any, Any]
    keys: tuple[str, ...]


def _sensor_reading(measurement: Measurement, link: int) -> float:
    """``measurement.sensor_force(link)`` (the first sensor on the link), looked up in a list."""
    links = measurement.sensor_links.tolist()
    if link in links:
        return float(measurement.sensor_forces[links.index(link)])
    return measurement.sensor_force(link)  # raises, naming the link


def _skin_target(measurement: Measurement, axis, follow_object: bool) -> np.ndarray:
    """Rows: axis start, end, o, v_o, ω (world) of the target, (5, 3).

    A still target unless it is the followed, observed object.
    """
    target = np.zeros((5, 3))
    target[0], target[1] = axis
    pose, twist = measurement.object_pose, measurement.object_twist
    if follow_object and pose is not None and twist is not None:
        rotation = quaternion_to_matrix(pose[3:7])
        target[2] = pose[:3]
        target[3] = rotation @ twist[:3]
        target[4] = rotation @ twist[3:]
    return target


def _check(config: PaperControllerConfig, n: int) -> list[str]:
    """The segments' names; raise unless they partition 1..n, distinctly named."""
    owner: dict[int, int] = {}
    for index, segment in enumerate(config.segments):
        sensor = segment.force.sensor_link if segment.force is not None else 1
        if segment.skin is not None and max(segment.skin.links) > n:
            raise InvalidParameterError(
                f"segments[{index}].skin.links", segment.skin.links, f"links in 1..{n}"
            )
        for joint in segment.joints:
            if joint > n or joint in owner or sensor > n:
                raise InvalidParameterError(
                    f"segments[{index}].joints/force.sensor_link",
                    (segment.joints, sensor),
                    f"joints and a link in 1..{n}, not already in segments[{owner.get(joint)}]",
                )
            owner[joint] = index
    missing = sorted(set(range(1, n + 1)) - set(owner))
    if missing:
        raise InvalidParameterError(
            "segments", [s.joints for s in config.segments], f"a partition of 1..{n} ({missing})"
        )
    names = [s.name or f"seg{i + 1}" for i, s in enumerate(config.segments)]
    if len(set(names)) != len(names):
        raise InvalidParameterError("segments.name", names, "distinct names")
    return names


class SegmentsTerm(Term):
    """Eqs. (31)-(34) on every segment, with the joint reference and the force tasks.

    Args:
        robot: The arm.
        config: The controller's configuration (segments, reference, law options).

    Signals: per force segment ``<name>_force_desired``, ``_force_measured``,
    ``_force_integral``, ``_contact_active``, ``_normal``, with an impedance
    ``_impedance_dq``, ``_impedance_dq_rate``, with ``log_decoupling`` or the full projector
    ``_effective_mass`` (Λ [kg]) and ``_decoupling_ratio`` (ρ), with skin damping
    ``_skin_gaps`` (g_k [m]); ``reference_q``, ``reference_v``.
    """

    def __init__(self, robot: Robot, config: PaperControllerConfig) -> None:
        self.config = config
        self.n_links = n = robot.n_links
        support = (robot.joint_v_indices, link_dof_support(robot))
        radius = float(robot.arm.link.capsule_radius)
        self._segments = []
        for segment, name in zip(config.segments, _check(config, n), strict=True):
            params, work = hybrid.segment_law(segment, config, support, radius)
            structs = (as_struct(params), as_struct(work))
            keys = tuple(f"{name}_{key}" for key in _KEYS)
            self._segments.append(_Segment(segment, name, params, work, structs, keys))
        self._joints = np.zeros((5, n))  # q_d, q̇_d, q̈_d, q, q̇
        self._command = np.zeros(n)
        self.reset()

    def reset(self) -> None:
        """No contact, zero force integrals and impedance states, no previous time."""
        self._signals: dict[str, Any] = {}
        for segment in self._segments:
            for array in segment.work:
                array[...] = 0
            self._record(segment, 0.0, 0.0)
        self._signals["reference_q"] = np.zeros(self.n_links)
        self._signals["reference_v"] = np.zeros(self.n_links)
        self._previous_time: float | None = None
        self._rows: tuple[np.ndarray, ...] = ()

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
            InvalidStateError: A non-finite force input or time step, a block of M that is
                not SPD, a non-finite contact Jacobian.
        """
        t = state.time
        dt = 0.0 if self._previous_time is None else max(t - self._previous_time, 0.0)
        self._previous_time = t
        joints, command = self._joints, self._command
        joints[0], joints[1], joints[2] = self.config.reference.evaluate(t)
        joints[3], joints[4] = measurement.joint_angles, measurement.joint_rates
        self._signals["reference_q"], self._signals["reference_v"] = (
            joints[0].copy(),
            joints[1].copy(),
        )
        for segment in self._segments:
            hybrid.segment_command_step(*segment.structs, joints, command)
        torque = np.zeros(self.n_links)
        rows, inputs = [], []
        for segment in self._segments:
            forces = (0.0, 0.0)
            if segment.config.force is not None:
                forces = self._force_task(state, measurement, segment, t)
                if self.config.force_control:
                    rows.append(segment.work.row.copy())
            inputs.append(forces)
        # a full-mass projection, once active, covers every joint's motion torque
        full = any(s.params.full_mass and s.work.flags[ACTIVE] for s in self._segments)
        for segment, forces in zip(self._segments, inputs, strict=True):
            if full and segment.config.force is None:
                continue
            segment.work.force_input[:3] = (*forces, dt)
            M, h = state.M_joints, state.h_joints
            status = hybrid.segment_step(*segment.structs, M, h, joints, command, torque)
            if status != STEP_OK:
                field, allowed = _FAILURES[status]
                value = segment.config.joints
                if status == hybrid.STEP_NON_FINITE_FORCE:
                    value = tuple(segment.work.force_input.tolist())
                raise InvalidStateError(f"{segment.name} {field}", value, allowed)
            self._record(segment, *forces)
        self._rows = tuple(rows)
        return torque

    def _force_task(self, state, measurement, segment: _Segment, t: float) -> tuple[float, float]:
        """The force task's geometry, latch, mode and skin torque of the tick; (f_d, f_ext)."""
        task, work, config = segment.config.force, segment.work, self.config
        desired = task.schedule(t)
        measured = _sensor_reading(measurement, task.sensor_link)
        axis = state.target_axis(task.target, task.follow_object)
        link = state.link_axis(task.sensor_link)
        hybrid.contact_geometry_step(*segment.structs, *link, *axis, state.joint_jacobians, state.v)
        flags = work.flags
        flags[LATCHED] = flags[LATCHED] or measured > task.contact_threshold
        approach = (
            task.approach_speed is not None and not flags[LATCHED] and t >= task.approach_start
        )
        active = config.force_control and (
            config.force_before_contact or flags[LATCHED] or approach
        )
        flags[ACTIVE], flags[BOUNDED] = active, active and approach
        flags[EXTERNAL] = active and segment.params.skin_links.size > 0
        if flags[BOUNDED]:  # f_d − (f_d / v_a − k_n) v_n
            n = work.normal
            k_normal = float(n @ (segment.params.force_damping[:3] * n))
            speed = float(n @ work.velocity[:3])
            work.force_input[3] = desired - (desired / task.approach_speed - k_normal) * speed
        if flags[EXTERNAL]:
            links = (segment.params.skin_links + 1).tolist()
            readings = np.array([_sensor_reading(measurement, k) for k in links])
            starts, ends = state.link_axes()
            jacobian = state.joint_jacobians
            hybrid.skin_torque_step(*segment.structs, starts, ends, *axis, jacobian, readings)
        if segment.params.damped_links.size:
            starts, ends = state.link_axes()
            target = _skin_target(measurement, axis, task.follow_object)
            hybrid.skin_damping_step(
                *segment.structs, starts, ends, target, state.joint_jacobians, state.v
            )
        return desired, measured

    def _record(self, segment: _Segment, desired: float, measured: float) -> None:
        """The force task's signals of the tick (none for a segment without one)."""
        if segment.config.force is None:
            return
        work, keys, signals = segment.work, segment.keys, self._signals
        signals[keys[0]], signals[keys[1]] = desired, measured
        signals[keys[2]] = float(work.integral[0]) if work.flags[ACTIVE] else 0.0
        signals[keys[3]] = bool(work.flags[LATCHED])
        signals[keys[4]] = work.normal.copy()
        if segment.params.impedance:
            signals[keys[5]], signals[keys[6]] = work.dq.copy(), work.dq_rate.copy()
        if segment.params.decoupling:
            signals[keys[7]] = float(work.decoupling[0]) if work.flags[ACTIVE] else 0.0
            signals[keys[8]] = float(work.decoupling[1]) if work.flags[ACTIVE] else 0.0
        if segment.params.damped_links.size:
            signals[keys[9]] = work.skin_gaps.copy()
