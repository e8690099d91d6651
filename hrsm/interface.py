"""What a controller sees and returns: the measured snapshot and the torque command.

A controller is any object with ``compute(measurement: Measurement) -> Command``. The
simulator calls it every control period ``dt_ctrl`` and holds the command until the next call
(zero-order hold). It may also define ``signals() -> dict[str, float | np.ndarray]``: values
of fixed shape that the simulator logs at the log rate (for example the impedance state), and
``summary() -> dict``: counters and events of the whole run (JSON-able, like a solver's
statistics) that the scenario runner writes into ``metrics.json``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from hrsm.errors import InvalidParameterError

__all__ = ["Command", "Controller", "Measurement"]


_FLOAT = np.dtype(float)
_INT = np.dtype(int)


def _is_read_only(array: object, dtype: np.dtype) -> bool:
    """Whether ``array`` is a read-only ndarray of ``dtype`` that nothing can write through.

    That is: not writeable, and either owning its memory or a view of a read-only owner (a
    view of a writeable array can change under the reader, so it does not count).
    """
    if type(array) is not np.ndarray or array.dtype is not dtype or array.flags.writeable:
        return False
    base = array.base
    return base is None or (type(base) is np.ndarray and not base.flags.writeable)


def _frozen(array: npt.ArrayLike | None, dtype: np.dtype = _FLOAT) -> np.ndarray | None:
    """A read-only array of ``dtype``: ``array`` itself when it already is one, else a copy."""
    if array is None:
        return None
    if _is_read_only(array, dtype):
        return array  # type: ignore[return-value]
    array = np.array(array, dtype=dtype)
    array.flags.writeable = False
    return array


@dataclass(frozen=True)
class Measurement:
    """A read-only snapshot of what the robot measures, at time ``time``.

    Arrays are read-only: a controller cannot alter the simulator's state. Each one is a
    copy of what was given, except an array that is already read-only (a read-only float
    array that owns its memory, or a view of one), which is kept as it is: the simulator
    copies its state once per tick and hands out read-only views of that copy.

    Attributes:
        time: Simulated time [s].
        arm_q: The arm's configuration in the Robot's layout (nq,): joint angles [rad], and
            for an attitude-free base the base quaternion [x, y, z, w] first.
        arm_v: The arm's velocity in the Robot's layout (nv,): joint rates [rad/s], and for an
            attitude-free base ω_B [rad/s] (base frame) first.
        joint_angles: θ1..θn [rad], shape (n_links,).
        joint_rates: θ̇1..θ̇n [rad/s], shape (n_links,).
        base_quaternion: Base attitude [x, y, z, w], or None for a fixed base.
        base_rate: ω_B in the base frame [rad/s], shape (3,), or None for a fixed base.
        object_pose: Object [x, y, z, qx, qy, qz, qw] in the world [m], or None when there is
            no object or it is not observed.
        object_twist: Object [v, ω] in its own frame [m/s, rad/s], shape (6,), or None.
        sensor_links: Links (1-based) carrying a force sensor, shape (k,).
        sensor_forces: Their normal-force readings [N] (noisy, as configured), shape (k,).
    """

    time: float
    arm_q: np.ndarray
    arm_v: np.ndarray
    joint_angles: np.ndarray
    joint_rates: np.ndarray
    base_quaternion: np.ndarray | None
    base_rate: np.ndarray | None
    object_pose: np.ndarray | None
    object_twist: np.ndarray | None
    sensor_links: np.ndarray
    sensor_forces: np.ndarray

    def __post_init__(self) -> None:
        for name in (
            "arm_q",
            "arm_v",
            "joint_angles",
            "joint_rates",
            "base_quaternion",
            "base_rate",
            "object_pose",
            "object_twist",
            "sensor_forces",
        ):
            object.__setattr__(self, name, _frozen(getattr(self, name)))
        object.__setattr__(self, "sensor_links", _frozen(self.sensor_links, _INT))

    @classmethod
    def of_read_only(cls, **fields: Any) -> Measurement:
        """Build from arrays already read-only, with no copy and no check (the per-tick path).

        The simulator's constructor: every array must be a read-only float array (int for
        ``sensor_links``) that nothing can write through, as :meth:`__post_init__` would
        keep it; the fields are those of the class, all given by keyword.
        """
        measurement = object.__new__(cls)
        measurement.__dict__.update(fields)
        return measurement

    def sensor_force(self, link: int) -> float:
        """The reading of the sensor on ``link`` [N]."""
        matches = np.flatnonzero(self.sensor_links == link)
        if matches.size == 0:
            raise InvalidParameterError(
                "sensor link", link, f"a link with a sensor ({self.sensor_links.tolist()})"
            )
        return float(self.sensor_forces[matches[0]])


@dataclass(frozen=True)
class Command:
    """Torques a controller asks for.

    Attributes:
        joint_torques: Γ_M [N m], shape (n_links,).
        base_torque: U_b [N m] about the base axes (base frame), shape (3,); ignored for a
            fixed base.
    """

    joint_torques: np.ndarray
    base_torque: np.ndarray

    @staticmethod
    def of(joint_torques: npt.ArrayLike, base_torque: npt.ArrayLike | None = None) -> Command:
        """Build a command from array-likes (base torque zero by default)."""
        joint = np.asarray(joint_torques, dtype=float).reshape(-1)
        base = np.zeros(3) if base_torque is None else np.asarray(base_torque, dtype=float)
        return Command(joint, base.reshape(-1))


@runtime_checkable
class Controller(Protocol):
    """The controller contract: a pure function of the measured snapshot."""

    def compute(self, measurement: Measurement) -> Command:
        """Return the command for this control period."""
        ...

    def summary(self) -> dict[str, Any]:
        """Counters and events of the run so far (JSON-able); none by default."""
        return {}
