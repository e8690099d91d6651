"""Fixed-step integrators on Pinocchio configurations with quaternions: RK4, Heun, symplectic Euler.

Quaternion coordinates are integrated as ordinary coordinates with their exact kinematic rate
(q̇ = ½ q ⊗ (ω, 0) for a body-frame ω), then renormalised once per step. This keeps the
classical fourth order of RK4 (the normalisation error is of higher order), which a naive
"integrate the averaged tangent vector" update on SO(3) would lose.

The three schemes, for (q̇, v̇) = (rate(q, v), a(q, v)) and a step h:

    * ``"rk4"``: classical Runge–Kutta 4, four evaluations of a, order 4;
    * ``"heun"``: Heun's RK2 (explicit trapezoid), two evaluations, order 2;
    * ``"semi_implicit_euler"``: v⁺ = v + h a(q, v), q⁺ = q ⊕ h rate(q, v⁺) (symplectic
      Euler), one evaluation, order 1, no secular energy drift on a conservative system.

:data:`STAGE_WEIGHTS` gives each scheme's quadrature weights b_i of its evaluations (a
stage-weighted sum Σ b_i h F_i of a force is the impulse the step applies).

Supported joints: revolute (any axis), spherical, free-flyer; those are all hrsm builds.

The configuration rate, the renormalisation and RK4's stages and update are the compiled
kernels of :mod:`hrsm.sim.stage_kernel` (the simulator's RK4 calls them directly).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pinocchio as pin

from hrsm.errors import InvalidParameterError
from hrsm.sim.stage_kernel import (
    RateParams,
    configuration_rate,
    normalise,
    rk4_combine,
    rk4_stage,
    rk4_work,
)

__all__ = [
    "INTEGRATORS",
    "STAGE_WEIGHTS",
    "ConfigurationRate",
    "heun_step",
    "integrator_step",
    "rk4_step",
    "semi_implicit_euler_step",
]

AccelerationFunction = Callable[[np.ndarray, np.ndarray], np.ndarray]


class ConfigurationRate:
    """Map (q, v) to q̇ for a model made of revolute, spherical and free-flyer joints.

    Args:
        model: The Pinocchio model.

    Raises:
        InvalidParameterError: if the model has a joint of another type.
    """

    def __init__(self, model: pin.Model) -> None:
        self.nq = int(model.nq)
        self.nv = int(model.nv)
        revolute_q: list[int] = []
        revolute_v: list[int] = []
        self.spherical: list[tuple[int, int]] = []
        self.free_flyers: list[tuple[int, int]] = []
        for joint_id in range(1, model.njoints):
            joint = model.joints[joint_id]
            name = joint.shortname()
            iq, iv = int(joint.idx_q), int(joint.idx_v)
            if name.startswith("JointModelR") and joint.nq == 1:
                revolute_q.append(iq)
                revolute_v.append(iv)
            elif name == "JointModelSpherical":
                self.spherical.append((iq, iv))
            elif name == "JointModelFreeFlyer":
                self.free_flyers.append((iq, iv))
            else:
                raise InvalidParameterError(
                    f"joint '{model.names[joint_id]}'",
                    name,
                    "a revolute, spherical or free-flyer joint",
                )
        self.revolute_q = np.asarray(revolute_q, dtype=int)
        self.revolute_v = np.asarray(revolute_v, dtype=int)
        quaternions = [iq for iq, _ in self.spherical] + [iq + 3 for iq, _ in self.free_flyers]
        self.params = RateParams(
            revolute=np.stack([self.revolute_q, self.revolute_v], axis=1).astype(np.int64),
            spherical=np.array(self.spherical, dtype=np.int64).reshape(-1, 2),
            free_flyers=np.array(self.free_flyers, dtype=np.int64).reshape(-1, 2),
            quaternions=np.array(quaternions, dtype=np.int64),
        )
        self._work = rk4_work(self.nq, self.nv)

    def __call__(self, q: np.ndarray, v: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write q̇ into ``out`` (shape (nq,)) and return it (:func:`configuration_rate`)."""
        configuration_rate(self.params, self._work, q, v, out)
        return out

    def kernel_tables(self) -> RateParams:
        """The joint tables of :mod:`hrsm.sim.stage_kernel` (:attr:`params`)."""
        return self.params

    def quaternion_norm_error(self, q: np.ndarray) -> float:
        """Largest |‖quaternion‖ − 1| over the quaternions of q (0 when there are none)."""
        return normalise(self.params, np.array(q, dtype=float))

    def normalised(self, q: np.ndarray) -> np.ndarray:
        """A copy of q with unit quaternions (the dynamics are evaluated there)."""
        if not (self.spherical or self.free_flyers):
            return q
        copy = np.array(q, dtype=float)
        normalise(self.params, copy)
        return copy

    def normalise(self, q: np.ndarray) -> None:
        """Renormalise every quaternion of q in place."""
        normalise(self.params, q)


