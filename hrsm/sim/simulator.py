"""The closed-loop simulator: RK4 physics, zero-order-hold control, sensors, logs, stop rules.

Loop structure (one physics step of ``dt_sim``):

    1. At a control tick (every ``dt_ctrl``): read the sensors at the current state, give the
       controller its :class:`Measurement`, saturate its :class:`Command` and hold it.
    2. RK4 over the world model (arm, base, free object): each of the four stages evaluates
       the contact forces at its own state and calls ``pinocchio.aba`` once. Contact memory
       (the impact speed of each touching pair) is committed only at accepted states.
    3. Check the new state (finite, bounded, quaternions unit, penetration bounded); a failed
       check raises :class:`SimulationDiverged` after saving the log so far.
    4. At a log tick (every ``log_dt``): record one sample.

The contact model is optional (free motion without one). It must provide
``evaluate(q, v) -> evaluation`` with ``generalized_force`` (nv,), ``max_penetration`` [m],
``link_normal_forces`` (n_links,) [N], ``link_in_contact`` (n_links,) bool, ``object_wrench``
(6,) or None, and ``commit(evaluation)`` to accept an evaluation at a step boundary.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from hrsm.errors import InvalidParameterError, InvalidStateError, SimulationDiverged
from hrsm.model.world import World
from hrsm.params import BaseMotion
from hrsm.sim.config import SimulationConfig
from hrsm.sim.integrator import ConfigurationRate
from hrsm.sim.interface import Command, Controller, Measurement
from hrsm.sim.log import LogBuffer, RunRecord, package_versions

__all__ = ["RunResult", "SimulationDiverged", "Simulator"]  # SimulationDiverged: from hrsm.errors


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
        self._attitude = robot.base_motion is BaseMotion.ATTITUDE
        self._joint_v = robot.joint_v_indices.copy()
        self._joint_q = robot.joint_q_indices.copy()
        self._torque_limit = (
            self.config.joint_torque_limit
            if self.config.joint_torque_limit is not None
            else robot.arm.joint_torque_limit
        )
        start = world.object_q_slice.start
        self._object_quaternion = slice(start + 3, start + 7)
        self._sensor_links = np.array([s.link for s in self.config.sensors], dtype=int)
        self._tau = np.zeros(world.nv)
        self._stage_tau = np.zeros(world.nv)
        self._evaluation: Any = None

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
        """Contact evaluation at the current state (cached until the state changes)."""
        if self._evaluation is None and self.contact_model is not None:
            self._evaluation = self.contact_model.evaluate(self._q, self._v)
        return self._evaluation

    def _acceleration(
        self, q: np.ndarray, v: np.ndarray, evaluation: Any, disturbance: np.ndarray | None
    ) -> np.ndarray:
        """v̇ = ABA(q, v, τ_held + τ_contact + τ_disturbance) for one RK4 stage."""
        tau = self._stage_tau
        np.copyto(tau, self._tau)
        if self.contact_model is not None:
            if evaluation is None:
                evaluation = self.contact_model.evaluate(q, v)
            tau += evaluation.generalized_force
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
        checks saw) and commits its contact memory: the state is accepted.
        """
        q, v = self._q, self._v
        rate = self._rate
        disturbance = self._object_disturbance(t)
        evaluation = self._state_evaluation()
        if evaluation is not None:
            self.contact_model.commit(evaluation)
        dq1 = rate(q, v, self._dq[0])
        dv1 = self._dv[0]
        dv1[:] = self._acceleration(q, v, evaluation, disturbance)
        q2 = q + 0.5 * dt * dq1
        v2 = v + 0.5 * dt * dv1
        dq2 = rate(q2, v2, self._dq[1])
        dv2 = self._dv[1]
        dv2[:] = self._acceleration(rate.normalised(q2), v2, None, disturbance)
        q3 = q + 0.5 * dt * dq2
        v3 = v + 0.5 * dt * dv2
        dq3 = rate(q3, v3, self._dq[2])
        dv3 = self._dv[2]
        dv3[:] = self._acceleration(rate.normalised(q3), v3, None, disturbance)
        q4 = q + dt * dq3
        v4 = v + dt * dv3
        dq4 = rate(q4, v4, self._dq[3])
        dv4 = self._acceleration(rate.normalised(q4), v4, None, disturbance)
        q += (dt / 6.0) * (dq1 + 2.0 * dq2 + 2.0 * dq3 + dq4)
        v += (dt / 6.0) * (dv1 + 2.0 * dv2 + 2.0 * dv3 + dv4)
        self._evaluation = None
        error = rate.quaternion_norm_error(q)
        rate.normalise(q)
        return error

    # ------------------------------------------------------------------ sensing and control
    def _measure(self, t: float) -> Measurement:
        robot = self.world.robot
        q, v = self._q, self._v
        readings = self._sensor_readings()
        object_pose = object_twist = None
        if self.world.free_object is not None and self.observe_object:
            object_pose = q[self.world.object_q_slice]
            object_twist = v[self.world.object_v_slice]
        return Measurement(
            time=t,
            arm_q=q[: robot.nq],
            arm_v=v[: robot.nv],
            joint_angles=q[self._joint_q],
            joint_rates=v[self._joint_v],
            base_quaternion=q[:4] if self._attitude else None,
            base_rate=v[:3] if self._attitude else None,
            object_pose=object_pose,
            object_twist=object_twist,
            sensor_links=self._sensor_links,
            sensor_forces=readings,
        )

    def _true_link_forces(self) -> np.ndarray:
        n = self.world.n_links
        evaluation = self._state_evaluation()
        if evaluation is None:
            return np.zeros(n)
        return np.asarray(evaluation.link_normal_forces)

    def _sensor_readings(self) -> np.ndarray:
        true = self._true_link_forces()
        readings = self._readings
        for index, sensor in enumerate(self.config.sensors):
            noise = self._rng.standard_normal()
            lost = self._rng.random() < sensor.dropout_probability
            if lost and self._has_reading[index]:
                continue
            value = true[sensor.link - 1] + sensor.bias + sensor.noise_std * noise
            readings[index] = min(max(value, 0.0), sensor.saturation)
            self._has_reading[index] = True
        return readings

    def _apply(self, command: Command) -> None:
        robot = self.world.robot
        joint = np.asarray(command.joint_torques, dtype=float)
        base = np.asarray(command.base_torque, dtype=float)
        if joint.shape != (robot.n_links,) or base.shape != (3,):
            raise InvalidParameterError(
                "command", (joint.shape, base.shape), f"joint torques ({robot.n_links},), base (3,)"
            )
        if not (np.all(np.isfinite(joint)) and np.all(np.isfinite(base))):
            raise InvalidStateError("command", joint.tolist(), "finite torques")
        self._commanded_joint[:] = joint
        self._commanded_base[:] = base
        limit = self._torque_limit
        np.clip(joint, -limit, limit, out=self._applied_joint)
        np.clip(
            base,
            -self.config.base_torque_limit,
            self.config.base_torque_limit,
            out=self._applied_base,
        )
        self._saturated = bool(
            np.any(np.abs(joint) > limit)
            or (self._attitude and np.any(np.abs(base) > self.config.base_torque_limit))
        )
        self._saturation_count += int(self._saturated)
        self._tau[:] = 0.0
        self._tau[self._joint_v] = self._applied_joint
        if self._attitude:
            self._tau[:3] = self._applied_base

    # ------------------------------------------------------------------ checks and logs
    def _check(self, t: float, quaternion_error: float) -> None:
        q, v = self._q, self._v
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise SimulationDiverged(t, "non-finite state (NaN or inf in q or v)")
        bound = self.config.state_bound
        largest = max(float(np.max(np.abs(q))), float(np.max(np.abs(v))))
        if largest > bound:
            raise SimulationDiverged(t, f"state magnitude {largest:.3g} exceeds {bound:.3g}")
        if quaternion_error > self.config.quaternion_tolerance:
            raise SimulationDiverged(
                t,
                f"quaternion norm off by {quaternion_error:.3g} "
                f"(> {self.config.quaternion_tolerance:g}) within one step",
            )
        evaluation = self._state_evaluation()
        if evaluation is not None:
            depth = float(evaluation.max_penetration)
            if depth > self.config.max_penetration:
                raise SimulationDiverged(
                    t,
                    f"penetration {depth * 1e3:.2f} mm exceeds "
                    f"{self.config.max_penetration * 1e3:.2f} mm",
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
        evaluation = self._state_evaluation()
        if evaluation is not None:
            sample["link_in_contact"] = np.asarray(evaluation.link_in_contact, dtype=bool)
            sample["link_normal_force"] = evaluation.link_normal_forces
            sample["link_penetration"] = evaluation.link_penetration
            sample["max_penetration"] = evaluation.max_penetration
            if world.free_object is not None and evaluation.object_wrench is not None:
                sample["object_contact_wrench"] = evaluation.object_wrench
        signals = getattr(self.controller, "signals", None)
        if callable(signals):
            for name, value in signals().items():
                sample[f"ctrl_{name}"] = value
        return sample

    # ------------------------------------------------------------------ the run
    def run(
        self,
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        duration: float = 1.0,
        out_dir: str | os.PathLike[str] | None = None,
        progress: bool = True,
    ) -> RunResult:
        """Simulate ``duration`` seconds from (q0, v0).

        Args:
            q0: World configuration, shape (world.nq,) (see :meth:`World.initial_configuration`).
            v0: World velocity, shape (world.nv,); zero by default.
            duration: Simulated time [s], > 0.
            out_dir: Folder for ``log.npz`` and ``run.json``; nothing is written when None.
            progress: Show a progress bar (simulated time, real-time factor).

        Returns:
            The log and metadata.

        Raises:
            SimulationDiverged: after saving the partial log (when ``out_dir`` is given).
            KeyboardInterrupt: after saving the partial log.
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
        self._q = q0.copy()
        self._v = v0.copy()
        self._dq = np.zeros((4, world.nq))
        self._rng = np.random.default_rng(config.seed)
        self._readings = np.zeros(len(config.sensors))
        self._has_reading = np.zeros(len(config.sensors), dtype=bool)
        self._commanded_joint = np.zeros(world.n_links)
        self._commanded_base = np.zeros(3)
        self._applied_joint = np.zeros(world.n_links)
        self._applied_base = np.zeros(3)
        self._saturated = False
        self._saturation_count = 0
        self._evaluation = None
        self._dv = np.zeros((3, world.nv))
        if self.contact_model is not None and hasattr(self.contact_model, "reset"):
            self.contact_model.reset()
        log = LogBuffer(n_steps // config.steps_per_log + 1)
        info = self._info(duration)
        status = "completed"
        failure: SimulationDiverged | None = None
        interrupted = False
        bar = _progress_bar(duration, progress)
        wall_start = time.perf_counter()
        t = 0.0
        step = 0
        try:
            self._apply(self.controller.compute(self._measure(0.0)))
            log.record(self._sample(0.0))
            for step in range(1, n_steps + 1):
                quaternion_error = self._rk4(t, dt)
                t = step * dt
                self._check(t, quaternion_error)
                if step % config.steps_per_control == 0 and step < n_steps:
                    self._apply(self.controller.compute(self._measure(t)))
                if step % config.steps_per_log == 0:
                    log.record(self._sample(t))
                if bar is not None and step % 200 == 0:
                    _advance(bar, t, wall_start)
        except SimulationDiverged as error:
            status, failure = "diverged", error
        except KeyboardInterrupt:
            status, interrupted = "interrupted", True
        finally:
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
        result = RunResult(log.arrays(), info, status)
        if out_dir is not None:
            result.path = RunRecord.save(out_dir, result.log, info)
        if failure is not None:
            failure.result = result
            raise failure
        if interrupted:
            raise KeyboardInterrupt
        return result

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


def _progress_bar(duration: float, enabled: bool) -> Any:
    if not enabled:
        return None
    from tqdm import tqdm

    return tqdm(
        total=round(duration, 6),
        unit="s sim",
        bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} s {postfix}",
    )


def _advance(bar: Any, t: float, wall_start: float) -> None:
    wall = time.perf_counter() - wall_start
    bar.n = round(t, 6)
    bar.set_postfix_str(f"RTF {t / wall:.2f}" if wall > 0 else "")
    bar.refresh()
