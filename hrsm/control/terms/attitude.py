"""U_b of eq. (64): the base attitude PD (eqs. 62-63), on the attitude-free base only."""

from __future__ import annotations

from typing import Any

import numpy as np

from hrsm.control.attitude import AttitudePD
from hrsm.control.attitude_kernel import attitude_pd_kernel
from hrsm.control.paper_config import AttitudeConfig
from hrsm.control.state import ControlState
from hrsm.errors import InvalidStateError
from hrsm.interface import Measurement

__all__ = ["BaseAttitudeTerm"]


class BaseAttitudeTerm:
    """U_b [N m] in the base frame, shape (3,); zero for a fixed base. Signal: ``attitude_error``.

    Not a joint :class:`~hrsm.control.terms.base.Term`: its torque acts on the base.

    Args:
        config: Gains, target attitude [x, y, z, w], error kind.
        attitude_base: Whether the robot's base is the attitude-free one.
    """

    def __init__(self, config: AttitudeConfig, attitude_base: bool) -> None:
        self.config = config
        self._pd = AttitudePD(config.gains, config.target, config.error)
        self._active = bool(attitude_base)
        pd = self._pd
        self._kp = np.ascontiguousarray(np.broadcast_to(np.asarray(pd.kp, dtype=float), (3,)))
        self._kd = np.ascontiguousarray(np.broadcast_to(np.asarray(pd.kd, dtype=float), (3,)))
        self._target_matrix = np.ascontiguousarray(pd._target_matrix, dtype=float)
        #: U_b by :func:`~hrsm.control.attitude_kernel.attitude_pd_kernel` (False, or the
        #: quaternion error: :meth:`~hrsm.control.attitude.AttitudePD.torque_and_error`, its
        #: test reference; it also runs where the kernel declines).
        self.compiled = pd.error == "rotation_vector"
        self._signals: dict[str, Any] = {"attitude_error": np.zeros(3)}

    def reset(self) -> None:
        """Back to a zero attitude error."""
        self._signals = {"attitude_error": np.zeros(3)}

    def signals(self) -> dict[str, Any]:
        """``attitude_error``: e_A of the last tick [rad], shape (3,)."""
        return self._signals

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """U_b = K_p e_A + K_d (ω_d − ω_B), eq. (63), from the measured attitude."""
        if not self._active:
            return np.zeros(3)
        quaternion = measurement.base_quaternion
        rate = measurement.base_rate
        if quaternion is None or rate is None:
            raise InvalidStateError(
                "measurement.base_quaternion", None, "a base attitude for the attitude PD"
            )
        if self.compiled and quaternion.shape == (4,) and rate.shape == (3,):
            error, base_torque = np.empty(3), np.empty(3)
            if attitude_pd_kernel(
                quaternion, self._target_matrix, self._kp, self._kd, rate, error, base_torque
            ):
                self._signals["attitude_error"] = error
                return base_torque
        base_torque, error = self._pd.torque_and_error(quaternion, rate)
        self._signals["attitude_error"] = error
        return base_torque
