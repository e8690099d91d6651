"""The base attitude PD of eq. (63) with the rotation-vector error, in one compiled call.

:func:`attitude_pd_kernel` does what :meth:`hrsm.control.attitude.AttitudePD.
torque_and_error` does for ``error="rotation_vector"`` on scalars: the measured quaternion
renormalised (as :func:`hrsm.geometry.unit_quaternion`), R_B as Eigen's
``Quaternion::toRotationMatrix``, E = R_Bᵀ R_d, e_A = log(E) (the rotation vector θ a with
θ = acos((tr E − 1)/2), e_A = θ / (2 sin θ) vee(E − Eᵀ)) and U = K_p e_A + K_d (0 − ω_B).
It declines (returns False, nothing to trust in its outputs) for a non-finite or non-unit
quaternion, a non-finite rate and an error angle above 2.5 rad, where the array form
(Pinocchio's ``log3``, its branch near π, and its exceptions) runs instead: θ / sin θ loses
digits towards π (4e-13 relative at π − 0.02). The
array form stays the reference (a test holds them equal to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = ["attitude_pd_kernel"]


@njit(cache=True)
def attitude_pd_kernel(
    quaternion: np.ndarray,
    target_matrix: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    rate: np.ndarray,
    error: np.ndarray,
    torque: np.ndarray,
) -> bool:
    """U_b [N m] (base frame) and e_A [rad] of eq. (63) at ω_d = 0; False: use the array form.

    Args:
        quaternion: Measured base attitude [x, y, z, w], (4,).
        target_matrix: R_d of the target attitude, (3, 3).
        kp: K_p per base axis [N m/rad], (3,).
        kd: K_d per base axis [N m s/rad], (3,).
        rate: ω_B in the base frame [rad/s], (3,).
        error: Output, e_A = log(R_Bᵀ R_d) [rad], (3,).
        torque: Output, U_b [N m], (3,).
    """
    x, y, z, w = quaternion[0], quaternion[1], quaternion[2], quaternion[3]
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(w)):
        return False
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > 1e-6:
        return False
    for a in range(3):
        if not math.isfinite(rate[a]):
            return False
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - (tyy + tzz)
    R[0, 1] = txy - twz
    R[0, 2] = txz + twy
    R[1, 0] = txy + twz
    R[1, 1] = 1.0 - (txx + tzz)
    R[1, 2] = tyz - twx
    R[2, 0] = txz - twy
    R[2, 1] = tyz + twx
    R[2, 2] = 1.0 - (txx + tyy)
    E = np.empty((3, 3))  # R_Bᵀ R_d
    for i in range(3):
        for j in range(3):
            E[i, j] = R[0, i] * target_matrix[0, j] + R[1, i] * target_matrix[1, j]
            E[i, j] += R[2, i] * target_matrix[2, j]
    trace = E[0, 0] + E[1, 1] + E[2, 2]
    if trace >= 3.0:
        theta = 0.0
    elif trace <= -1.0:
        return False
    else:
        theta = math.acos((trace - 1.0) / 2.0)
    if theta > 2.5:  # towards π: Pinocchio's log3 (module docstring)
        return False
    # θ / (2 sin θ), below 1e-4 rad to its θ² term (the next, 7θ⁴/360, is below 1e-17)
    half = 0.5 * (1.0 + theta * theta / 6.0) if theta < 1e-4 else 0.5 * theta / math.sin(theta)
    error[0] = half * (E[2, 1] - E[1, 2])
    error[1] = half * (E[0, 2] - E[2, 0])
    error[2] = half * (E[1, 0] - E[0, 1])
    for a in range(3):
        torque[a] = kp[a] * error[a] + kd[a] * (0.0 - rate[a])
    return True
