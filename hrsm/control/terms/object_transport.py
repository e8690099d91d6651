"""τ_Hybrid of eq. (64): carry the object with the virtual end-effector (eqs. 35-55).

At the first tick with t >= t0 the term latches C_j, the candidate link closest to the
object among those whose estimated surface gap is below ``contact_gap`` (the closest
candidate if none is), its contact point p_offset in C_j's frame and the offset d to the
object's centre (eq. 35). The contact point then follows p_b,d(t) = p_b,i + s(t) (p_b,f −
p_b,i) (eq. 36), p_b,f − p_b,i = goal − p_O(t0), through
:class:`~hrsm.control.object_control.ObjectPositionControl`, by one compiled call per tick
(:func:`~hrsm.control.object_kernel.object_transport_kernel`; the array forms are its test
reference and run when it does not apply).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from hrsm.control.avoidance_kernel import axis_queries_into
from hrsm.control.gains import index_or_slice
from hrsm.control.object_control import ObjectPositionControl, estimate_object_position
from hrsm.control.object_kernel import (
    contact_gap_kernel,
    object_tick_kernel,
    object_transport_kernel,
)
from hrsm.control.paper_config import ObjectTransportConfig
from hrsm.control.state import ControlState
from hrsm.control.terms.base import ClosestPointBatch, Term
from hrsm.control.trajectory import CartesianLine
from hrsm.errors import InvalidParameterError
from hrsm.interface import Measurement
from hrsm.model.robot import Robot

__all__ = ["ObjectTransportTerm"]

_ONES3 = np.ones(3)


@dataclass(frozen=True)
class _Transport:
    """What the term latched at t0: C_j (1-based), p_offset (link frame), d (world), the line."""

    closest_link: int
    offset_link: np.ndarray
    offset_world: np.ndarray
    line: CartesianLine
    line_delta: np.ndarray  # p_f − p_i of the line [m], (3,), as CartesianLine.evaluate takes it


class ObjectTransportTerm(Term):
    """τ_Hybrid, eqs. (35)-(55) (module docstring).

    Args:
        robot: The arm.
        config: The transport (target, goal, interval, candidates, gains).
        damping_threshold: Regularisation of the projectors.
        batch: The closest-point batch shared with the avoidance terms.

    Signals: ``virtual_end_effector`` (candidates in contact), ``object_closest_link``,
    ``object_reference``, ``object_error`` and ``object_estimate`` [m].
    """

    needs_link_axes = True

    def __init__(
        self,
        robot: Robot,
        config: ObjectTransportConfig,
        damping_threshold: float,
        batch: ClosestPointBatch,
    ) -> None:
        n = robot.n_links
        if max(config.candidate_links) > n:
            raise InvalidParameterError(
                "object.candidate_links", config.candidate_links, f"links in 1..{n}"
            )
        self.config = config
        self.n_links = n
        self._candidates = np.asarray(config.candidate_links, dtype=int) - 1
        self._control = ObjectPositionControl(
            config.gains, config.mass_weighted, config.axis_subspaces, damping_threshold
        )
        self._radius = float(robot.arm.link.capsule_radius)
        self._frames = list(robot.link_frame_ids)
        self._jv_at = index_or_slice(robot.joint_v_indices.copy())
        self._batch = batch
        self._candidate_rows = np.ascontiguousarray(self._candidates, dtype=np.int64)
        gains = self._control.gains
        self._gains = np.array([gains.kp1, gains.kp2, gains.ks, gains.cd], dtype=float)
        self._motion = np.array([s == "motion" for s in self._control.axis_subspaces], np.int64)
        self._joint_v = np.ascontiguousarray(robot.joint_v_indices, dtype=np.int64)
        #: τ_Hybrid by :func:`~hrsm.control.object_kernel.object_transport_kernel` (False:
        #: the array forms every tick, the kernel's test reference).
        self.compiled = True
        self._slot = batch.add(self._queries_into, self._candidates.size)
        size = self._candidates.size
        self._gaps = np.zeros(size)
        self._in_contact = np.zeros(size, dtype=bool)
        self._target_radius = float(config.target.radius)
        self._contact_gap = float(config.contact_gap)
        self._damping = float(self._control.damping_threshold)
        self._transport: _Transport | None = None
        self._rows: tuple[np.ndarray, ...] = ()
        self._signals: dict[str, Any] = {}
        self._init_signals()

    def _init_signals(self) -> None:
        self._signals = {
            "object_closest_link": 0,
            "object_reference": np.zeros(3),
            "object_error": np.zeros(3),
            "object_estimate": np.zeros(3),
            "virtual_end_effector": np.zeros(self.n_links, dtype=bool),
        }

    def _queries(self, state: ControlState) -> np.ndarray:
        """The candidate links' axes against the object's (observed) axis, (4, m, 3)."""
        starts, ends = state.link_axes()
        axis_start, axis_end = state.target_axis(self.config.target, True)
        candidates = self._candidates
        query = np.empty((4, candidates.size, 3))
        query[0], query[1] = starts[candidates], ends[candidates]
        query[2], query[3] = axis_start, axis_end
        return query

    def _queries_into(self, state: ControlState, out: np.ndarray) -> None:
        """:meth:`_queries`, written into ``out`` (4, m, 3) by one compiled call."""
        starts, ends = state.link_axes()
        axis_start, axis_end = state.target_axis(self.config.target, True)
        axis_queries_into(starts, ends, self._candidate_rows, axis_start, axis_end, out)

    # ------------------------------------------------------------------ Term
    def reset(self) -> None:
        """Forget the latched virtual end-effector and line."""
        self._transport = None
        self._rows = ()
        self._init_signals()

    def summary(self) -> dict[str, Any]:
        """``object_grip_link`` (C_j, 1-based) and ``object_grip_time_s`` [s] latched at t0.

        Both are None before the first period t >= t0.
        """
        latched = self._transport
        return {
            "object_grip_link": None if latched is None else latched.closest_link,
            "object_grip_time_s": None if latched is None else float(latched.line.t0),
        }

    def signals(self) -> dict[str, Any]:
        """The transport's values of the last tick (class docstring)."""
        return self._signals

    @property
    def primary_rows(self) -> tuple[np.ndarray, ...]:
        """J_lin of C_j's contact point, (3, n_links), once transporting."""
        return self._rows

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """τ_Hybrid [N m], shape (n_links,); zero before t0.

        By two compiled calls (the gaps and the virtual end-effector; p, p_d, the estimate
        and τ_Hybrid), ``compiled``; :meth:`reference_torque` otherwise and where the
        kernel does not apply (M not SPD, non-finite values).
        """
        if not self.compiled:
            return self.reference_torque(state)
        self._rows = ()
        p_link, p_axis = self._batch.points(self._slot, state)
        mask = np.zeros(self.n_links, dtype=bool)
        contact_gap_kernel(
            p_link,
            p_axis,
            self._candidate_rows,
            self._target_radius,
            self._radius,
            self._contact_gap,
            self._gaps,
            self._in_contact,
            mask,
        )
        self._signals["virtual_end_effector"] = mask
        t = state.time
        if t < self.config.t0:
            return np.zeros(self.n_links)
        if self._transport is None:
            self._transport = self._latch(state, self._gaps, self._in_contact, p_link, p_axis)
        latched = self._transport
        L_inv = state.mass.lower_inverse
        if L_inv is None:
            return self.reference_torque(state)
        placement = state.data.oMf[self._frames[latched.closest_link - 1]]
        s, ds, _ = latched.line._scaling.evaluate(t)  # type: ignore[attr-defined]
        point, position, rate, estimate = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
        J_linear = np.empty((3, self.n_links))
        torque = np.empty(self.n_links)
        if not object_tick_kernel(
            placement.rotation,
            placement.translation,
            latched.offset_link,
            latched.offset_world,
            latched.line.start,
            latched.line_delta,
            s,
            ds,
            state.joint_jacobians,
            state.dof_support[latched.closest_link - 1],
            state.v,
            self._joint_v,
            state.mass.matrix,
            L_inv,
            self._gains,
            self._control.mass_weighted,
            self._motion,
            self._damping,
            point,
            position,
            rate,
            estimate,
            J_linear,
            torque,
        ):
            return self.reference_torque(state)
        self._rows = (J_linear,)
        self._signals["object_closest_link"] = latched.closest_link
        self._signals["object_reference"] = position + latched.offset_world
        self._signals["object_error"] = position - point
        self._signals["object_estimate"] = estimate
        return torque

    def reference_torque(self, state: ControlState) -> np.ndarray:
        """τ_Hybrid around :func:`~hrsm.control.object_kernel.object_transport_kernel`.

        The tick before the fused calls, and with ``compiled`` False entirely the array
        forms (the tests' reference).
        """
        transport = self.config
        t = state.time
        self._rows = ()
        p_link, p_axis = self._batch.points(self._slot, state)
        separation = p_axis - p_link
        gaps = np.sqrt((separation * separation) @ _ONES3) - transport.target.radius - self._radius
        in_contact = gaps < transport.contact_gap
        mask = np.zeros(self.n_links, dtype=bool)
        mask[self._candidates[in_contact]] = True
        self._signals["virtual_end_effector"] = mask
        if t < transport.t0:
            return np.zeros(self.n_links)
        data = state.data
        if self._transport is None:
            self._transport = self._latch(state, gaps, in_contact, p_link, p_axis)
        latched = self._transport
        frame = self._frames[latched.closest_link - 1]
        placement = data.oMf[frame]
        point = np.asarray(placement.act(latched.offset_link), dtype=float)
        desired = latched.line.evaluate(t)
        solver = state.mass
        control = self._control
        J_linear = np.empty((3, self.n_links))
        torque = np.empty(self.n_links)
        if not (
            self.compiled
            and solver.lower_inverse is not None
            and object_transport_kernel(
                point,
                state.joint_jacobians,
                state.dof_support[latched.closest_link - 1],
                state.v,
                self._joint_v,
                solver.matrix,
                solver.lower_inverse,
                np.asarray(desired.position, dtype=float),
                np.asarray(desired.rate, dtype=float),
                self._gains,
                control.mass_weighted,
                self._motion,
                float(control.damping_threshold),
                J_linear,
                torque,
            )
        ):  # the array forms (M not SPD, non-finite values: they fall back or raise)
            J_full = state.frame_point_jacobian(frame, point)
            velocity = J_full[:3] @ state.v
            J_linear = J_full[:3, self._jv_at]
            torque = control.compute(
                solver, J_linear, desired.position - point, desired.rate - velocity
            ).torque
        self._rows = (J_linear,)
        self._signals["object_closest_link"] = latched.closest_link
        self._signals["object_reference"] = desired.position + latched.offset_world
        self._signals["object_error"] = desired.position - point
        self._signals["object_estimate"] = estimate_object_position(
            placement, latched.offset_link, latched.offset_world
        )
        return torque

    def _latch(
        self,
        state: ControlState,
        gaps: np.ndarray,
        in_contact: np.ndarray,
        p_link: np.ndarray,
        p_axis: np.ndarray,
    ) -> _Transport:
        """C_j, p_offset, d and the line of eqs. (35)-(36), at the first tick after t0."""
        transport = self.config
        t = state.time
        pool = np.flatnonzero(in_contact) if np.any(in_contact) else np.arange(gaps.size)
        best = int(pool[np.argmin(gaps[pool])])
        link = int(self._candidates[best]) + 1
        offset = p_axis[best] - p_link[best]
        direction = offset / max(float(np.linalg.norm(offset)), 1e-12)
        point = p_link[best] + self._radius * direction
        offset_link = state.data.oMf[self._frames[link - 1]].actInv(point)
        axis_start, axis_end = state.target_axis(transport.target, True)
        center = 0.5 * (axis_start + axis_end)
        offset_world = center - point
        goal_point = point + (np.asarray(transport.goal) - center)
        start_time = max(transport.t0, t)
        end_time = max(transport.t1, start_time + 1e-3)
        line = CartesianLine(point, goal_point, start_time, end_time)
        delta = np.asarray(line.goal) - np.asarray(line.start)
        return _Transport(link, np.asarray(offset_link), offset_world, line, delta)
