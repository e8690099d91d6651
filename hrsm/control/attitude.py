"""Base attitude PD for the attitude-free satellite, eqs. (62)-(63).

The base obeys Euler's equation dH/dt = U − ω × H (62) with H = I_B ω (in the base frame,
plus the arm's reaction). The control torque, in the **base frame** (the frame of Pinocchio's
spherical-joint velocity ω_B and of :attr:`hrsm.sim.Command.base_torque`), is

    U = K_p e_A + K_d ė_A,   ė_A = ω_d − ω_B   (ω_d = 0)                         (63)

Attitude error e_A (R maps base to world, quaternions [x, y, z, w]):

* ``"rotation_vector"`` (default): e_A = log(R_Bᵀ R_d), the rotation vector, in the base
  frame, that carries the current attitude onto the target (the shortest way, |e_A| ≤ π).
* ``"quaternion"``: e_A = 2 sign(w_e) vec(q_e), q_e = q_B⁻¹ ⊗ q_d, the classic quaternion-
  feedback error; equal to the rotation vector to second order and bounded by 2.

:func:`attitude_step` is the law (compiled); :func:`attitude_error` is the error alone in
numpy with Pinocchio, for the QP's attitude task. R_B comes from the *measured* quaternion
(:attr:`hrsm.interface.Measurement.base_quaternion`), not from Pinocchio's placements.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.control.gains import AttitudeGains
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import unit_quaternion
from hrsm.jit import njit
from hrsm.primitives import rotation_of_quaternion

__all__ = [
    "BAD_QUATERNION",
    "BAD_RATE",
    "AttitudeParams",
    "AttitudeWork",
    "attitude_error",
    "attitude_params",
    "attitude_step",
]

#: cos θ below −1 + this: the rotation-vector error takes the branch at π (where Pinocchio's
#: ``log3`` switches: ε^(1/3) of float64).
_NEAR_PI = 6.055454452393343e-06
_EPS = 2.220446049250313e-16
#: attitude_step's status: the quaternion is not four finite numbers of norm 1 ± 1e-6.
BAD_QUATERNION = 1
#: attitude_step's status: the rate is not three finite numbers.
BAD_RATE = 2


def _matrix(quaternion: np.ndarray) -> np.ndarray:
    x, y, z, w = quaternion
    return pin.Quaternion(w, x, y, z).matrix()


def attitude_error(
    quaternion: npt.ArrayLike, target: npt.ArrayLike, kind: str = "rotation_vector"
) -> np.ndarray:
    """e_A in the base frame [rad], shape (3,) (module docstring).

    Args:
        quaternion: Current base attitude [x, y, z, w].
        target: Desired attitude [x, y, z, w].
        kind: ``"rotation_vector"`` or ``"quaternion"``.
    """
    current = unit_quaternion("quaternion", quaternion)
    desired = unit_quaternion("target", target)
    if kind == "rotation_vector":
        return np.asarray(pin.log3(_matrix(current).T @ _matrix(desired)))
    if kind == "quaternion":
        q_c = pin.Quaternion(current[3], *current[:3])
        q_d = pin.Quaternion(desired[3], *desired[:3])
        error = q_c.conjugate() * q_d
        sign = 1.0 if error.w >= 0.0 else -1.0
        return 2.0 * sign * np.array([error.x, error.y, error.z])
    raise InvalidParameterError("kind", kind, "'rotation_vector' or 'quaternion'")


class AttitudeParams(NamedTuple):
    """The PD of eq. (63), frozen.

    Attributes:
        kp: K_p per base axis [N m/rad], (3,).
        kd: K_d per base axis [N m s/rad], (3,).
        target: q_d [x, y, z, w] (unit), (4,).
        target_matrix: R_d, (3, 3).
        quaternion_error: e_A is the quaternion error (else the rotation vector).
    """

    kp: np.ndarray
    kd: np.ndarray
    target: np.ndarray
    target_matrix: np.ndarray
    quaternion_error: bool


class AttitudeWork(NamedTuple):
    """The step's outputs: ``error`` e_A [rad], (3,), and ``torque`` U_b [N m], (3,)."""

    error: np.ndarray
    torque: np.ndarray


def attitude_params(
    gains: AttitudeGains | None = None,
    target: npt.ArrayLike = (0.0, 0.0, 0.0, 1.0),
    error: str = "rotation_vector",
) -> AttitudeParams:
    """The :class:`AttitudeParams` of gains, a target attitude and an error kind (checked).

    Raises:
        InvalidParameterError: Naming ``gains``, ``target`` or ``error``.
    """
    gains = AttitudeGains() if gains is None else gains
    if not isinstance(gains, AttitudeGains):
        raise InvalidParameterError("gains", gains, "an AttitudeGains")
    try:
        unit = unit_quaternion("target", target)
    except InvalidStateError as failure:
        raise InvalidParameterError("target", target, failure.allowed) from None
    if error not in ("rotation_vector", "quaternion"):
        raise InvalidParameterError("error", error, "'rotation_vector' or 'quaternion'")
    return AttitudeParams(
        np.ascontiguousarray(np.broadcast_to(np.asarray(gains.kp, dtype=float), (3,))),
        np.ascontiguousarray(np.broadcast_to(np.asarray(gains.kd, dtype=float), (3,))),
        unit,
        np.ascontiguousarray(_matrix(unit_quaternion("target", unit))),
        error == "quaternion",
    )


