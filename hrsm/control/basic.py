"""The two simplest controllers: zero torque, and a joint-space PD regulator."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from hrsm.control.gains import gain_vector
from hrsm.errors import InvalidParameterError
from hrsm.interface import Command, Measurement

__all__ = ["JointPDController", "ZeroTorqueController"]


class ZeroTorqueController:
    """Commands zero torque on every joint and on the base (free motion).

    Args:
        n_links: Number of arm joints.
    """

    def __init__(self, n_links: int) -> None:
        if isinstance(n_links, bool) or not isinstance(n_links, int) or n_links < 1:
            raise InvalidParameterError("n_links", n_links, "an integer >= 1")
        self._command = Command(np.zeros(n_links), np.zeros(3))

    def compute(self, measurement: Measurement) -> Command:
        """Zero torques."""
        return self._command

    def summary(self) -> dict[str, Any]:
        """No counters (the controller contract's ``summary``)."""
        return {}


class JointPDController:
    """τ = K_p (θ_d − θ) − K_d θ̇ on the joints; U_b = 0 on the base.

    Args:
        target: Desired joint angles θ_d [rad], shape (n_links,).
        kp: Stiffness [N m/rad], a scalar or shape (n_links,), > 0.
        kd: Damping [N m s/rad], a scalar or shape (n_links,), > 0.
    """

    def __init__(self, target: npt.ArrayLike, kp: npt.ArrayLike, kd: npt.ArrayLike) -> None:
        self.target = np.asarray(target, dtype=float).reshape(-1)
        n = self.target.size
        if n == 0 or not np.all(np.isfinite(self.target)):
            raise InvalidParameterError("target", target, "finite joint angles, one per joint")
        self.kp = gain_vector("kp", kp, n)
        self.kd = gain_vector("kd", kd, n)

    def compute(self, measurement: Measurement) -> Command:
        """PD torques on the joints."""
        if measurement.joint_angles.shape != self.target.shape:
            raise InvalidParameterError(
                "target", self.target.shape, f"shape {measurement.joint_angles.shape}"
            )
        torque = self.kp * (self.target - measurement.joint_angles)
        torque -= self.kd * measurement.joint_rates
        return Command(torque, np.zeros(3))

    def summary(self) -> dict[str, Any]:
        """No counters (the controller contract's ``summary``)."""
        return {}
