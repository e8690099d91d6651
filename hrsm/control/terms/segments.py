"""The segments' term of eq. (64): PD through P and the hybrid force law through I − P.

    Σ_segments [P (M (q̈_H + K_p1 (q_d − q) + K_d1 (q̇_H − q̇))) + (I − P) Jᵀ (F_d + K_fp F_e
                + K_fi ∫F_e − K_damp ν)]                                         (33), (34)

per segment, by :class:`~hrsm.control.hybrid.SegmentHybridLaw`. The segments share one
computed torque M q̈_cmd: each adds the inertial coupling M_so q̈_cmd,o of the others'
commanded accelerations (the block-diagonal M alone destabilises the arm).

Contact direction. The controller does not know the true contact point: the closest points of
the sensor link's axis and the target cylinder's axis give the push direction n̂ (from the
link towards the axis) and p_c = (link-axis point) + r_link n̂. The Pfaffian constraint is
A = n̂ᵀ J_lin(p_c), F_d = [f_d n̂; 0], F_ext = [f_ext n̂; 0].

First contact. A segment switches from eq. (33) to eq. (34) the first time its sensor reads
more than ``ForceTaskConfig.contact_threshold`` [N] (latched).

Compiled per tick (:mod:`hrsm.control.hybrid_kernel`): the force task's geometry and point
Jacobian (one call per force segment) and each segment's law (one call for q̈_cmd, one for
the projector, PD, force law and impedance step), on preallocated buffers; the array law of
:class:`~hrsm.control.hybrid.SegmentHybridLaw` is the tests' reference and runs instead
where the kernel does not apply (a full M_H,d, non-finite inputs, M̂ not SPD).

Options (all off by default): ``ForceTaskConfig.approach_speed`` bounds eq. (33)'s
pre-contact drive (the PI output limited to k_n v_a along n̂); ``SegmentConfig.
impedance_sensing = "segment"`` reads τ_ext of eq. (23) from every impedance link's sensor,
each along its own estimated push direction; ``PaperControllerConfig.force_control = False``
leaves the PD through P = I alone (no force law, no impedance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hrsm.control.gains import index_or_slice
from hrsm.control.hybrid import ContactTask, SegmentHybridLaw
from hrsm.control.hybrid_kernel import (
    KERNEL_OK,
    contact_task_kernel,
    segment_command_kernel,
    segment_hybrid_kernel,
)
from hrsm.control.impedance import SegmentedImpedance
from hrsm.control.paper_config import ForceTaskConfig, PaperControllerConfig, SegmentConfig
from hrsm.control.projection import MassSolver
from hrsm.control.state import ControlState
from hrsm.control.terms.base import Term
from hrsm.control.trajectory import Reference
from hrsm.errors import InvalidParameterError
from hrsm.geometry import closest_points_of_segment_pair
from hrsm.interface import Measurement
from hrsm.model.robot import Robot

__all__ = ["SegmentsTerm"]


@dataclass
class _Segment:
    """One segment: its frozen indexing and its law (which holds the run-time state)."""

    config: SegmentConfig
    name: str
    local: np.ndarray  # 0-based joint positions in the arm's joint vector
    law: SegmentHybridLaw
    impedance_size: int
    # indexing, precomputed (slices where the joints are consecutive: views, no copies)
    at: np.ndarray | slice = field(default_factory=lambda: slice(0, 0))
    others: np.ndarray | slice = field(default_factory=lambda: slice(0, 0))
    has_others: bool = False
    block: tuple[Any, ...] = ()  # M[block] = M_ss
    coupling: tuple[Any, ...] = ()  # M[coupling] = M_so
    whole_arm: bool = False  # the segment is the whole arm: M_ss = M
    skin: tuple[int, ...] = ()  # links read into τ_ext (impedance_sensing = "segment")
    # run-time state besides the law's: the last push direction n̂
    normal: np.ndarray = field(default_factory=lambda: np.zeros(3))
    # the compiled law's frozen inputs (None: the array law every tick, e.g. a full M_H,d)
    kernel: _KernelInputs | None = None
    # the force task's per-tick outputs (p_c, J_p on the segment, ν), overwritten every tick
    contact: _ContactBuffers | None = None
    # its signals' names: force_desired, _measured, _integral, contact_active, normal,
    # impedance_dq, impedance_dq_rate
    keys: tuple[str, ...] = ()


@dataclass
class _ContactBuffers:
    """Preallocated outputs of :func:`~hrsm.control.hybrid_kernel.contact_task_kernel`."""

    at: np.ndarray  # (n,) int64
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    jacobian: np.ndarray = field(default_factory=lambda: np.zeros((6, 0)))
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(6))


@dataclass
class _KernelInputs:
    """What :func:`~hrsm.control.hybrid_kernel.segment_hybrid_kernel` reads of a segment.

    Built once at construction from the law (gains, indices) with preallocated scratch; the
    law's run-time state (∫F_e, Δq, Δq̇, Δq̈) is read from the law at every tick.
    """

    at: np.ndarray  # (n,) int64
    others: np.ndarray  # (o,) int64
    force_gains: np.ndarray  # [K_fp, K_fi, integral bound]
    force_damping: np.ndarray  # (6,)
    impedance_at: np.ndarray  # (k,) int64
    impedance_inertia: np.ndarray  # (k,) diagonal of M_H,d
    impedance_damping: np.ndarray  # (k, k)
    damping_threshold: float = 0.0
    integral: np.ndarray = field(default_factory=lambda: np.zeros(1))
    work: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    no_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))


_NO_INDEX = np.zeros(0, dtype=np.int64)
_NO_VECTOR = np.zeros(0)
_NO_MATRIX = np.zeros((0, 0))
_NO_JACOBIAN = np.zeros((6, 0))


def _kernel_inputs(segment: _Segment, n_links: int) -> _KernelInputs | None:
    """The segment's compiled-law inputs, or None when its law needs the array form."""
    law = segment.law
    at = np.ascontiguousarray(segment.local, dtype=np.int64)
    others = np.setdiff1d(np.arange(n_links), segment.local).astype(np.int64)
    n = at.size
    force = law.force_law
    gains = force.gains if force is not None else None
    impedance = law.impedance
    impedance_at, inertia, damping = _NO_INDEX, _NO_VECTOR, _NO_MATRIX
    if impedance is not None:
        inertia = impedance.diagonal_inertia
        if inertia is None:  # a full M_H,d: the array law solves with it
            return None
        impedance_at = np.ascontiguousarray(impedance.indices, dtype=np.int64)
        damping = np.ascontiguousarray(impedance.damping, dtype=float)
    return _KernelInputs(
        at=at,
        others=others,
        force_gains=np.array(
            [0.0, 0.0, 0.0] if gains is None else [gains.kp, gains.ki, gains.integral_limit]
        ),
        force_damping=np.zeros(6) if gains is None else np.array(gains.damping, dtype=float),
        impedance_at=impedance_at,
        impedance_inertia=inertia,
        impedance_damping=damping,
        damping_threshold=float(law.damping_threshold),
        work=np.zeros((n + 6, n)),
        no_torque=np.zeros(n),
    )


