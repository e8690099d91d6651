"""The closed-loop simulator: RK4 physics, zero-order-hold control, sensors, logs, stop rules.

Loop structure (one physics step of ``dt_sim``):

    1. At a control tick (every ``dt_ctrl``): read the sensors at the current state, give the
       controller its :class:`Measurement`, saturate its :class:`Command` and hold it.
    2. RK4 over the world model (arm, base, free object): each of the four stages evaluates
       the contact forces at its own state and calls ``pinocchio.aba`` once. Contact memory
       (the impact speed of each touching pair) is committed only at accepted states.
    3. Check the new state (finite, bounded, quaternions unit, penetration bounded); a failed
       check raises :class:`SimulationDiverged` after saving the log so far. Every step, but
       cheaply: two reductions over q and v and the deepest penetration from the contact
       kernel's rows.
    4. At a log tick (every ``log_dt``): record one sample. The per-link contact summary
       (:func:`hrsm.sim.contact_summary.summarise_links`) is built only for what reads it:
       the sensors at control ticks, the log, an observer.

The contact model is optional (free motion without one): a :class:`hrsm.contact.ContactModel`
(``evaluate(q, v)`` → evaluation with ``generalized_force`` (nv,), ``contacts``,
``normal_forces``, ``forces_world``, object force and moment, and the ``memory`` that state
leaves; ``commit(memory)`` at accepted states; ``reset()``).

Log channels (first axis = sample, every ``log_dt``; SI units, world frame unless noted):

    time (T,) [s]; q (T, nq); v (T, nv); tau_commanded, tau_applied (T, n_links) [N m];
    torque_saturated (T,) bool; sensor_forces (T, k) [N] (held between control ticks);
    attitude base: base_quaternion (T, 4) [x, y, z, w], base_rpy (T, 3) [rad],
    base_torque_commanded, base_torque_applied (T, 3) [N m];
    free object: object_pose (T, 7), object_velocity (T, 6) (object frame);
    with contacts: link_in_contact, link_object_contact (T, n_links) bool,
    link_normal_force (T, n_links) [N], link_penetration (T, n_links) [m],
    link_contact_point (T, n_links, 3) [m], link_contact_force (T, n_links, 3) [N] (on the
    link), max_penetration (T,) [m]; with an object also object_contact_wrench (T, 6)
    [N, N m about its centre] and object_contact_impulse (T, 3) [N s] (cumulative,
    RK4-weighted, so it equals the change of the object's momentum);
    ctrl_<name>: whatever the controller's ``signals()`` returns.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from hrsm.errors import (
    GeometryError,
    InvalidParameterError,
    InvalidStateError,
    RunInterrupted,
    SimulationDiverged,
)
from hrsm.interface import Controller, Measurement
from hrsm.jit import as_struct
from hrsm.model.world import World
from hrsm.params import BaseMotion
from hrsm.sim import stage_kernel
from hrsm.sim.command_kernel import HoldParams, HoldWork, hold_command
from hrsm.sim.config import SimulationConfig
from hrsm.sim.contact_summary import LinkContactSummary, is_contact_free, summarise_links
from hrsm.sim.integrator import STAGE_WEIGHTS, ConfigurationRate, integrator_step
from hrsm.sim.interrupts import interrupt_signal_name, sigterm_as_interrupt
from hrsm.sim.log import LogBuffer, RunRecord, package_versions
from hrsm.validation import all_finite

__all__ = [
    "MAX_LOG_BYTES",
    "MAX_PHYSICS_STEPS",
    "RunResult",
    "SimulationDiverged",  # from hrsm.errors
    "Simulator",
]

#: Most physics steps one run may take: 5e4 s at the default 0.5 ms step, about 10 hours of
#: wall time at the measured ~370 µs per step. A longer run is refused before it starts (a
#: mistyped duration or dt_sim would otherwise run for years).
MAX_PHYSICS_STEPS = 100_000_000
#: Most memory the in-memory log may take [bytes]: 2 GiB, about 500 s of a scenario logged
#: every 1 ms (~4 kB a sample). Checked after the first sample, before the first step.
MAX_LOG_BYTES = 2 * 1024**3


@dataclass
class RunResult:
    """What a run produced.

    Attributes:
        log: Channel name -> array (first axis = log sample).
        info: Metadata (as written to ``run.json``).
        status: ``"completed"``, ``"diverged"`` or ``"interrupted"``.
        path: The run folder, when saved.
    """

    log: dict[str, np.ndarray]
    info: dict[str, Any]
    status: str
    path: Path | None = None


class Simulator:
    """Integrates a :class:`World` under a controller.

    Args:
        world: The arm, base, obstacles and object.
        controller: Any object with ``compute(Measurement) -> Command``.
        config: Time steps, limits, sensors, disturbances.
        contact_model: Contact forces (see the module docstring), or None for free motion.
        observe_object: Whether the controller sees the object's pose and twist.
        description: Free-form parameters recorded in ``run.json`` (scenario, gains ...).
    """

    def __init__(
        self,
        world: World,
        controller: Controller,
        config: SimulationConfig | None = None,
        contact_model: Any | None = None,
        observe_object: bool = True,
        description: dict[str, Any] | None = None,
    ) -> None:
        if not callable(getattr(controller, "compute", None)):
            raise InvalidParameterError(
                "controller", type(controller).__name__, "an object with compute(measurement)"
            )
        self.world = world
        self.controller = controller
        self.config = config or SimulationConfig()
        self.contact_model = contact_model
        self.observe_object = observe_object
        self.description = dict(description or {})
        robot = world.robot
        for sensor in self.config.sensors:
            if sensor.link > robot.n_links:
                raise InvalidParameterError(
                    "sensor.link", sensor.link, f"a link in 1..{robot.n_links}"
                )
        self._rate = ConfigurationRate(world.model)
        # RK4's work arrays: the four stages' rates, a stage's state and its unit-quaternion q
        self._rk4_work = stage_kernel.rk4_work(world.nq, world.nv)
        self._rk4_params_struct = as_struct(self._rate.params)
        self._rk4_work_struct = as_struct(self._rk4_work)
        # the contact model's lean per-stage forces and state evaluation, when it has them (a
        # model of one's own may offer only evaluate); looked up at each call, so that a
        # meter wrapping them after construction sees every call
        self._lean = callable(getattr(contact_model, "stage_forces", None)) and callable(
            getattr(contact_model, "evaluate_lean", None)
        )
        # RK4 keeps its in-place stepper; the other schemes go through integrator.py
        self._advance = self._rk4 if self.config.integrator == "rk4" else self._scheme_step
        self._attitude = robot.base_motion is BaseMotion.ATTITUDE
        self._joint_v_indices = np.asarray(robot.joint_v_indices, dtype=np.int64)
        self._joint_shape = (robot.n_links,)
        # a contiguous range as a slice: the measurement's joint angles and rates are views
        self._joint_v = _as_slice(robot.joint_v_indices)
        self._joint_q = _as_slice(robot.joint_q_indices)
        self._torque_limit = (
            self.config.joint_torque_limit
            if self.config.joint_torque_limit is not None
            else robot.arm.joint_torque_limit
        )
        # the saturation limits of the held command [joint torques; base torque] [N m]
        self._upper_limit = np.concatenate(
            [
                np.broadcast_to(np.asarray(self._torque_limit, dtype=float), (robot.n_links,)),
                np.full(3, self.config.base_torque_limit),
            ]
        )
        self._lower_limit = -self._upper_limit
        self._hold_params = as_struct(
            HoldParams(self._lower_limit, self._upper_limit, self._joint_v_indices, self._attitude)
        )
        start = world.object_q_slice.start
        self._object_quaternion = slice(start + 3, start + 7)
        self._sensor_links = np.array([s.link for s in self.config.sensors], dtype=int)
        self._sensor_links.flags.writeable = False  # handed to every Measurement as it is
        # (index, row of the link, bias, noise σ, dropout probability, saturation) per sensor
        self._sensor_parameters = tuple(
            (index, s.link - 1, s.bias, s.noise_std, s.dropout_probability, s.saturation)
            for index, s in enumerate(self.config.sensors)
        )
        self._tau = np.zeros(world.nv)
        # Σx² below this proves every |x| <= state_bound: 1e-9 covers the sum's rounding, and
        # a bound above 1e150 is proved through 1e150 (its square would overflow)
        self._bound_squared = (1.0 - 1e-9) * min(self.config.state_bound, 1e150) ** 2
        self._stage_tau = np.zeros(world.nv)
        self._evaluation: Any = None
        self._summary: LinkContactSummary | None = None
        self._layout = self._row_layout()
        self._plan = self._measurement_plan()

    # ------------------------------------------------------------------ dynamics
    def _object_disturbance(self, t: float) -> np.ndarray | None:
        """World wrench [f; τ] on the object's centre active at t, or None."""
        if self.world.free_object is None or not self.config.disturbances:
            return None
        wrench = np.zeros(6)
        for disturbance in self.config.disturbances:
            if disturbance.start <= t < disturbance.end:
                wrench[:3] += disturbance.force
                wrench[3:] += disturbance.torque
        return wrench if wrench.any() else None

    def _state_evaluation(self) -> Any:
        """Contact evaluation at the current state (cached until the state changes).

        By the contact model's ``evaluate_lean`` when it has one (the same evaluation
        without refreshing its geometry's Pinocchio data), else ``evaluate``.
        """
        if self._evaluation is None and self.contact_model is not None:
            model = self.contact_model
            evaluate = model.evaluate_lean if self._lean else model.evaluate
            self._evaluation = evaluate(self._q, self._v)
        return self._evaluation

    def _state_summary(self) -> LinkContactSummary | None:
        """Per-link contact summary at the current state (cached with the evaluation)."""
        evaluation = self._state_evaluation()
        if evaluation is None:
            return None
        if self._summary is None:
            self._summary = summarise_links(evaluation, self.world.n_links)
        return self._summary

    def _max_penetration(self) -> float | None:
        """Deepest penetration [m] at the current state, or None without a contact model.

        From ``evaluation.max_depth`` (the kernel's rows); a contact model of one's own
        without it goes through the per-link summary.
        """
        evaluation = self._state_evaluation()
        if evaluation is None:
            return None
        depth = getattr(evaluation, "max_depth", None)
        if depth is None:
            summary = self._state_summary()
            return None if summary is None else summary.max_penetration
        return float(depth)

    def _acceleration(
        self, q: np.ndarray, v: np.ndarray, evaluation: Any, disturbance: np.ndarray | None
    ) -> np.ndarray:
        """v̇ = ABA(q, v, τ_held + τ_contact + τ_disturbance) for one RK4 stage.

        Without an ``evaluation`` (the intermediate stages) the contact forces come from the
        contact model's lean ``stage_forces`` (no record built) when it has one.
        """
        tau = self._stage_tau
        if self.contact_model is not None:
            if evaluation is None and self._lean:
                generalized_force, object_force = self.contact_model.stage_forces(q, v)
            else:
                if evaluation is None:
                    evaluation = self.contact_model.evaluate(q, v)
                generalized_force = evaluation.generalized_force
                object_force = evaluation.object_force_world
            np.add(self._tau, generalized_force, out=tau)
            self._stage_object_force = object_force
        else:
            np.copyto(tau, self._tau)
        if disturbance is not None:
            # the free-flyer's generalised force is the wrench in the object frame
            rotation = pin.Quaternion(q[self._object_quaternion]).matrix()
            tau[self.world.object_v_slice] += np.concatenate(
                [rotation.T @ disturbance[:3], rotation.T @ disturbance[3:]]
            )
        return pin.aba(self.world.model, self.world.data, q, v, tau)

    def _rk4(self, t: float, dt: float) -> float:
        """Advance the state by one step; return the largest quaternion-norm error.

        Stage 1 reuses the contact evaluation at the current state (also what sensors and
        checks saw) and commits its contact memory: the state is accepted. The stage
        arithmetic (rates, stage states, the combination) is compiled
        (:mod:`hrsm.sim.stage_kernel`, equal to :func:`hrsm.sim.integrator.rk4_step`) into
        preallocated arrays; each stage then calls ``pinocchio.aba`` once.
        """
        q, v = self._q, self._v
        params, work = self._rk4_params_struct, self._rk4_work_struct
        dv, v_stage, q_unit = self._rk4_work.dv, self._rk4_work.v_stage, self._rk4_work.q_unit
        disturbance = self._object_disturbance(t)
        evaluation = self._state_evaluation()
        if evaluation is not None:
            self.contact_model.commit(evaluation.memory)
        # the object's impulse Σ b_i h F_i (no object: its force is always zero)
        impulse = self._object_impulse if self.world.free_object is not None else None
        stage_kernel.configuration_rate(params, work, q, v, self._rk4_work.dq[0])
        dv[0] = self._acceleration(q, v, evaluation, disturbance)
        if impulse is not None:
            impulse += (dt / 6.0) * self._stage_object_force
        for stage, h, weight in (
            (1, 0.5 * dt, dt / 3.0),
            (2, 0.5 * dt, dt / 3.0),
            (3, dt, dt / 6.0),
        ):
            stage_kernel.rk4_stage(params, work, q, v, stage, h)
            dv[stage] = self._acceleration(q_unit, v_stage, None, disturbance)
            if impulse is not None:
                impulse += weight * self._stage_object_force
        self._evaluation = None
        self._summary = None
        stage_kernel.rk4_combine(params, work, q, v, dt)
        return stage_kernel.normalise(params, q)

    def _scheme_step(self, t: float, dt: float) -> float:
        """:meth:`_rk4` for the integrator ``config.integrator`` of :mod:`hrsm.sim.integrator`."""
        name = self.config.integrator
        first = [self._state_evaluation()]  # stage 1 reuses the state's evaluation
        if first[0] is not None:
            self.contact_model.commit(first[0].memory)
        disturbance = self._object_disturbance(t)
        weights = iter(STAGE_WEIGHTS[name])

        def acceleration(q: np.ndarray, v: np.ndarray) -> np.ndarray:
            dv = self._acceleration(q, v, first.pop() if first else None, disturbance).copy()
            self._object_impulse += (next(weights) * dt) * self._stage_object_force
            return dv

        step = integrator_step(name)
        self._q[:], self._v[:] = step(
            self._rate, self._q, self._v, acceleration, dt, normalise=False
        )
        self._evaluation = None
        self._summary = None
        error = self._rate.quaternion_norm_error(self._q)
        self._rate.normalise(self._q)
        return error

    # ------------------------------------------------------------------ sensing and control
    def _measure(self, t: float) -> Measurement:
        """The snapshot at time t [s]: one read-only copy of the row, and views of it.

        The nine arrays are views of one read-only copy of the simulator's row (q, v and the
        readings; the joint angles and rates too, their indices being one contiguous range),
        handed to :meth:`Measurement.of_read_only` without further copies: the next tick's
        copy leaves this snapshot as it was. Fields that are the same columns (the joint
        angles and the arm's q of a fixed base) share one view (:meth:`_measurement_plan`).
        """
        self._sensor_readings()  # into the row's readings
        snapshot = self._row.copy()
        snapshot.flags.writeable = False
        plan = self._plan
        if plan is not None:
            columns, fields = plan
            views = [snapshot[where] for where in columns]
            values = {name: None if k < 0 else views[k] for name, k in fields}
            return Measurement.of_read_only(time=t, sensor_links=self._sensor_links, **values)
        layout = self._layout  # joint indices that are not one range: copies of them
        robot = self.world.robot
        q, v = snapshot[layout["q"]], snapshot[layout["v"]]
        object_pose = object_twist = None
        if self.world.free_object is not None and self.observe_object:
            object_pose = q[self.world.object_q_slice]
            object_twist = v[self.world.object_v_slice]
        return Measurement.of_read_only(
            time=t,
            arm_q=q[: robot.nq],
            arm_v=v[: robot.nv],
            joint_angles=_read_only(q[self._joint_q]),
            joint_rates=_read_only(v[self._joint_v]),
            base_quaternion=q[:4] if self._attitude else None,
            base_rate=v[:3] if self._attitude else None,
            object_pose=object_pose,
            object_twist=object_twist,
            sensor_links=self._sensor_links,
            sensor_forces=snapshot[layout["sensor_forces"]],
        )

    def _measurement_plan(
        self,
    ) -> tuple[tuple[slice, ...], tuple[tuple[str, int], ...]] | None:
        """The measurement's array fields as columns of the row: (distinct slices, fields).

        Each field names the index of its slice among the distinct ones (-1: None), so that
        fields over the same columns share one view. None when the joint indices are not
        one contiguous range (:meth:`_measure` then takes copies of them).
        """
        if not (isinstance(self._joint_q, slice) and isinstance(self._joint_v, slice)):
            return None
        world, robot, layout = self.world, self.world.robot, self._layout
        q0, v0 = layout["q"].start, layout["v"].start

        def shifted(where: slice, offset: int) -> slice:
            return slice(where.start + offset, where.stop + offset)

        observed = world.free_object is not None and self.observe_object
        wanted: dict[str, slice | None] = {
            "arm_q": slice(q0, q0 + robot.nq),
            "arm_v": slice(v0, v0 + robot.nv),
            "joint_angles": shifted(self._joint_q, q0),
            "joint_rates": shifted(self._joint_v, v0),
            "base_quaternion": slice(q0, q0 + 4) if self._attitude else None,
            "base_rate": slice(v0, v0 + 3) if self._attitude else None,
            "object_pose": shifted(world.object_q_slice, q0) if observed else None,
            "object_twist": shifted(world.object_v_slice, v0) if observed else None,
            "sensor_forces": layout["sensor_forces"],
        }
        columns: list[slice] = []
        fields: list[tuple[str, int]] = []
        for name, where in wanted.items():
            if where is not None and where not in columns:
                columns.append(where)
            fields.append((name, -1 if where is None else columns.index(where)))
        return tuple(columns), tuple(fields)

    def _true_link_forces(self) -> np.ndarray:
        n = self.world.n_links
        summary = self._state_summary()
        if summary is None:
            return np.zeros(n)
        return summary.normal_force

    def _sensor_readings(self) -> np.ndarray:
        """Each sensor's reading [N], (k,): the link's Σ f_n + bias + noise, dropped, clipped.

        Per sensor one normal draw then one uniform draw, in sensor order (the seeded stream).
        """
        if not self._sensor_parameters:
            return self._readings
        true = self._true_link_forces()
        readings, has_reading = self._readings, self._has_reading
        normal, uniform = self._rng.standard_normal, self._rng.random
        for index, row, bias, noise_std, dropout, saturation in self._sensor_parameters:
            noise = normal()
            lost = uniform() < dropout
            if lost and has_reading[index]:
                continue
            value = true[row] + bias + noise_std * noise
            readings[index] = min(max(value, 0.0), saturation)
            has_reading[index] = True
        return readings

    def _control(self, t: float) -> None:
        """One control tick at time t [s]: measure, compute, saturate and hold the command.

        Raises:
            SimulationDiverged: the controller returned NaN or infinite torques, overflowed
                computing them, or rejected the measured state (``InvalidStateError``): the
                run stops there like any divergence.
        """
        try:
            command = self.controller.compute(self._measure(t))
        except ArithmeticError as error:
            raise SimulationDiverged(t, f"the controller failed numerically: {error}") from None
        except InvalidStateError as error:  # e.g. the QP's check of a state gone non-finite
            raise SimulationDiverged(t, f"the controller rejected the state: {error}") from None
        joint, base = command.joint_torques, command.base_torque
        if type(joint) is not np.ndarray or joint.dtype is not _FLOAT:
            joint = np.asarray(joint, dtype=float)
        if type(base) is not np.ndarray or base.dtype is not _FLOAT:
            base = np.asarray(base, dtype=float)
        self._hold(t, joint, base)

    def _hold(self, t: float, joint: np.ndarray, base: np.ndarray) -> None:
        """Check, saturate and hold the torques in one compiled call, or raise.

        :func:`hrsm.sim.command_kernel.hold_command` checks every torque finite, saturates,
        flags and writes the held τ. A command with a non-finite torque or of the wrong
        shape raises, naming what is wrong.
        """
        if joint.shape == self._joint_shape and base.shape == (3,):
            status = hold_command(self._hold_params, self._hold_work, joint, base)
            if status >= 0:
                self._saturated = status == 1
                self._saturation_count += status
                return
        if not (all_finite(joint) and all_finite(base)):
            self._refuse_non_finite(t, joint, base)  # the exact element-wise checks
        raise InvalidParameterError(
            "command", (joint.shape, base.shape), f"joint torques {self._joint_shape}, base (3,)"
        )

    @staticmethod
    def _refuse_non_finite(t: float, joint: np.ndarray, base: np.ndarray) -> None:
        """Raise naming the non-finite joint torques and base torque, if there are any."""
        bad_joints = np.flatnonzero(~np.isfinite(joint)) + 1 if joint.ndim == 1 else []
        bad_base = base.ndim == 1 and not np.all(np.isfinite(base))
        if len(bad_joints) or bad_base:
            listed = ", ".join(str(int(j)) for j in bad_joints[:8])
            listed += ", ..." if len(bad_joints) > 8 else ""
            where = [f"{len(bad_joints)} joints: {listed}"] if len(bad_joints) else []
            where += ["base"] if bad_base else []
            raise SimulationDiverged(
                t, f"the controller returned non-finite torques ({', '.join(where)})"
            )

    # ------------------------------------------------------------------ checks and logs
    def _check(self, t: float, quaternion_error: float) -> None:
        """The every-step stop rules, kept cheap: one dot product and the contacts' max depth.

        ‖q‖² + ‖v‖² (one dot product over the row's q and v, which are adjacent) below the
        bound squared (with a 1e-9 margin for the sum's rounding) proves every |x| within
        the bound and the state finite (NaN or inf fail the comparison); otherwise
        :meth:`_check_state` decides exactly, with its messages. The penetration is the
        evaluation's ``max_depth`` (from the contact kernel's rows, an attribute), so the
        per-link summary is built only at the log and control rate.
        """
        qv = self._qv
        if not (float(qv @ qv) <= self._bound_squared):
            self._check_state(t)
        if quaternion_error > self.config.quaternion_tolerance:
            raise SimulationDiverged(
                t,
                f"quaternion norm off by {quaternion_error:.3g} "
                f"(> {self.config.quaternion_tolerance:g}) within one step",
            )
        evaluation = self._state_evaluation()
        if evaluation is None:
            return
        # the evaluation's attribute (set from the kernel's rows when it was built); a
        # contact model of one's own without it goes through the per-link summary
        depth = getattr(evaluation, "max_depth", None)
        if depth is None:
            depth = self._max_penetration()
        if depth is not None and depth > self.config.max_penetration:
            raise SimulationDiverged(
                t,
                f"penetration {depth * 1e3:.2f} mm exceeds "
                f"{self.config.max_penetration * 1e3:.2f} mm",
            )

    def _check_state(self, t: float) -> None:
        """Raise when q or v is not finite or some |x| exceeds ``config.state_bound``."""
        largest_q = float(np.abs(self._q).max())
        largest_v = float(np.abs(self._v).max())
        if not (math.isfinite(largest_q) and math.isfinite(largest_v)):
            raise SimulationDiverged(t, "non-finite state (NaN or inf in q or v)")
        bound = self.config.state_bound
        largest = max(largest_q, largest_v)
        if largest > bound:
            raise SimulationDiverged(t, f"state magnitude {largest:.3g} exceeds {bound:.3g}")

    def _check_initial_contacts(self) -> None:
        """Refuse an initial state whose bodies already penetrate beyond the stop rule."""
        evaluation = self._state_evaluation()
        if evaluation is None:
            return
        limit = self.config.max_penetration
        deep = [c for c in evaluation.contacts if c.depth > limit]
        if not deep:
            return
        deep.sort(key=lambda contact: -contact.depth)
        pairs = ", ".join(
            f"link {c.pair.link} into {c.pair.other!r} by {c.depth * 1e3:.1f} mm" for c in deep[:4]
        )
        more = f" and {len(deep) - 4} more pairs" if len(deep) > 4 else ""
        raise InvalidStateError(
            "initial state (q0)",
            pairs + more,
            f"no penetration deeper than max_penetration = {limit * 1e3:g} mm: move the "
            "object or obstacle, or the initial joint angles",
        )

    def _sample(self, t: float) -> dict[str, Any]:
        q, v = self._q, self._v
        world = self.world
        sample: dict[str, Any] = {
            "time": t,
            "q": q,
            "v": v,
            "tau_commanded": self._commanded_joint,
            "tau_applied": self._applied_joint,
            "torque_saturated": self._saturated,
            "sensor_forces": self._readings,
        }
        if self._attitude:
            quaternion = q[:4]
            rotation = pin.Quaternion(quaternion[3], *quaternion[:3]).matrix()
            sample["base_quaternion"] = quaternion
            sample["base_rpy"] = pin.rpy.matrixToRpy(rotation)
            sample["base_torque_commanded"] = self._commanded_base
            sample["base_torque_applied"] = self._applied_base
        if world.free_object is not None:
            sample["object_pose"] = q[world.object_q_slice]
            sample["object_velocity"] = v[world.object_v_slice]
        summary = self._state_summary()
        if summary is not None and not (self._zero_rows and is_contact_free(summary)):
            # a contact-free state's per-link channels are zeros: once the log has them, its
            # zero-filled rows already hold them (LogBuffer leaves a channel a sample omits)
            _put_contact_channels(sample, summary)
        if summary is not None and world.free_object is not None:
            sample["object_contact_wrench"] = summary.object_wrench
            sample["object_contact_impulse"] = self._object_impulse
        signals = getattr(self.controller, "signals", None)
        if callable(signals):
            for name, value in signals().items():
                sample[f"ctrl_{name}"] = value
        return sample

    def _sample_unpacked(self, t: float) -> dict[str, Any]:
        """:meth:`_sample` without the channels the log keeps as columns of the row.

        Once the log has packed them (:meth:`LogBuffer.pack`), the row (time, q, v, the
        torques, readings and impulse) is copied whole by ``record``; this writes the time
        into it and returns the rest: the saturation flag, the base's roll-pitch-yaw, the
        per-link contact channels (omitted for a contact-free state) and wrench, and the
        controller's signals.
        """
        self._row[0] = t
        sample: dict[str, Any] = {"torque_saturated": self._saturated}
        if self._attitude:
            quaternion = self._q[:4]
            rotation = pin.Quaternion(quaternion[3], *quaternion[:3]).matrix()
            sample["base_rpy"] = pin.rpy.matrixToRpy(rotation)
        summary = self._state_summary()
        if summary is not None:
            if not is_contact_free(summary):
                _put_contact_channels(sample, summary)
            if self.world.free_object is not None:
                sample["object_contact_wrench"] = summary.object_wrench
        signals = self._log_signals
        if signals is not None:
            names = self._signal_names
            for name, value in signals().items():
                channel = names.get(name)
                if channel is None:
                    channel = names[name] = f"ctrl_{name}"
                sample[channel] = value
        return sample

    def _pack_log(self, log: LogBuffer, first: dict[str, Any]) -> bool:
        """Let the log keep the row's channels as columns of one block (after sample 0).

        Returns whether it packed every one of them that the first sample wrote: then each
        later sample is :meth:`_sample_unpacked` plus one copy of the row; otherwise (a
        channel that did not fit, not expected) every sample stays the full :meth:`_sample`.
        """
        layout = self._layout
        wanted = {name: layout[name] for name in _ROW_CHANNELS}
        packed = log.pack(layout["width"].stop, wanted)
        # the controller's signals without their copies when it offers them (the log copies)
        signals = getattr(self.controller, "signals_view", None)
        if not callable(signals):
            signals = getattr(self.controller, "signals", None)
        self._log_signals = signals if callable(signals) else None
        return packed == {name for name in _ROW_CHANNELS if name in first}

    # ------------------------------------------------------------------ the run
    def run(
        self,
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        duration: float = 1.0,
        out_dir: str | os.PathLike[str] | None = None,
        progress: bool = True,
        observer: Callable[[float, np.ndarray, LinkContactSummary | None], object] | None = None,
    ) -> RunResult:
        """Simulate ``duration`` seconds from (q0, v0).

        Args:
            q0: World configuration, shape (world.nq,) (see :meth:`World.initial_configuration`).
            v0: World velocity, shape (world.nv,); zero by default.
            duration: Simulated time [s], > 0.
            out_dir: Folder for ``log.npz`` and ``run.json``; nothing is written when None.
            progress: Show a progress bar (simulated time, real-time factor).
            observer: Called after every physics step with (t, q, per-link contact summary or
                None), e.g. :class:`hrsm.viz.LiveView.update`, which throttles itself; it must
                not modify q.

        Returns:
            The log and metadata.

        Raises:
            SimulationDiverged: after saving the partial log (when ``out_dir`` is given); also
                when the controller returns non-finite torques.
            RunInterrupted: (a KeyboardInterrupt) on Ctrl-C or SIGTERM, after saving the
                partial log with status ``interrupted`` and ``interrupted_by`` the signal.
            InvalidParameterError: before the first step, when the run would take more than
                :data:`MAX_PHYSICS_STEPS` steps or its log more than :data:`MAX_LOG_BYTES`.
            InvalidStateError: before the first step, when two bodies already penetrate
                deeper than the stop rule's ``max_penetration`` (naming them).
        """
        world = self.world
        duration = float(duration)
        if not math.isfinite(duration) or duration <= 0.0:
            raise InvalidParameterError("duration", duration, "a finite time > 0 [s]")
        v0 = np.zeros(world.nv) if v0 is None else v0
        q0, v0 = world.check_state(q0, v0)
        if self._attitude and abs(float(np.linalg.norm(q0[:4])) - 1.0) > 1e-9:
            raise InvalidStateError(
                "q0[0:4] (base quaternion)", q0[:4].tolist(), "a unit quaternion"
            )
        config = self.config
        dt = config.physics_step
        n_steps = round(duration / dt)
        if n_steps > MAX_PHYSICS_STEPS:
            raise InvalidParameterError(
                "duration",
                duration,
                f"at most MAX_PHYSICS_STEPS = {MAX_PHYSICS_STEPS:.0e} physics steps of "
                f"dt_sim = {dt:g} s, i.e. <= {MAX_PHYSICS_STEPS * dt:g} s",
            )
        self.reset(q0, v0)
        self._check_initial_contacts()
        log = LogBuffer(n_steps // config.steps_per_log + 1)
        info = self._info(duration)
        status = "completed"
        failure: SimulationDiverged | None = None
        interrupted: str | None = None
        bar = _progress_bar(duration, progress)
        wall_start = time.perf_counter()
        t = 0.0
        step = 0
        signals = contextlib.ExitStack()  # SIGTERM stops the run like Ctrl-C (saved, interrupted)
        try:
            signals.enter_context(sigterm_as_interrupt())
            self._control(0.0)
            first = self._sample(0.0)
            log.record(first)
            self._zero_rows = True  # every channel exists: later samples may omit zeros
            _check_log_size(log, n_steps // config.steps_per_log + 1, duration, config.log_dt)
            if self._pack_log(log, first):
                sample, row = self._sample_unpacked, self._row
            else:
                sample, row = self._sample, None
            advance, check = self._advance, self._check
            per_control, per_log = config.steps_per_control, config.steps_per_log  # properties
            for step in range(1, n_steps + 1):
                try:
                    quaternion_error = advance(t, dt)
                except (ArithmeticError, GeometryError, InvalidStateError) as error:
                    # an intermediate RK4 stage left the valid domain (overflow, NaN pose)
                    raise SimulationDiverged(
                        t + dt, f"numerical failure within the step from t = {t:.6f} s: {error}"
                    ) from None
                t = step * dt
                check(t, quaternion_error)
                if step % per_control == 0 and step < n_steps:
                    self._control(t)
                if step % per_log == 0:
                    log.record(sample(t), row)
                if observer is not None:
                    observer(t, self._q, self._state_summary())
                if bar is not None and step % 200 == 0:
                    _advance(bar, t, wall_start)
        except SimulationDiverged as error:
            status, failure = "diverged", error
            if log.count == 0:  # the first command failed: keep the (checked) initial state
                log.record(self._sample(t))
        except KeyboardInterrupt as error:
            status, interrupted = "interrupted", interrupt_signal_name(error)
        finally:
            signals.close()
            if bar is not None:
                bar.close()
        wall = time.perf_counter() - wall_start
        info.update(
            status=status,
            simulated_time_s=t,
            wall_time_s=wall,
            realtime_factor=t / wall if wall > 0 else None,
            torque_saturation_ticks=self._saturation_count,
            steps=step,
        )
        if failure is not None:
            info.update(failure_time_s=failure.time, failure_cause=failure.cause)
        if interrupted is not None:
            info.update(interrupted_by=interrupted)
        result = RunResult(log.arrays(), info, status)
        if out_dir is not None:
            result.path = RunRecord.save(out_dir, result.log, info)
        if failure is not None:
            failure.result = result
            raise failure
        if interrupted is not None:
            raise RunInterrupted(t, interrupted, result, result.path)
        return result

    def reset(self, q0: np.ndarray, v0: np.ndarray | None = None) -> None:
        """Set the state to (q0, v0) [world layout], clear contact memory, sensors and impulse."""
        world = self.world
        v0 = np.zeros(world.nv) if v0 is None else v0
        q0, v0 = world.check_state(q0, v0)
        # the state, the held command, the readings and the object's impulse are views of
        # one float row (see _row_layout): a log sample copies it whole, a measurement once
        layout = self._layout
        self._row = np.zeros(layout["width"].stop)
        self._q = self._row[layout["q"]]
        self._v = self._row[layout["v"]]
        self._qv = self._row[layout["q"].start : layout["v"].stop]  # q then v: the stop rule
        self._q[:] = q0
        self._v[:] = v0
        self._dq = np.zeros((4, world.nq))
        self._rng = np.random.default_rng(self.config.seed)
        self._readings = self._row[layout["sensor_forces"]]
        self._has_reading = np.zeros(len(self.config.sensors), dtype=bool)
        # the held command: joint torques then base torque in one array, as commanded and
        # as applied (saturated), and views of each part
        n = world.n_links
        self._commanded = self._row[layout["commanded"]]
        self._applied = self._row[layout["applied"]]
        self._commanded_joint, self._commanded_base = self._commanded[:n], self._commanded[n:]
        self._applied_joint, self._applied_base = self._applied[:n], self._applied[n:]
        self._hold_work = as_struct(HoldWork(self._commanded, self._applied, self._tau))
        self._tau[:] = 0.0
        self._saturated = False
        self._saturation_count = 0
        self._evaluation = None
        self._summary = None
        self._zero_rows = False  # whether the log's channels exist (see _sample)
        self._log_signals: Callable[[], dict[str, Any]] | None = None  # see _pack_log
        self._signal_names: dict[str, str] = {}  # a signal's name -> its channel's
        self._dv = np.zeros((3, world.nv))
        self._object_impulse = self._row[layout["object_contact_impulse"]]
        self._stage_object_force = np.zeros(3)
        self._time = 0.0
        if self.contact_model is not None and hasattr(self.contact_model, "reset"):
            self.contact_model.reset()

    def _row_layout(self) -> dict[str, slice]:
        """Where each part of the simulator's float row lies: name -> columns.

        The row is [t | q (nq) | v (nv) | commanded (n_links + 3) | applied (n_links + 3) |
        sensor readings (k) | the object's impulse (3)]; the log channels that are parts of it
        (the base quaternion and the object's pose are columns of q, the object's velocity
        of v, the joint and base torques of the commands) are named by their channel, so
        that the log can keep them as column views of its block (:meth:`LogBuffer.pack`).
        ``width`` is the row's length (as ``slice(0, width)``).
        """
        world = self.world
        n, k = world.n_links, len(self.config.sensors)
        q = slice(1, 1 + world.nq)
        v = slice(q.stop, q.stop + world.nv)
        commanded = slice(v.stop, v.stop + n + 3)
        applied = slice(commanded.stop, commanded.stop + n + 3)
        readings = slice(applied.stop, applied.stop + k)
        impulse = slice(readings.stop, readings.stop + 3)
        object_q, object_v = world.object_q_slice, world.object_v_slice
        return {
            "time": slice(0, 1),
            "q": q,
            "v": v,
            "commanded": commanded,
            "applied": applied,
            "tau_commanded": slice(commanded.start, commanded.start + n),
            "tau_applied": slice(applied.start, applied.start + n),
            "sensor_forces": readings,
            "base_quaternion": slice(q.start, q.start + 4),
            "base_torque_commanded": slice(commanded.start + n, commanded.stop),
            "base_torque_applied": slice(applied.start + n, applied.stop),
            "object_pose": slice(q.start + object_q.start, q.start + object_q.stop),
            "object_velocity": slice(v.start + object_v.start, v.start + object_v.stop),
            "object_contact_impulse": impulse,
            "width": slice(0, impulse.stop),
        }

    def step(self, t: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """One physics step of dt_sim with the held torques (no control, log or checks).

        For benchmarks and custom loops; :meth:`reset` first.

        Returns:
            The new (q, v) (views of the simulator's state: copy them to keep them).
        """
        dt = self.config.physics_step
        self._advance(self._time if t is None else t, dt)
        self._time += dt
        return self._q, self._v

    def _info(self, duration: float) -> dict[str, Any]:
        world = self.world
        robot = world.robot
        return {
            "duration_s": duration,
            "seed": self.config.seed,
            "config": asdict(self.config),
            "arm": asdict(robot.arm),
            "base_motion": robot.base_motion.value,
            "obstacles": [asdict(c) for c in world.obstacles],
            "free_object": asdict(world.free_object) if world.free_object else None,
            "controller": type(self.controller).__name__,
            "sensor_links": self._sensor_links.tolist(),
            "layout": {
                "arm_nq": world.arm_nq,
                "arm_nv": world.arm_nv,
                "object_q": [world.object_q_slice.start, world.object_q_slice.stop],
                "object_v": [world.object_v_slice.start, world.object_v_slice.stop],
                "joint_q": robot.joint_q_indices.tolist(),
                "joint_v": robot.joint_v_indices.tolist(),
            },
            "description": self.description,
            "versions": package_versions(),
        }


_FLOAT = np.dtype(float)
#: The log channels that are columns of the simulator's row (see ``Simulator._row_layout``).
_ROW_CHANNELS = (
    "time",
    "q",
    "v",
    "tau_commanded",
    "tau_applied",
    "sensor_forces",
    "base_quaternion",
    "base_torque_commanded",
    "base_torque_applied",
    "object_pose",
    "object_velocity",
    "object_contact_impulse",
)


def _put_contact_channels(sample: dict[str, Any], summary: LinkContactSummary) -> None:
    """Write a state's per-link contact channels (and its max penetration) into a log sample."""
    sample["link_in_contact"] = summary.in_contact
    sample["link_object_contact"] = summary.object_contact
    sample["link_normal_force"] = summary.normal_force
    sample["link_penetration"] = summary.penetration
    sample["link_contact_point"] = summary.contact_point
    sample["link_contact_force"] = summary.contact_force
    sample["max_penetration"] = summary.max_penetration


def _as_slice(indices: np.ndarray) -> slice | np.ndarray:
    """``indices`` as the equivalent slice when they are one increasing range, else a copy."""
    indices = np.asarray(indices, dtype=int)
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices.copy()


def _read_only(array: np.ndarray) -> np.ndarray:
    """``array`` made read-only (in place) and returned."""
    array.flags.writeable = False
    return array


def _check_log_size(log: LogBuffer, samples: int, duration: float, log_dt: float) -> None:
    """Refuse a run whose log of ``samples`` samples would exceed :data:`MAX_LOG_BYTES`."""
    per_sample = log.bytes_per_sample
    size = per_sample * samples
    if size > MAX_LOG_BYTES:
        longest = (MAX_LOG_BYTES // max(per_sample, 1) - 1) * log_dt
        raise InvalidParameterError(
            "duration",
            duration,
            f"at most {longest:g} s with log_dt = {log_dt:g} s: {samples} samples of "
            f"{per_sample} bytes would take {size / 1024**3:.3g} GiB, above MAX_LOG_BYTES = "
            f"{MAX_LOG_BYTES / 1024**3:g} GiB (shorten the run or raise log_dt)",
        )


#: Seconds between progress updates when stderr is not a terminal (a log file, CI, a sweep
#: worker), where every tqdm update is a new chunk of the log; a terminal gets tqdm's 0.1 s.
NON_TERMINAL_PROGRESS_INTERVAL_S = 30.0


def _progress_bar(duration: float, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    try:
        terminal = sys.stderr.isatty()
    except (AttributeError, ValueError):  # replaced or closed stderr
        terminal = False
    return tqdm(
        total=round(duration, 6),
        unit="s sim",
        bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s {postfix}",
        mininterval=0.1 if terminal else NON_TERMINAL_PROGRESS_INTERVAL_S,
        file=sys.stderr,
    )


def _advance(bar: Any, t: float, wall_start: float) -> None:
    """Move the bar to t [s]; tqdm prints only when its ``mininterval`` has passed."""
    wall = time.perf_counter() - wall_start
    bar.set_postfix_str(f"RTF {t / wall:.2f}" if wall > 0 else "", refresh=False)
    bar.update(round(t, 6) - bar.n)
