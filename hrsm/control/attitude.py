"""Base attitude PD for the attitude-free satellite, eqs. (62)-(63).

The base obeys Euler's equation dH/dt = U − ω × H (62) with H = I_B ω (in the base frame,
plus the arm's reaction). The control torque, in the **base frame** (the frame of Pinocchio's
spherical-joint velocity ω_B and of :attr:`hrsm.sim.Command.base_torque`), is

    U = K_p e_A + K_d ė_A,   ė_A = ω_d − ω_B                                    (63)

Attitude error e_A (R maps base to world):

* ``"rotation_vector"`` (default): e_A = log(R_Bᵀ R_d), the rotation vector, in the base
  frame, that carries the current attitude onto the target (the shortest way, |e_A| ≤ π).
* ``"quaternion"``: e_A = 2 sign(w_e) vec(q_e), q_e = q_B⁻¹ ⊗ q_d, the classic quaternion-
  feedback error; equal to the rotation vector to second order and bounded by 2.

For small errors d/dt e_A = ω_d − ω_B, so ė_A is the rate error.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.control.gains import AttitudeGains
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import unit_quaternion

__all__ = ["AttitudePD", "attitude_error"]


def _matrix(quaternion: np.ndarray) -> np.ndarray:
    x, y, z, w = quaternion
    return pin.Quaternion(w, x, y, z).matrix()


def _rotation_vector_error(current: np.ndarray, target_matrix: np.ndarray) -> np.ndarray:
    """log(R_Bᵀ R_d) for a unit quaternion [x, y, z, w] and R_d."""
    return np.asarray(pin.log3(_matrix(current).T @ target_matrix))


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
        return _rotation_vector_error(current, _matrix(desired))
    if kind == "quaternion":
        q_c = pin.Quaternion(current[3], *current[:3])
        q_d = pin.Quaternion(desired[3], *desired[:3])
        error = q_c.conjugate() * q_d
        sign = 1.0 if error.w >= 0.0 else -1.0
        return 2.0 * sign * np.array([error.x, error.y, error.z])
    raise InvalidParameterError("kind", kind, "'rotation_vector' or 'quaternion'")


class AttitudePD:
    """U = K_p e_A + K_d (ω_d − ω_B), eq. (63), in the base frame [N m].

    Args:
        gains: K_p, K_d per base axis.
        target: Desired attitude [x, y, z, w] (default identity).
        error: ``"rotation_vector"`` or ``"quaternion"`` (module docstring).
    """

    def __init__(
        self,
        gains: AttitudeGains | None = None,
        target: npt.ArrayLike = (0.0, 0.0, 0.0, 1.0),
        error: str = "rotation_vector",
    ) -> None:
        self.gains = AttitudeGains() if gains is None else gains
        if not isinstance(self.gains, AttitudeGains):
            raise InvalidParameterError("gains", self.gains, "an AttitudeGains")
        try:
            self.target = unit_quaternion("target", target)
        except InvalidStateError as failure:
            raise InvalidParameterError("target", target, failure.allowed) from None
        if error not in ("rotation_vector", "quaternion"):
            raise InvalidParameterError("error", error, "'rotation_vector' or 'quaternion'")
        self.error = error
        self.kp = np.asarray(self.gains.kp)
        self.kd = np.asarray(self.gains.kd)
        self._target_matrix = _matrix(unit_quaternion("target", self.target))  # as attitude_error

    def compute(
        self,
        quaternion: npt.ArrayLike,
        rate: npt.ArrayLike,
        target_rate: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """U [N m] in the base frame, shape (3,).

        Args:
            quaternion: Base attitude [x, y, z, w].
            rate: ω_B in the base frame [rad/s], shape (3,).
            target_rate: ω_d in the base frame [rad/s], shape (3,) (zero by default).
        """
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
        if self.error == "rotation_vector":
            e = _rotation_vector_error(
                unit_quaternion("quaternion", quaternion), self._target_matrix
            )
        else:
            e = attitude_error(quaternion, self.target, self.error)
        return self.kp * e + self.kd * (omega_d - omega), e