@njit(cache=True)
def _log_near_pi(E: np.ndarray, error: np.ndarray) -> None:
    """log(E) for a rotation by about π, as Pinocchio's ``log3`` there (its largest pivot)."""
    trace = E[0, 0] + E[1, 1] + E[2, 2]
    i0 = 0
    for i in range(1, 3):
        if 2.0 * E[i, i] - trace > 2.0 * E[i0, i0] - trace:
            i0 = i
    i1, i2 = (i0 + 1) % 3, (i0 + 2) % 3
    value = 2.0 * E[i0, i0] - trace + 1.0
    s = math.sqrt(value + _EPS + _EPS * _EPS) * (1.0 if E[i2, i1] >= E[i1, i2] else -1.0)
    error[i0] = s / 2.0
    error[i1] = (E[i1, i0] + E[i0, i1]) / (2.0 * s)
    error[i2] = (E[i2, i0] + E[i0, i2]) / (2.0 * s)
    w = (E[i2, i1] - E[i1, i2]) / (2.0 * s)
    norm = math.sqrt(error[0] ** 2 + error[1] ** 2 + error[2] ** 2)
    angle = 2.0 * math.atan2(norm, w)
    for a in range(3):
        error[a] *= angle / norm


@njit(cache=True)
def attitude_step(params: AttitudeParams, work: AttitudeWork, quaternion, rate) -> int:
    """U_b and e_A of eq. (63) into ``work``; 0, or BAD_QUATERNION / BAD_RATE (nothing written).

    The quaternion is renormalised (as :func:`hrsm.geometry.unit_quaternion`), R_B as Eigen's
    ``toRotationMatrix``, E = R_Bᵀ R_d and e_A = θ / (2 sin θ) vee(E − Eᵀ) with
    θ = acos((tr E − 1)/2) (its θ² series below 1e-4 rad; at π the branch of Pinocchio's
    ``log3``), or the quaternion error.

    Args:
        params: The PD.
        work: Its outputs.
        quaternion: Measured base attitude [x, y, z, w], (4,).
        rate: ω_B in the base frame [rad/s], (3,).
    """
    x, y, z, w = quaternion[0], quaternion[1], quaternion[2], quaternion[3]
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if not abs(norm - 1.0) <= 1e-6:  # also NaN and inf components
        return BAD_QUATERNION
    for a in range(3):
        if not math.isfinite(rate[a]):
            return BAD_RATE
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    error = work.error
    if params.quaternion_error:  # q_e = q_B⁻¹ ⊗ q_d
        dx, dy, dz, dw = params.target[0], params.target[1], params.target[2], params.target[3]
        ew = w * dw + x * dx + y * dy + z * dz
        sign = 2.0 if ew >= 0.0 else -2.0
        error[0] = sign * (w * dx - dw * x - (y * dz - z * dy))
        error[1] = sign * (w * dy - dw * y - (z * dx - x * dz))
        error[2] = sign * (w * dz - dw * z - (x * dy - y * dx))
    else:
        R = np.empty((3, 3))
        rotation_of_quaternion((x, y, z, w), R)
        Rd = params.target_matrix
        E = np.empty((3, 3))  # R_Bᵀ R_d
        for i in range(3):
            for j in range(3):
                E[i, j] = R[0, i] * Rd[0, j] + R[1, i] * Rd[1, j]
                E[i, j] += R[2, i] * Rd[2, j]
        trace = E[0, 0] + E[1, 1] + E[2, 2]
        if (trace - 1.0) / 2.0 < -1.0 + _NEAR_PI:
            _log_near_pi(E, error)
        else:
            theta = 0.0 if trace >= 3.0 else math.acos((trace - 1.0) / 2.0)
            # θ / (2 sin θ), below 1e-4 rad to its θ² term (the next, 7θ⁴/360, is below 1e-17)
            half = (
                0.5 * (1.0 + theta * theta / 6.0) if theta < 1e-4 else 0.5 * theta / math.sin(theta)
            )
            error[0] = half * (E[2, 1] - E[1, 2])
            error[1] = half * (E[0, 2] - E[2, 0])
            error[2] = half * (E[1, 0] - E[0, 1])
    for a in range(3):
        work.torque[a] = params.kp[a] * error[a] + params.kd[a] * (0.0 - rate[a])
    return 0
