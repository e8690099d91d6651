"""U_b of eq. (64): the base attitude PD (eqs. 62-63), on the attitude-free base only."""

from __future__ import annotations

from typing import Any

import numpy as np

from hrsm.control.attitude import (
    BAD_QUATERNION,
    BAD_RATE,
    AttitudeWork,
    attitude_params,
    attitude_step,
)
from hrsm.control.paper_config import AttitudeConfig
from hrsm.control.state import ControlState
from hrsm.errors import InvalidStateError
from hrsm.geometry import unit_quaternion
from hrsm.interface import Measurement
from hrsm.jit import as_struct

__all__ = ["BaseAttitudeTerm"]


class BaseAttitudeTerm:
    """U_b [N m] in the base frame, shape (3,); zero for a fixed base. Signal: ``attitude_error``.

    Not a joint :class:`~hrsm.control.terms.base.Term`: its torque acts on the base. One call
    of :func:`~hrsm.control.attitude.attitude_step` per tick.

    Args:
        config: Gains, target attitude [x, y, z, w], error kind.
        attitude_base: Whether the robot's base is the attitude-free one.
    """

    def __init__(self, config: AttitudeConfig, attitude_base: bool) -> None:
        self.config = config
        self.params = attitude_params(config.gains, config.target, config.error)
        self.work = AttitudeWork(np.zeros(3), np.zeros(3))
        self._params, self._work = as_struct(self.params), as_struct(self.work)
        self._active = bool(attitude_base)
        self._signals: dict[str, Any] = {"attitude_error": np.zeros(3)}

    def reset(self) -> None:
        """Back to a zero attitude error."""
        self._signals = {"attitude_error": np.zeros(3)}

    def signals(self) -> dict[str, Any]:
        """``attitude_error``: e_A of the last tick [rad], shape (3,)."""
        return self._signals

    def torque(self, state: ControlState, measurement: Measurement) -> np.ndarray:
        """U_b = K_p e_A + K_d (ω_d − ω_B), eq. (63), from the measured attitude.

        Raises:
            InvalidStateError: No measured attitude, a quaternion that is not a unit one, or
                a rate that is not three finite numbers.
        """
        if not self._active:
            return np.zeros(3)
        quaternion = measurement.base_quaternion
        rate = measurement.base_rate
        if quaternion is None or rate is None:
            raise InvalidStateError(
                "measurement.base_quaternion", None, "a base attitude for the attitude PD"
            )
        if quaternion.shape != (4,):
            status = BAD_QUATERNION
        elif rate.shape != (3,):
            status = BAD_RATE
        else:
            status = attitude_step(self._params, self._work, quaternion, rate)
        if status == BAD_QUATERNION:
            unit_quaternion("quaternion", quaternion)  # raises, naming the quaternion
        if status:
            raise InvalidStateError(
                "rate", np.asarray(rate).tolist(), "three finite numbers [rad/s]"
            )
        self._signals["attitude_error"] = self.work.error.copy()
        return self.work.torque.copy()
