"""The integrator's arithmetic, compiled with numba: configuration rate, RK4 stages, RK4's update.

The law in the (Params, Work) shape: :class:`RateParams` (the joint tables of a model, from
:meth:`hrsm.sim.integrator.ConfigurationRate.kernel_tables`) and :class:`Rk4Work` (the four
stages' rates, a stage's state and its unit-quaternion configuration), with the steps
:func:`configuration_rate`, :func:`rk4_stage`, :func:`rk4_combine` and :func:`normalise`, so
that one RK4 step allocates nothing and crosses from Python into compiled code once per stage.
The readable numpy forms, with the same signatures, are ``tests/reference/integrator.py``
(``tests/test_kernels_integrator.py`` holds them equal to 1e-12 on seeded states).

Joint tables: ``revolute`` is (n_revolute, 2) of (idx_q, idx_v); ``spherical`` and
``free_flyers`` are (n, 2) of (idx_q, idx_v) of each joint. A spherical joint's quaternion is
q[iq : iq + 4], a free-flyer's q[iq + 3 : iq + 7], both in Pinocchio's order [x, y, z, w];
``quaternions`` lists the first index of every quaternion.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hrsm.jit import njit
from hrsm.primitives import rotation_of_quaternion

__all__ = [
    "RateParams",
    "Rk4Work",
    "configuration_rate",
    "normalise",
    "rk4_combine",
    "rk4_stage",
    "rk4_work",
]


class RateParams(NamedTuple):
    """The joint tables of q̇ = rate(q, v). Frozen.

    Attributes:
        revolute: (idx_q, idx_v) of every revolute joint, (n, 2) int.
        spherical: (idx_q, idx_v) of every spherical joint, (n, 2) int.
        free_flyers: (idx_q, idx_v) of every free-flyer joint, (n, 2) int.
        quaternions: First index of every quaternion in q, (m,) int.
    """

    revolute: np.ndarray
    spherical: np.ndarray
    free_flyers: np.ndarray
    quaternions: np.ndarray


class Rk4Work(NamedTuple):
    """The buffers of one RK4 step.

    Attributes:
        dq: The four stages' q̇, (4, nq).
        dv: The four stages' v̇, (4, nv) (written by the caller: the dynamics).
        q_stage: A stage's configuration q + h q̇, (nq,).
        v_stage: A stage's velocity v + h v̇, (nv,).
        q_unit: ``q_stage`` with unit quaternions (where the dynamics are evaluated), (nq,).
        rotation: Scratch, a free-flyer's R, (3, 3).
    """

    dq: np.ndarray
    dv: np.ndarray
    q_stage: np.ndarray
    v_stage: np.ndarray
    q_unit: np.ndarray
    rotation: np.ndarray


def rk4_work(nq: int, nv: int) -> Rk4Work:
    """Zeroed :class:`Rk4Work` of a model with ``nq`` coordinates and ``nv`` velocities."""
    return Rk4Work(
        dq=np.zeros((4, nq)),
        dv=np.zeros((4, nv)),
        q_stage=np.zeros(nq),
        v_stage=np.zeros(nv),
        q_unit=np.zeros(nq),
        rotation=np.zeros((3, 3)),
    )


@njit(cache=True)
def _quaternion_rate(q: np.ndarray, iq: int, v: np.ndarray, iv: int, out: np.ndarray) -> None:
    """d/dt of the quaternion q[iq : iq + 4] for the body rate v[iv : iv + 3] [rad/s]."""
    x, y, z, w = q[iq], q[iq + 1], q[iq + 2], q[iq + 3]
    p, r_q, r = v[iv], v[iv + 1], v[iv + 2]
    out[iq] = 0.5 * (w * p + y * r - z * r_q)
    out[iq + 1] = 0.5 * (w * r_q + z * p - x * r)
    out[iq + 2] = 0.5 * (w * r + x * r_q - y * p)
    out[iq + 3] = -0.5 * (x * p + y * r_q + z * r)


@njit(cache=True)
def configuration_rate(params, work, q: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """q̇ of (q, v) into ``out`` (nq,): revolute q̇ = v, quaternions q̇ = ½ q ⊗ (ω, 0).

    A free-flyer's translation rate is R(quaternion) v_linear (body-frame velocity to the
    world), R by :func:`hrsm.primitives.rotation_of_quaternion` (not normalised first).

    Args:
        params: :class:`RateParams` (or its struct).
        work: :class:`Rk4Work` (or its struct): its ``rotation`` is the scratch.
        q: Configuration, (nq,).
        v: Velocity, (nv,).
        out: Output, (nq,).
    """
    revolute, spherical, free_flyers = params.revolute, params.spherical, params.free_flyers
    for k in range(revolute.shape[0]):
        out[revolute[k, 0]] = v[revolute[k, 1]]
    for k in range(spherical.shape[0]):
        _quaternion_rate(q, spherical[k, 0], v, spherical[k, 1], out)
    R = work.rotation
    for k in range(free_flyers.shape[0]):
        iq, iv = free_flyers[k, 0], free_flyers[k, 1]
        rotation_of_quaternion((q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]), R)
        vx, vy, vz = v[iv], v[iv + 1], v[iv + 2]
        for r in range(3):
            out[iq + r] = R[r, 0] * vx + R[r, 1] * vy + R[r, 2] * vz
        _quaternion_rate(q, iq + 3, v, iv + 3, out)


@njit(cache=True)
def normalise(params, q: np.ndarray) -> float:
    """Renormalise every quaternion of q in place; return the largest |‖quaternion‖ − 1|.

    Args:
        params: :class:`RateParams` (or its struct).
        q: Configuration, (nq,), modified.
    """
    quaternions = params.quaternions
    error = 0.0
    for k in range(quaternions.shape[0]):
        i = quaternions[k]
        norm = math.sqrt(
            q[i] * q[i] + q[i + 1] * q[i + 1] + q[i + 2] * q[i + 2] + q[i + 3] * q[i + 3]
        )
        error = max(error, abs(norm - 1.0))
        for m in range(4):
            q[i + m] /= norm
    return error


@njit(cache=True)
def rk4_stage(params, work, q: np.ndarray, v: np.ndarray, stage: int, h: float) -> None:
    """RK4's stage ``stage`` (1-3): (q + h q̇, v + h v̇) of the previous stage, its rate, q unit.

    Writes ``work.q_stage``, ``work.v_stage``, ``work.dq[stage]`` (the rate there) and
    ``work.q_unit`` (``q_stage`` with unit quaternions, where the dynamics are evaluated).

    Args:
        params: :class:`RateParams` (or its struct).
        work: :class:`Rk4Work` (or its struct); reads ``dq[stage - 1]``, ``dv[stage - 1]``.
        q: Configuration at the step's start, (nq,).
        v: Velocity at the step's start, (nv,).
        stage: 1, 2 or 3 (RK4's stages 2-4).
        h: The stage's step [s] (½ dt, ½ dt, dt).
    """
    dq, dv = work.dq[stage - 1], work.dv[stage - 1]
    q_stage, v_stage, q_unit = work.q_stage, work.v_stage, work.q_unit
    for i in range(q.shape[0]):
        q_stage[i] = q[i] + h * dq[i]
        q_unit[i] = q_stage[i]
    for i in range(v.shape[0]):
        v_stage[i] = v[i] + h * dv[i]
    configuration_rate(params, work, q_stage, v_stage, work.dq[stage])
    normalise(params, q_unit)


@njit(cache=True)
def rk4_combine(params, work, q: np.ndarray, v: np.ndarray, dt: float) -> None:
    """RK4's update q += dt/6 (k1 + 2 k2 + 2 k3 + k4) (and v); :func:`normalise` follows.

    Args:
        params: :class:`RateParams` (or its struct).
        work: :class:`Rk4Work` (or its struct): the four stages' ``dq`` and ``dv``.
        q: Configuration, (nq,), modified.
        v: Velocity, (nv,), modified.
        dt: Step [s].
    """
    dq, dv = work.dq, work.dv
    sixth = dt / 6.0
    for i in range(q.shape[0]):
        q[i] += sixth * (dq[0, i] + 2.0 * dq[1, i] + 2.0 * dq[2, i] + dq[3, i])
    for i in range(v.shape[0]):
        v[i] += sixth * (dv[0, i] + 2.0 * dv[1, i] + 2.0 * dv[2, i] + dv[3, i])
