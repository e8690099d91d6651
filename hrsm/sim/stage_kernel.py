"""The integrator's per-stage arithmetic, compiled with numba: configuration rate, stages, RK4.

The same operations, in the same order, as the numpy references of :mod:`hrsm.sim.integrator`
(:class:`ConfigurationRate` and :func:`rk4_step`), on scalars in explicit loops and into
preallocated arrays, so that one RK4 step allocates nothing and crosses from Python into
compiled code once per stage. ``tests/test_sim_stage_kernel.py`` holds each kernel equal to
its reference to 1e-12 on seeded states.

Joint tables (from :class:`ConfigurationRate`): ``revolute`` is (n_revolute, 2) of (idx_q,
idx_v); ``spherical`` and ``free_flyers`` are (n, 2) of (idx_q, idx_v) of each joint. A
spherical joint's quaternion is q[iq : iq + 4], a free-flyer's q[iq + 3 : iq + 7], both in
Pinocchio's order [x, y, z, w]; ``quaternions`` lists the first index of every quaternion.
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = [
    "configuration_rate_kernel",
    "normalise_kernel",
    "rk4_combine_kernel",
    "stage_kernel",
]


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
def configuration_rate_kernel(
    q: np.ndarray,
    v: np.ndarray,
    revolute: np.ndarray,
    spherical: np.ndarray,
    free_flyers: np.ndarray,
    out: np.ndarray,
) -> None:
    """q̇ of (q, v) into ``out`` (nq,): :meth:`hrsm.sim.integrator.ConfigurationRate.__call__`.

    A free-flyer's translation rate is R(quaternion) v_linear (body-frame velocity to the
    world), with R as Eigen's ``Quaternion::toRotationMatrix`` (not normalised first).

    Args:
        q: Configuration, (nq,).
        v: Velocity, (nv,).
        revolute: (idx_q, idx_v) of every revolute joint, (n, 2) int.
        spherical: (idx_q, idx_v) of every spherical joint, (n, 2) int.
        free_flyers: (idx_q, idx_v) of every free-flyer joint, (n, 2) int.
        out: Output, (nq,).
    """
    for k in range(revolute.shape[0]):
        out[revolute[k, 0]] = v[revolute[k, 1]]
    for k in range(spherical.shape[0]):
        _quaternion_rate(q, spherical[k, 0], v, spherical[k, 1], out)
    for k in range(free_flyers.shape[0]):
        iq, iv = free_flyers[k, 0], free_flyers[k, 1]
        x, y, z, w = q[iq + 3], q[iq + 4], q[iq + 5], q[iq + 6]
        # Eigen's toRotationMatrix, term by term
        tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
        twx, twy, twz = tx * w, ty * w, tz * w
        txx, txy, txz = tx * x, ty * x, tz * x
        tyy, tyz, tzz = ty * y, tz * y, tz * z
        vx, vy, vz = v[iv], v[iv + 1], v[iv + 2]
        out[iq] = (1.0 - (tyy + tzz)) * vx + (txy - twz) * vy + (txz + twy) * vz
        out[iq + 1] = (txy + twz) * vx + (1.0 - (txx + tzz)) * vy + (tyz - twx) * vz
        out[iq + 2] = (txz - twy) * vx + (tyz + twx) * vy + (1.0 - (txx + tyy)) * vz
        _quaternion_rate(q, iq + 3, v, iv + 3, out)


@njit(cache=True)
def normalise_kernel(q: np.ndarray, quaternions: np.ndarray) -> float:
    """Renormalise every quaternion of q in place; return the largest |‖quaternion‖ − 1|.

    :meth:`ConfigurationRate.quaternion_norm_error` then :meth:`ConfigurationRate.normalise`.

    Args:
        q: Configuration, (nq,), modified.
        quaternions: First index of every quaternion in q, (n,) int.
    """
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
def stage_kernel(
    q: np.ndarray,
    v: np.ndarray,
    dq: np.ndarray,
    dv: np.ndarray,
    h: float,
    revolute: np.ndarray,
    spherical: np.ndarray,
    free_flyers: np.ndarray,
    quaternions: np.ndarray,
    q_stage: np.ndarray,
    v_stage: np.ndarray,
    dq_stage: np.ndarray,
    q_unit: np.ndarray,
) -> None:
    """One explicit stage: (q + h q̇, v + h v̇), its rate, and its configuration made unit.

    As :func:`hrsm.sim.integrator.rk4_step` computes ``q2 = q + 0.5 dt dq1``, ``v2``,
    ``dq2 = rate(q2, v2)`` and ``rate.normalised(q2)`` (where the dynamics are evaluated).

    Args:
        q: Configuration at the step's start, (nq,).
        v: Velocity at the step's start, (nv,).
        dq: The previous stage's q̇, (nq,).
        dv: The previous stage's v̇, (nv,).
        h: The stage's step [s] (½ dt, ½ dt, dt for RK4's stages 2-4).
        revolute: See :func:`configuration_rate_kernel`.
        spherical: See :func:`configuration_rate_kernel`.
        free_flyers: See :func:`configuration_rate_kernel`.
        quaternions: First index of every quaternion in q, (n,) int.
        q_stage: Output, q + h dq, (nq,).
        v_stage: Output, v + h dv, (nv,).
        dq_stage: Output, rate(q_stage, v_stage), (nq,).
        q_unit: Output, q_stage with unit quaternions, (nq,).
    """
    for i in range(q.shape[0]):
        q_stage[i] = q[i] + h * dq[i]
        q_unit[i] = q_stage[i]
    for i in range(v.shape[0]):
        v_stage[i] = v[i] + h * dv[i]
    configuration_rate_kernel(q_stage, v_stage, revolute, spherical, free_flyers, dq_stage)
    for k in range(quaternions.shape[0]):
        i = quaternions[k]
        norm = math.sqrt(
            q_unit[i] * q_unit[i]
            + q_unit[i + 1] * q_unit[i + 1]
            + q_unit[i + 2] * q_unit[i + 2]
            + q_unit[i + 3] * q_unit[i + 3]
        )
        for m in range(4):
            q_unit[i + m] /= norm


@njit(cache=True)
def rk4_combine_kernel(
    q: np.ndarray,
    v: np.ndarray,
    dq: np.ndarray,
    dv: np.ndarray,
    dt: float,
    quaternions: np.ndarray,
) -> float:
    """RK4's update q += dt/6 (k1 + 2 k2 + 2 k3 + k4) (and v), then unit quaternions.

    Args:
        q: Configuration, (nq,), modified.
        v: Velocity, (nv,), modified.
        dq: The four stages' q̇, (4, nq).
        dv: The four stages' v̇, (4, nv).
        dt: Step [s].
        quaternions: First index of every quaternion in q, (n,) int.

    Returns:
        The largest |‖quaternion‖ − 1| of the update before renormalising (the drift check).
    """
    sixth = dt / 6.0
    for i in range(q.shape[0]):
        q[i] += sixth * (dq[0, i] + 2.0 * dq[1, i] + 2.0 * dq[2, i] + dq[3, i])
    for i in range(v.shape[0]):
        v[i] += sixth * (dv[0, i] + 2.0 * dv[1, i] + 2.0 * dv[2, i] + dv[3, i])
    return normalise_kernel(q, quaternions)
