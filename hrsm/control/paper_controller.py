"""The paper's complete controller, eq. (64), as the sum of its terms.

    τ_all = U_b + Σ_segments [P (M (q̈_H + K_p1 (q_d − q) + K_d1 (q̇_H − q̇)))
                              + (I − P) (Jᵀ (F_d + K_fp F_e + K_fi ∫F_e − K_damp ν))]
            + τ_Hybrid + τ_avoid + τ_self                                              (64)

Each term is one object of :mod:`hrsm.control.terms` (``torque(state, measurement)``, its own
signals and run-time state), configured by a frozen dataclass of
:mod:`hrsm.control.paper_config`. Every tick the controller builds one
:class:`~hrsm.control.state.ControlState` from the measurement (it never sees the true
contact forces) and sums the terms' joint torques; U_b is the attitude term's.

Joint-space model. The laws are written on the arm's joints: M is the joint block M_θθ and
Jacobians keep their joint columns. For the attitude-free base the base rotation enters only
through the measured state and U_b; the arm terms treat the base as held by its controller.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hrsm.control.paper_config import PaperControllerConfig
from hrsm.control.state import ControlState
from hrsm.control.terms import (
    BaseAttitudeTerm,
    ClosestPointBatch,
    ObjectTransportTerm,
    ObstacleAvoidanceTerm,
    SegmentsTerm,
    SelfCollisionTerm,
    Term,
)
from hrsm.errors import InvalidParameterError
from hrsm.interface import Command, Measurement
from hrsm.model.robot import Robot
from hrsm.params import BaseMotion

__all__ = ["PaperController"]


class PaperController:
    """Eq. (64) for :class:`hrsm.sim.Simulator`: ``compute(measurement) -> Command``.

    Args:
        robot: The arm alone (its model gives M, h and the Jacobians; its data is not used).
        config: Segments, tasks and gains (:class:`PaperControllerConfig`).

    Attributes:
        terms: The joint terms, in the order they are evaluated and summed (segments,
            τ_Hybrid, τ_avoid, τ_self: the self-avoidance reads the others' primary rows).
        attitude: The U_b term, or None.
        state: The :class:`~hrsm.control.state.ControlState` of the last tick.
    """

    def __init__(self, robot: Robot, config: PaperControllerConfig) -> None:
        if not isinstance(robot, Robot):
            raise InvalidParameterError("robot", type(robot).__name__, "an hrsm Robot")
        if not isinstance(config, PaperControllerConfig):
            raise InvalidParameterError("config", type(config).__name__, "PaperControllerConfig")
        self.robot = robot
        self.config = config
        n = robot.n_links
        self.n_links = n
        reference_size = getattr(config.reference, "n_joints", None)
        if reference_size is not None and reference_size != n:
            raise InvalidParameterError(
                "reference.n_joints", reference_size, f"{n} (one per joint of the arm)"
            )
        self.state = ControlState(robot)
        batch = ClosestPointBatch()
        segments = SegmentsTerm(robot, config)
        terms: list[Term] = [segments]
        if config.object_transport is not None:
            terms.append(
                ObjectTransportTerm(robot, config.object_transport, config.damping_threshold, batch)
            )
        if config.avoidance is not None:
            terms.append(ObstacleAvoidanceTerm(robot, config.avoidance, batch))
        if config.self_collision is not None:
            primary = tuple(terms[:1] + [t for t in terms if isinstance(t, ObjectTransportTerm)])
            terms.append(
                SelfCollisionTerm(
                    robot, config.self_collision, config.damping_threshold, batch, primary
                )
            )
        self.terms: tuple[Term, ...] = tuple(terms)
        self.attitude = (
            None
            if config.attitude is None
            else BaseAttitudeTerm(config.attitude, robot.base_motion is BaseMotion.ATTITUDE)
        )
        self._link_axes = any(term.needs_link_axes for term in self.terms)

    def reset(self) -> None:
        """Back to the initial state: no contact, zero integrals and impedance, no latch."""
        for term in self.terms:
            term.reset()
        if self.attitude is not None:
            self.attitude.reset()

    def signals(self) -> dict[str, Any]:
        """Values of fixed shape to log (copies): every term's signals.

        Per force segment: F_d, F_ext, ∫F_e, the contact flag, n̂ and the impedance state
        (Δq, Δq̇); the object reference, error and estimate; the smallest avoidance
        distances; the attitude error; the joint reference q_d and q̇_d.
        """
        return {
            key: value.copy() if isinstance(value, np.ndarray) else value
            for key, value in self.signals_view().items()
        }

    def signals_view(self) -> dict[str, Any]:
        """:meth:`signals` without the copies: the terms' own arrays.

        Valid until the next :meth:`compute`: for a caller that copies them at once (the
        simulator's log).
        """
        values: dict[str, Any] = {}
        for term in self.terms:
            values.update(term.signals())
        if self.attitude is not None:
            values.update(self.attitude.signals())
        return values

    def summary(self) -> dict[str, Any]:
        """Every term's counters and latches, for ``metrics.json`` (see each term's summary)."""
        values: dict[str, Any] = {}
        for term in self.terms:
            values.update(term.summary())
        return values

    def compute(self, measurement: Measurement) -> Command:
        """τ_all of eq. (64) and U_b at the measured state."""
        state = self.state
        state.update(measurement)
        if self._link_axes:  # one set of link axes for every term of the tick
            state.link_axes()
        torque = self.terms[0].torque(state, measurement)  # a fresh array: summed in place
        for term in self.terms[1:]:
            torque += term.torque(state, measurement)
        base_torque = (
            np.zeros(3) if self.attitude is None else self.attitude.torque(state, measurement)
        )
        return Command(torque, base_torque)
