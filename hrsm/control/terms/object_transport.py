"""τ_Hybrid of eq. (64): carry the object with the virtual end-effector (eqs. 35-55).

At the first tick with t >= t0 the term latches C_j, the candidate link closest to the
object among those whose estimated surface gap is below ``contact_gap`` (the closest
candidate if none is), its contact point p_offset in C_j's frame and the offset d to the
object's centre (eq. 35). The contact point then follows p_b,d(t) = p_b,i + s(t) (p_b,f −
p_b,i) (eq. 36), p_b,f − p_b,i = goal − p_O(t0), by one call of
:func:`~hrsm.control.object_control.object_step` per tick.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hrsm.control.object_control import (
    object_contacts,
    object_params,
    object_queries,
    object_step,
    object_work,
)
from hrsm.control.paper_config import ObjectTransportConfig
from hrsm.control.state import ControlState
from hrsm.control.terms.base import ClosestPointBatch, Term
from hrsm.control.trajectory import CartesianLine
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.interface import Measurement
from hrsm.jit import as_struct
from hrsm.model.robot import Robot

__all__ = ["ObjectTransportTerm"]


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
        self.params = object_params(
            config.gains,
            config.mass_weighted,
            config.axis_subspaces,
            damping_threshold,
            candidates=np.asarray(config.candidate_links) - 1,
            joint_v=robot.joint_v_indices,
            target_radius=config.target.radius,
            link_radius=float(robot.arm.link.capsule_radius),
            contact_gap=config.contact_gap,
        )
        self.work = object_work(self.params, n, robot.nv)
        self._params, self._work = as_struct(self.params), as_struct(self.work)
        self._frames = list(robot.link_frame_ids)
        self._batch = batch
        self._slot = batch.add(self._queries_into, self.params.candidates.size)
        self._latched: tuple[int, CartesianLine] | None = None  # C_j (1-based), the line
        self._rows: tuple[np.ndarray, ...] = ()
        self.reset()

    def _queries_into(self, state: ControlState, out: np.ndarray) -> None:
        starts, ends = state.link_axes()
        axis_start, axis_end = state.target_axis(self.config.target, True)
        object_queries(self._params, starts, ends, axis_start, axis_end, out)

    def reset(self) -> None:
        """Forget the latched virtual end-effector and line."""
        self._latched = None
        self._rows = ()
        self._signals: dict[str, Any] = {
            "object_closest_link": 0,
            "object_reference": np.zeros(3),
            "object_error": np.zeros(3),
            "object_estimate": np.zeros(3),
            "virtual_end_effector": np.zeros(self.n_links, dtype=bool),
        }

    def summary(self) -> dict[str, Any]:
        """``object_grip_link`` (C_j, 1-based) and ``object_grip_time_s`` [s] latched at t0.

        Both are None before the first period t >= t0.
        """
        latched = self._latched
        return {
            "object_grip_link": None if latched is None else latched[0],
            "object_grip_time_s": None if latched is None else float(latched[1].t0),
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

        Raises:
            InvalidStateError: M is not positive definite or the projections met NaN.
        """
        self._rows = ()
        closest = self._batch.points(self._slot, state)
        work = self.work
        object_contacts(self._params, self._work, closest)
        self._signals["virtual_end_effector"] = work.mask.copy()
        t = state.time
        if t < self.config.t0:
            return np.zeros(self.n_links)
        if self._latched is None:
            self._latched = self._latch(state, closest)
        link, line = self._latched
        L_inv = state.mass.lower_inverse
        if L_inv is None:
            raise InvalidStateError("M", "not positive definite", "an SPD joint mass matrix")
        placement = state.data.oMf[self._frames[link - 1]].homogeneous
        s, ds, _ = line._scaling.evaluate(t)  # type: ignore[attr-defined]
        jacobian, v, M = state.joint_jacobians, state.v, state.mass.matrix
        if not object_step(self._params, self._work, placement, (s, ds), jacobian, v, M, L_inv):
            raise InvalidStateError("object.J_linear", "not finite", "a finite C_j Jacobian")
        self._rows = (work.J_linear.copy(),)
        self._signals["object_closest_link"] = link
        self._signals["object_reference"] = work.desired_position + work.offset_world
        self._signals["object_error"] = work.desired_position - work.point
        self._signals["object_estimate"] = work.estimate.copy()
        return work.torque.copy()

    def _latch(self, state: ControlState, closest: np.ndarray) -> tuple[int, CartesianLine]:
        """C_j, p_offset, d and the line of eqs. (35)-(36), at the first tick after t0."""
        config, work = self.config, self.work
        p_link, p_axis = closest
        gaps, in_contact = work.gaps, work.in_contact
        pool = np.flatnonzero(in_contact) if np.any(in_contact) else np.arange(gaps.size)
        best = int(pool[np.argmin(gaps[pool])])
        link = int(self.params.candidates[best]) + 1
        offset = p_axis[best] - p_link[best]
        direction = offset / max(float(np.linalg.norm(offset)), 1e-12)
        point = p_link[best] + self.params.link_radius * direction
        axis_start, axis_end = state.target_axis(config.target, True)
        center = 0.5 * (axis_start + axis_end)
        start_time = max(config.t0, state.time)
        line = CartesianLine(
            point,
            point + (np.asarray(config.goal) - center),
            start_time,
            max(config.t1, start_time + 1e-3),
        )
        work.offset_link[:] = state.data.oMf[self._frames[link - 1]].actInv(point)
        work.offset_world[:] = center - point
        work.line_start[:] = line.start
        work.line_delta[:] = np.asarray(line.goal) - np.asarray(line.start)
        work.dof_support[:] = state.dof_support[link - 1]
        return link, line
