"""The base attitude PD of eq. (63) in numpy with Pinocchio: the compiled step's reference.

:class:`AttitudePD` is the readable law; :func:`attitude_step` has the signature of
:func:`hrsm.control.attitude.attitude_step` and computes the same with it (e_A by
:func:`hrsm.control.attitude.attitude_error`, Pinocchio's ``log3``).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from hrsm.control.attitude import (
    BAD_QUATERNION,
    BAD_RATE,
    AttitudeParams,
    AttitudeWork,
    attitude_error,
    attitude_params,
)
from hrsm.control.gains import AttitudeGains
from hrsm.errors import InvalidStateError

__all__ = ["AttitudePD", "attitude_error", "attitude_step"]


class AttitudePD:
    """U = K_p e_A + K_d (ω_d − ω_B), eq. (63), in the base frame [N m].

    Args:
        gains: K_p, K_d per base axis.
        target: Desired attitude [x, y, z, w] (default identity).
        error: ``"rotation_vector"`` or ``"quaternion"``.
    """

    def __init__(
        self,
        gains: AttitudeGains | None = None,
        target: npt.ArrayLike = (0.0, 0.0, 0.0, 1.0),
        error: str = "rotation_vector",
    ) -> None:
        params = attitude_params(gains, target, error)
        self.gains = AttitudeGains() if gains is None else gains
        self.target = params.target
        self.error = error
        self.kp = np.asarray(self.gains.kp)
        self.kd = np.asarray(self.gains.kd)
        self._target_matrix = params.target_matrix

    def compute(
        self,
        quaternion: npt.ArrayLike,
        rate: npt.ArrayLike,
        target_rate: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """U [N m] in the base frame, shape (3,)."""
        return self.torque_and_error(quaternion, rate, target_rate)[0]

    def torque_and_error(
        self,
        quaternion: npt.ArrayLike,
        rate: npt.ArrayLike,
        target_rate: npt.ArrayLike | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """U [N m] of :meth:`compute` and the attitude error e_A [rad] it used, shape (3,) each.

        Args:
            quaternion: Base attitude [x, y, z, w].
            rate: ω_B in the base frame [rad/s], shape (3,).
            target_rate: ω_d in the base frame [rad/s], shape (3,) (zero by default).
        """
        omega = np.asarray(rate, dtype=float)
        if omega.shape != (3,) or not all(map(math.isfinite, omega.tolist())):
            raise InvalidStateError("rate", omega.tolist(), "three finite numbers [rad/s]")
        omega_d = np.zeros(3) if target_rate is None else np.asarray(target_rate, dtype=float)
        e = attitude_error(quaternion, self.target, self.error)
        return self.kp * e + self.kd * (omega_d - omega), e


def attitude_step(
    params: AttitudeParams, work: AttitudeWork, quaternion: np.ndarray, rate: np.ndarray
) -> int:
    """:func:`hrsm.control.attitude.attitude_step` by :class:`AttitudePD`'s arithmetic."""
    q = np.asarray(quaternion, dtype=float)
    if not np.all(np.isfinite(q)) or abs(math.sqrt(float(q @ q)) - 1.0) > 1e-6:
        return BAD_QUATERNION
    if not np.all(np.isfinite(rate)):
        return BAD_RATE
    kind = "quaternion" if params.quaternion_error else "rotation_vector"
    error = attitude_error(q, params.target, kind)
    work.error[:] = error
    work.torque[:] = params.kp * error + params.kd * (0.0 - np.asarray(rate))
    return 0
