"""U_b of eq. (64): the base attitude PD (eqs. 62-63), on the attitude-free base only."""

from __future__ import annotations

from typing import Any

import numpy as np

from hrsm.control.attitude import AttitudePD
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
        base_torque, error = self._pd.torque_and_error(quaternion, rate)
        self._signals["attitude_error"] = error
        return base_torque