def _sensor_reading(measurement: Measurement, link: int) -> float:
    """``measurement.sensor_force(link)`` (the first sensor on the link), looked up in a list."""
    links = measurement.sensor_links.tolist()
    if link in links:
        return float(measurement.sensor_forces[links.index(link)])
    return measurement.sensor_force(link)  # raises, naming the link


#: :meth:`SegmentsTerm._compiled` could not run the segment: the array law runs instead.
_ARRAY_LAW = object()


def _segment_reference(reference: Reference, segment: _Segment) -> Reference:
    """The segment's part of the arm's reference."""
    at = segment.at
    return Reference(reference.position[at], reference.rate[at], reference.acceleration[at])


def _block(rows: np.ndarray | slice, columns: np.ndarray | slice) -> tuple[Any, ...]:
    """The index of M[rows × columns] (basic slicing when both are slices)."""
    if isinstance(rows, slice) and isinstance(columns, slice):
        return (rows, columns)
    n_rows = np.arange(rows.start, rows.stop) if isinstance(rows, slice) else rows
    n_columns = np.arange(columns.start, columns.stop) if isinstance(columns, slice) else columns
    return np.ix_(n_rows, n_columns)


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
        self._radius = float(robot.arm.link.capsule_radius)
        self._frames = list(robot.link_frame_ids)
        self._jv_at = index_or_slice(robot.joint_v_indices.copy())
        self._segments = self._build_segments(robot, config)
        for segment in self._segments:
            others = np.setdiff1d(np.arange(n), segment.local)
            segment.at = index_or_slice(segment.local)
            segment.others = index_or_slice(others)
            segment.has_others = bool(others.size)
            segment.block = _block(segment.at, segment.at)
            segment.coupling = _block(segment.at, segment.others)
            segment.whole_arm = isinstance(segment.at, slice) and segment.at == slice(0, n)
            segment.kernel = _kernel_inputs(segment, n)
            at = np.ascontiguousarray(segment.local, dtype=np.int64)
            segment.contact = _ContactBuffers(at, jacobian=np.zeros((6, at.size)))
            segment.keys = tuple(
                f"{segment.name}_{key}"
                for key in (
                    "force_desired",
                    "force_measured",
                    "force_integral",
                    "contact_active",
                    "normal",
                    "impedance_dq",
                    "impedance_dq_rate",
                )
            )
        self._joint_v = np.ascontiguousarray(robot.joint_v_indices, dtype=np.int64)
        # the joint reference, compiled where it offers it (a JointVelocityProfile)
        self._reference = getattr(config.reference, "evaluate_compiled", config.reference.evaluate)
        self._command = np.zeros(n)
        self._previous_time: float | None = None
        self._rows: tuple[np.ndarray, ...] = ()
        self._signals: dict[str, Any] = {}
        self._init_signals()

    @staticmethod
    def _build_segments(robot: Robot, config: PaperControllerConfig) -> list[_Segment]:
        n = robot.n_links
        owner: dict[int, int] = {}
        segments = []
        for index, segment in enumerate(config.segments):
            for joint in segment.joints:
                if joint > n:
                    raise InvalidParameterError(
                        f"segments[{index}].joints", segment.joints, f"joints in 1..{n}"
                    )
                if joint in owner:
                    raise InvalidParameterError(
                        f"segments[{index}].joints",
                        segment.joints,
                        f"joints not already in segments[{owner[joint]}] (joint {joint})",
                    )
                owner[joint] = index
            if segment.force is not None and segment.force.sensor_link > n:
                raise InvalidParameterError(
                    f"segments[{index}].force.sensor_link",
                    segment.force.sensor_link,
                    f"a link in 1..{n}",
                )
            local = np.asarray(segment.joints, dtype=int) - 1
            impedance = None
            size = 0
            if config.impedance and config.force_control and segment.impedance is not None:
                positions = [segment.joints.index(j) for j in segment.impedance.joints]
                size = len(positions)
                impedance = SegmentedImpedance(
                    segment.impedance.inertia, segment.impedance.damping, local.size, positions
                )
            force_gains = None
            if segment.force is not None and config.force_control:
                force_gains = segment.force.gains
            law = SegmentHybridLaw(
                local.size,
                segment.position,
                force_gains,
                impedance,
                corrected_position=config.corrected_position,
                bias_compensation=config.bias_compensation,
                damping_threshold=config.damping_threshold,
            )
            name = segment.name or f"seg{index + 1}"
            skin: tuple[int, ...] = ()
            if impedance is not None and segment.impedance_sensing == "segment":
                skin = tuple(segment.impedance.joints)  # link k is moved by joint k
            segments.append(_Segment(segment, name, local, law, size, skin=skin))
        missing = sorted(set(range(1, n + 1)) - set(owner))
        if missing:
            raise InvalidParameterError(
                "segments",
                [s.joints for s in config.segments],
                f"a partition of 1..{n} (joints {missing} are in no segment)",
            )
        names = [s.name for s in segments]
        if len(set(names)) != len(names):
            raise InvalidParameterError("segments.name", names, "distinct names")
        return segments

    def _init_signals(self) -> None:
        signals: dict[str, Any] = {}
        for segment in self._segments:
            if segment.config.force is not None:
                prefix = segment.name
                signals[f"{prefix}_force_desired"] = 0.0
                signals[f"{prefix}_force_measured"] = 0.0
                signals[f"{prefix}_force_integral"] = 0.0
                signals[f"{prefix}_contact_active"] = False
                signals[f"{prefix}_normal"] = np.zeros(3)
                if segment.impedance_size:
                    signals[f"{prefix}_impedance_dq"] = np.zeros(segment.impedance_size)
                    signals[f"{prefix}_impedance_dq_rate"] = np.zeros(segment.impedance_size)
        signals["reference_q"] = np.zeros(self.n_links)
        signals["reference_v"] = np.zeros(self.n_links)
        self._signals = signals

    # ------------------------------------------------------------------ Term
    def reset(self) -> None:
        """No contact, zero force integrals and impedance states, no previous time."""
        for segment in self._segments:
            segment.law.reset()
            segment.normal = np.zeros(3)
        self._previous_time = None
        self._rows = ()
        self._init_signals()

    def signals(self) -> dict[str, Any]:
        """The force tasks' and the reference's values of the last tick (class docstring)."""
        return self._signals

    def summary(self) -> dict[str, Any]:
        """``<segment>_contact_latched`` per force segment: its first contact was declared."""
        return {
            f"{segment.name}_contact_latched": bool(segment.law.contact_active)
            for segment in self._segments
            if segment.config.force is not None
        }

    @property
    def primary_rows(self) -> tuple[np.ndarray, ...]:
        """n̂ᵀ J_lin(p_c) of each force task (its constraint row A), shape (n_links,) each."""
        return self._rows

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """Σ over segments of the hybrid law's torque [N m], shape (n_links,).

        Each segment's law runs compiled (:mod:`hrsm.control.hybrid_kernel`); the array law
        (:meth:`~hrsm.control.hybrid.SegmentHybridLaw.compute`) runs instead for a full M_H,d,
        a non-finite force input and when the kernel reports M̂ not SPD or A not finite (the
        array law then takes its LU fallback or raises).
        """
        t = state.time
        dt = 0.0 if self._previous_time is None else max(t - self._previous_time, 0.0)
        self._previous_time = t
        M, h, v = state.M_joints, state.h_joints, state.v
        reference = self._reference(t)
        position = np.asarray(reference.position, dtype=float)
        rate = np.asarray(reference.rate, dtype=float)
        acceleration = np.asarray(reference.acceleration, dtype=float)
        self._signals["reference_q"] = position
        self._signals["reference_v"] = rate
        angles = np.asarray(measurement.joint_angles, dtype=float)
        rates = np.asarray(measurement.joint_rates, dtype=float)
        command = self._command
        arrays = (position, rate, acceleration, angles, rates)
        for segment in self._segments:
            law = segment.law
            inputs = segment.kernel
            if inputs is None:
                command[segment.at] = law.acceleration_command(
                    angles[segment.at], rates[segment.at], _segment_reference(reference, segment)
                )
                continue
            impedance = law.impedance
            dq, dq_rate, dq_acceleration = (
                (_NO_VECTOR, _NO_VECTOR, _NO_VECTOR) if impedance is None else impedance.buffers()
            )
            segment_command_kernel(
                inputs.at,
                position,
                rate,
                acceleration,
                angles,
                rates,
                law.kp,
                law.kd,
                law.contact_active and impedance is not None,
                law.corrected_position,
                inputs.impedance_at,
                dq,
                dq_rate,
                dq_acceleration,
                command,
            )
        torque = np.zeros(self.n_links)
        rows = []
        for segment in self._segments:
            contact = None
            task = segment.config.force
            desired = measured = 0.0
            if task is not None:
                desired = task.schedule(t)
                measured = _sensor_reading(measurement, task.sensor_link)
                contact, row = self._contact_task(state, segment, task, desired, measured, v)
                if self.config.force_control:  # no force task, no primary row
                    rows.append(row)
                if not segment.law.contact_active and measured > task.contact_threshold:
                    segment.law.activate()
                approach = (
                    task.approach_speed is not None
                    and not segment.law.contact_active
                    and t >= task.approach_start
                )
                if not self.config.force_control or not (
                    self.config.force_before_contact or segment.law.contact_active or approach
                ):
                    contact = None
                elif approach:
                    contact = contact._replace(
                        magnitude_limit=self._approach_limit(task, contact, desired)
                    )
                if contact is not None and segment.skin:
                    contact = contact._replace(
                        external_torque=self._skin_torque(state, segment, task, measurement)
                    )
            force = self._compiled(segment, M, h, arrays, dt, contact, torque)
            if force is _ARRAY_LAW:
                force = self._array_law(
                    segment, state, M, h, angles, rates, reference, dt, contact, torque
                )
            if task is not None:
                self._record(segment, force, desired, measured)
        self._rows = tuple(rows)
        return torque

    def _compiled(
        self,
        segment: _Segment,
        M: np.ndarray,
        h: np.ndarray,
        arrays: tuple[np.ndarray, ...],
        dt: float,
        contact: ContactTask | None,
        torque: np.ndarray,
    ) -> Any:
        """The segment's law by the kernel, added into ``torque``; its force output or None.

        ``arrays``: (q_d, q̇_d, q̈_d, q, q̇) of the arm's joints. Returns :data:`_ARRAY_LAW`
        (nothing changed) when the array law has to run instead.
        """
        inputs = segment.kernel
        if inputs is None:
            return _ARRAY_LAW
        law = segment.law
        impedance = law.impedance
        force_law = law.force_law
        active = contact is not None and force_law is not None
        bounded = False
        limit = 0.0
        J, direction, velocity, external = _NO_JACOBIAN, _NO_VECTOR, _NO_VECTOR, inputs.no_torque
        desired = measured = 0.0
        if active:
            desired, measured = float(contact.desired), float(contact.measured)
            if not (math.isfinite(desired - measured) and math.isfinite(dt)):
                return _ARRAY_LAW  # the force law raises, naming them
            if contact.magnitude_limit is not None:
                bounded, limit = True, float(contact.magnitude_limit)
                if not math.isfinite(limit):
                    return _ARRAY_LAW
            J, direction, velocity = contact.jacobian, contact.direction, contact.velocity
            if contact.external_torque is not None:
                external = np.asarray(contact.external_torque, dtype=float)
            inputs.integral[0] = force_law.integral
        dq, dq_rate, dq_acceleration = (
            (_NO_VECTOR, _NO_VECTOR, _NO_VECTOR) if impedance is None else impedance.buffers()
        )
        position, rate, acceleration, angles, rates = arrays
        status = segment_hybrid_kernel(
            M,
            inputs.at,
            inputs.others,
            self._command,
            position,
            rate,
            acceleration,
            angles,
            rates,
            h,
            law.kp,
            law.kd,
            law.bias_compensation,
            active,
            J,
            direction,
            desired,
            measured,
            velocity,
            dt,
            bounded,
            limit,
            inputs.force_gains,
            inputs.force_damping,
            inputs.integral,
            inputs.damping_threshold,
            impedance is not None and active,
            law.contact_active and impedance is not None,
            law.corrected_position,
            inputs.impedance_at,
            inputs.impedance_inertia,
            inputs.impedance_damping,
            active and contact.external_torque is not None,
            external,
            dq,
            dq_rate,
            dq_acceleration,
            _NO_VECTOR if impedance is None else impedance.rhs_buffer,
            inputs.work,
            torque,
        )
        if status != KERNEL_OK:
            return _ARRAY_LAW
        if not active:
            return None
        force_law.integral = float(inputs.integral[0])
        return force_law

    def _array_law(
        self,
        segment: _Segment,
        state: ControlState,
        M: np.ndarray,
        h: np.ndarray,
        angles: np.ndarray,
        rates: np.ndarray,
        reference: Reference,
        dt: float,
        contact: ContactTask | None,
        torque: np.ndarray,
    ) -> Any:
        """The segment's law by :meth:`SegmentHybridLaw.compute`, added into ``torque``."""
        at = segment.at
        coupling = (
            M[segment.coupling] @ self._command[segment.others] if segment.has_others else None
        )
        if segment.whole_arm:
            mass: np.ndarray | MassSolver = state.mass
        elif contact is None:  # no projector: the block alone
            mass = M[segment.block]
        else:
            mass = MassSolver(np.ascontiguousarray(M[segment.block]))
        output = segment.law.compute(
            mass,
            angles[at],
            rates[at],
            _segment_reference(reference, segment),
            dt,
            h[at],
            contact,
            coupling,
        )
        torque[at] += output.torque
        return output.force

    # ------------------------------------------------------------------ pieces
    def _push_direction(
        self,
        link_start: np.ndarray,
        link_end: np.ndarray,
        axis_start: np.ndarray,
        axis_end: np.ndarray,
        fallback: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(unit push direction, link-axis point) of a link towards a target's axis."""
        p_link, p_axis = closest_points_of_segment_pair(link_start, link_end, axis_start, axis_end)
        offset = p_axis - p_link
        distance = float(np.sqrt(offset @ offset))
        if distance > 1e-9:
            direction = offset / distance
        elif np.sqrt(fallback @ fallback) > 0.5:
            direction = fallback
        else:  # on the axis, no history: any direction normal to the axis
            axis = axis_end - axis_start
            direction = np.cross(axis, [1.0, 0.0, 0.0])
            if np.linalg.norm(direction) < 1e-9 * np.linalg.norm(axis):
                direction = np.cross(axis, [0.0, 1.0, 0.0])
            direction = direction / np.linalg.norm(direction)
        return direction, p_link

    def _contact_task(
        self,
        state: ControlState,
        segment: _Segment,
        task: ForceTaskConfig,
        desired: float,
        measured: float,
        v: np.ndarray,
    ) -> tuple[ContactTask, np.ndarray]:
        """The force task (n̂, p_c, J_p, ν) and its constraint row, by one compiled call."""
        axis_start, axis_end = state.target_axis(task.target, task.follow_object)
        link_start, link_end = state.link_axis(task.sensor_link)
        direction = np.empty(3)
        row = np.empty(self.n_links)
        buffers = segment.contact
        contact_task_kernel(
            link_start,
            link_end,
            axis_start,
            axis_end,
            segment.normal,
            self._radius,
            state.joint_jacobians,
            state.dof_support[task.sensor_link - 1],
            v,
            self._joint_v,
            buffers.at,
            direction,
            buffers.point,
            buffers.jacobian,
            buffers.velocity,
            row,
        )
        segment.normal = direction
        contact = ContactTask(buffers.jacobian, direction, desired, measured, buffers.velocity)
        return contact, row

    def _contact_task_reference(
        self,
        state: ControlState,
        segment: _Segment,
        task: ForceTaskConfig,
        desired: float,
        measured: float,
        v: np.ndarray,
    ) -> tuple[ContactTask, np.ndarray]:
        """:meth:`_contact_task` by the array forms (the compiled call's test reference)."""
        axis_start, axis_end = state.target_axis(task.target, task.follow_object)
        link_start, link_end = state.link_axis(task.sensor_link)
        direction, point_on_axis = self._push_direction(
            link_start, link_end, axis_start, axis_end, segment.normal
        )
        segment.normal = direction
        point = point_on_axis + self._radius * direction
        J_full = state.frame_point_jacobian(self._frames[task.sensor_link - 1], point)
        velocity = J_full @ v
        J_arm = J_full[:, self._jv_at]
        contact = ContactTask(J_arm[:, segment.at], direction, desired, measured, velocity)
        return contact, direction @ J_arm[:3]

    @staticmethod
    def _approach_limit(task: ForceTaskConfig, contact: ContactTask, desired: float) -> float:
        """The bound [N] on the PI output during the approach: f_d − (f_d / v_a − k_n) v_n.

        With it the normal component of the commanded wrench is f_d − (f_d / v_a) v_n
        (K_damp's k_n = n̂ᵀ K_damp,lin n̂ included): the link approaches at v_a and pushes
        with f_d once stopped on the surface, so its sensor crosses the contact threshold.
        """
        direction = contact.direction
        damping = np.asarray(task.gains.damping[:3], dtype=float)
        k_normal = float(direction @ (damping * direction))
        speed = float(direction @ contact.velocity[:3])
        approach = float(task.approach_speed or 1.0)
        return desired - (desired / approach - k_normal) * speed

    def _skin_torque(
        self,
        state: ControlState,
        segment: _Segment,
        task: ForceTaskConfig,
        measurement: Measurement,
    ) -> np.ndarray:
        """τ_ext = Σ_k f_k n̂_kᵀ J_lin,k(p_c,k) over the skin links [N m], shape (n_segment,).

        Each link's normal n̂_k and contact point p_c,k are estimated like the force link's
        (link axis → target axis); a link reading exactly 0 N adds nothing.
        """
        axis_start, axis_end = state.target_axis(task.target, task.follow_object)
        torque = np.zeros(segment.local.size)
        no_history = np.zeros(3)
        for link in segment.skin:
            reading = _sensor_reading(measurement, link)
            if reading == 0.0:
                continue
            link_start, link_end = state.link_axis(link)
            direction, point_on_axis = self._push_direction(
                link_start, link_end, axis_start, axis_end, no_history
            )
            point = point_on_axis + self._radius * direction
            J_full = state.frame_point_jacobian(self._frames[link - 1], point)
            row = direction @ J_full[:3][:, self._jv_at]
            torque += reading * row[segment.at]
        return torque

    def _record(self, segment: _Segment, force: Any, desired: float, measured: float) -> None:
        keys = segment.keys
        signals = self._signals
        signals[keys[0]] = desired
        signals[keys[1]] = measured
        signals[keys[2]] = 0.0 if force is None else force.integral
        signals[keys[3]] = segment.law.contact_active
        signals[keys[4]] = segment.normal  # a new array every tick (never written in place)
        impedance = segment.law.impedance
        if impedance is not None:
            signals[keys[5]], signals[keys[6]] = impedance.state  # copies