def rk4_step(
    rate: ConfigurationRate,
    q: np.ndarray,
    v: np.ndarray,
    acceleration: AccelerationFunction,
    dt: float,
    *,
    normalise: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """One classical RK4 step of (q̇, v̇) = (rate(q, v), acceleration(q, v)).

    Args:
        rate: The configuration-rate map of the model.
        q: Configuration, shape (nq,).
        v: Velocity, shape (nv,).
        acceleration: Returns v̇ [rad/s², m/s²] at a stage (q, v); called four times, each
            time with unit quaternions in q.
        dt: Step [s].
        normalise: Renormalise the quaternions of q_next (False: the caller checks their
            drift first, then renormalises).

    Returns:
        (q_next, v_next), with quaternions renormalised when ``normalise``.
    """
    q = np.array(q, dtype=float)
    v = np.array(v, dtype=float)
    params, work = rate.params, rk4_work(rate.nq, rate.nv)
    configuration_rate(params, work, q, v, work.dq[0])
    work.dv[0] = acceleration(q, v)
    for stage, h in ((1, 0.5 * dt), (2, 0.5 * dt), (3, dt)):
        rk4_stage(params, work, q, v, stage, h)
        work.dv[stage] = acceleration(work.q_unit.copy(), work.v_stage.copy())
    rk4_combine(params, work, q, v, dt)
    if normalise:
        rate.normalise(q)
    return q, v


def heun_step(
    rate: ConfigurationRate,
    q: np.ndarray,
    v: np.ndarray,
    acceleration: AccelerationFunction,
    dt: float,
    *,
    normalise: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """One step of Heun's method (explicit trapezoid, RK2) of (q̇, v̇) = (rate, acceleration).

    Arguments and result as :func:`rk4_step`; ``acceleration`` is called twice (its result
    is copied before the next call).
    """
    dq1 = rate(q, v, np.empty(rate.nq))
    dv1 = np.array(acceleration(q, v))
    q2 = q + dt * dq1
    v2 = v + dt * dv1
    dq2 = rate(q2, v2, np.empty(rate.nq))
    dv2 = acceleration(rate.normalised(q2), v2)
    q_next = q + (0.5 * dt) * (dq1 + dq2)
    v_next = v + (0.5 * dt) * (dv1 + dv2)
    if normalise:
        rate.normalise(q_next)
    return q_next, v_next


def semi_implicit_euler_step(
    rate: ConfigurationRate,
    q: np.ndarray,
    v: np.ndarray,
    acceleration: AccelerationFunction,
    dt: float,
    *,
    normalise: bool = True,
) -> tuple[np.ndarray, np.ndarray]:
    """One semi-implicit (symplectic) Euler step: v⁺ = v + h a(q, v), q⁺ = q + h rate(q, v⁺).

    Arguments and result as :func:`rk4_step`; ``acceleration`` is called once.
    """
    v_next = v + dt * acceleration(q, v)
    q_next = q + dt * rate(q, v_next, np.empty(rate.nq))
    if normalise:
        rate.normalise(q_next)
    return q_next, v_next


StepFunction = Callable[..., tuple[np.ndarray, np.ndarray]]

#: The integrators by name (``SimulationConfig.integrator``).
INTEGRATORS: dict[str, StepFunction] = {
    "rk4": rk4_step,
    "heun": heun_step,
    "semi_implicit_euler": semi_implicit_euler_step,
}

#: Quadrature weights b_i of each integrator's acceleration evaluations, in call order.
STAGE_WEIGHTS: dict[str, tuple[float, ...]] = {
    "rk4": (1.0 / 6.0, 1.0 / 3.0, 1.0 / 3.0, 1.0 / 6.0),
    "heun": (0.5, 0.5),
    "semi_implicit_euler": (1.0,),
}


def integrator_step(name: str) -> StepFunction:
    """The step function of the integrator ``name`` (a key of :data:`INTEGRATORS`).

    Raises:
        InvalidParameterError: ``name`` is not an integrator.
    """
    if name not in INTEGRATORS:
        raise InvalidParameterError("integrator", name, f"one of {sorted(INTEGRATORS)}")
    return INTEGRATORS[name]
