"""The integrator's arithmetic in numpy: the readable forms of :mod:`hrsm.sim.stage_kernel`.

Each function has its kernel's signature and reads the same :class:`RateParams` and
:class:`Rk4Work` attributes; :func:`rk4_step` is the classical RK4 step written with them.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin


def _quaternion_rate(quaternion_xyzw: np.ndarray, omega_body: np.ndarray, out: np.ndarray) -> None:
    """d/dt of a unit quaternion [x, y, z, w] for a body-frame angular velocity ω [rad/s]."""
    x, y, z, w = quaternion_xyzw
    p, q, r = omega_body
    out[0] = 0.5 * (w * p + y * r - z * q)
    out[1] = 0.5 * (w * q + z * p - x * r)
    out[2] = 0.5 * (w * r + x * q - y * p)
    out[3] = -0.5 * (x * p + y * q + z * r)


def configuration_rate(params, work, q: np.ndarray, v: np.ndarray, out: np.ndarray) -> None:
    """q̇ of (q, v) into ``out``: the free-flyer's R by Pinocchio's quaternion."""
    out[params.revolute[:, 0]] = v[params.revolute[:, 1]]
    for iq, iv in params.spherical:
        _quaternion_rate(q[iq : iq + 4], v[iv : iv + 3], out[iq : iq + 4])
    for iq, iv in params.free_flyers:
        rotation = pin.Quaternion(q[iq + 6], q[iq + 3], q[iq + 4], q[iq + 5]).matrix()
        out[iq : iq + 3] = rotation @ v[iv : iv + 3]
        _quaternion_rate(q[iq + 3 : iq + 7], v[iv + 3 : iv + 6], out[iq + 3 : iq + 7])


def normalise(params, q: np.ndarray) -> float:
    """Renormalise every quaternion of q in place; the largest |‖quaternion‖ − 1| before."""
    error = 0.0
    for i in params.quaternions:
        norm = float(np.linalg.norm(q[i : i + 4]))
        error = max(error, abs(norm - 1.0))
        q[i : i + 4] /= norm
    return error


def rk4_stage(params, work, q: np.ndarray, v: np.ndarray, stage: int, h: float) -> None:
    """RK4's stage ``stage``: the stage state, its rate and its unit-quaternion q."""
    work.q_stage[:] = q + h * work.dq[stage - 1]
    work.v_stage[:] = v + h * work.dv[stage - 1]
    configuration_rate(params, work, work.q_stage, work.v_stage, work.dq[stage])
    work.q_unit[:] = work.q_stage
    normalise(params, work.q_unit)


def rk4_combine(params, work, q: np.ndarray, v: np.ndarray, dt: float) -> None:
    """RK4's update of q and v from the four stages' rates (no renormalising)."""
    q += (dt / 6.0) * (work.dq[0] + 2.0 * work.dq[1] + 2.0 * work.dq[2] + work.dq[3])
    v += (dt / 6.0) * (work.dv[0] + 2.0 * work.dv[1] + 2.0 * work.dv[2] + work.dv[3])


def rk4_step(params, work, q: np.ndarray, v: np.ndarray, acceleration, dt: float) -> float:
    """One RK4 step of (q, v) in place with these forms; the drift before renormalising."""
    configuration_rate(params, work, q, v, work.dq[0])
    work.dv[0] = acceleration(q, v)
    for stage, h in ((1, 0.5 * dt), (2, 0.5 * dt), (3, dt)):
        rk4_stage(params, work, q, v, stage, h)
        work.dv[stage] = acceleration(work.q_unit, work.v_stage)
    rk4_combine(params, work, q, v, dt)
    return normalise(params, q)
