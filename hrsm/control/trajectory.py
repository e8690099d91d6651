"""Reference trajectories: quintic time scaling, Cartesian lines, joint motions (eq. 36).

The quintic time scaling (Lynch & Park, *Modern Robotics*, §9.2)

    s(τ) = 10 τ³ − 15 τ⁴ + 6 τ⁵,   τ = (t − t0) / (t1 − t0) ∈ [0, 1]

rises from 0 to 1 with zero rate and zero acceleration at both ends; it is held at 0 before
t0 and at 1 after t1. Its rate ṡ peaks at τ = 1/2 with ds/dτ = 15/8.

Everything here is a pure function of time: ``evaluate(t)`` returns the position, rate and
acceleration, each a float array, without state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import ClassVar, NamedTuple, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from hrsm.control.gains import link_numbers
from hrsm.errors import InvalidParameterError
from hrsm.jit import njit
from hrsm.validation import finite

__all__ = [
    "QUINTIC_PEAK_RATE",
    "CartesianLine",
    "JointReference",
    "JointTrajectory",
    "JointVelocityProfile",
    "QuinticTimeScaling",
    "Reference",
    "VelocityBump",
    "velocity_profile_kernel",
]

#: max over τ of ds/dτ for the quintic: 15/8, at τ = 1/2.
QUINTIC_PEAK_RATE = 15.0 / 8.0


class Reference(NamedTuple):
    """A reference and its first two time derivatives (same shape each).

    Attributes:
        position: [m] or [rad] (or the scaling s, dimensionless).
        rate: [m/s] or [rad/s].
        acceleration: [m/s²] or [rad/s²].
    """

    position: np.ndarray
    rate: np.ndarray
    acceleration: np.ndarray


@runtime_checkable
class JointReference(Protocol):
    """Anything that gives joint references (q_d, q̇_d, q̈_d), each of shape (n_joints,)."""

    @property
    def n_joints(self) -> int:
        """Number of joints of the reference."""
        ...

    def evaluate(self, t: float) -> Reference:
        """The reference at time t [s]."""
        ...


def _interval(t0: object, t1: object) -> tuple[float, float]:
    start = finite("t0", t0)
    end = finite("t1", t1)
    if end <= start:
        raise InvalidParameterError("t1", end, f"a time > t0 = {start} [s]")
    return start, end


def _vector(name: str, value: npt.ArrayLike, size: int | None = None) -> np.ndarray:
    array = np.atleast_1d(np.asarray(value, dtype=float))
    if array.ndim != 1 or (size is not None and array.shape != (size,)) or array.size == 0:
        expected = f"shape ({size},)" if size is not None else "a non-empty 1-D array"
        raise InvalidParameterError(name, array.shape, expected)
    if not np.all(np.isfinite(array)):
        raise InvalidParameterError(name, array.tolist(), "finite values")
    return array


@dataclass(frozen=True)
class QuinticTimeScaling:
    """s(t) from 0 at t0 to 1 at t1, with ṡ = s̈ = 0 at both ends.

    Attributes:
        t0: Start time [s].
        t1: End time [s], > t0.
    """

    t0: float
    t1: float

    def __post_init__(self) -> None:
        start, end = _interval(self.t0, self.t1)
        object.__setattr__(self, "t0", start)
        object.__setattr__(self, "t1", end)

    @property
    def duration(self) -> float:
        """t1 − t0 [s]."""
        return self.t1 - self.t0

    def evaluate(self, t: float) -> tuple[float, float, float]:
        """(s, ṡ [1/s], s̈ [1/s²]) at time t [s]; (0, 0, 0) before t0 and (1, 0, 0) after t1."""
        if t <= self.t0:
            return 0.0, 0.0, 0.0
        if t >= self.t1:
            return 1.0, 0.0, 0.0
        T = self.duration
        tau = (t - self.t0) / T
        s = tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        return float(s), float(ds), float(dds)


@dataclass(frozen=True, eq=False)
class _QuinticPath:
    """x_d(t) = start + s(t) (goal − start) with the quintic s(t) of :class:`QuinticTimeScaling`.

    Subclasses name the fields (``_name``) and fix their size (``_size``, None: any).
    """

    start: npt.ArrayLike
    goal: npt.ArrayLike
    t0: float
    t1: float
    _name: ClassVar[str]
    _size: ClassVar[int | None]

    def __post_init__(self) -> None:
        start = _vector(f"{self._name}.start", self.start, self._size)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "goal", _vector(f"{self._name}.goal", self.goal, start.size))
        scaling = QuinticTimeScaling(self.t0, self.t1)
        object.__setattr__(self, "t0", scaling.t0)
        object.__setattr__(self, "t1", scaling.t1)
        object.__setattr__(self, "_scaling", scaling)

    def evaluate(self, t: float) -> Reference:
        """(x_d, ẋ_d, ẍ_d) at time t [s], each of the shape of ``start`` (units: the class's)."""
        s, ds, dds = self._scaling.evaluate(t)  # type: ignore[attr-defined]
        delta = np.asarray(self.goal) - np.asarray(self.start)
        return Reference(np.asarray(self.start) + s * delta, ds * delta, dds * delta)


@dataclass(frozen=True, eq=False)
class CartesianLine(_QuinticPath):
    """Straight-line path p_d(t) = p_i + s(t) (p_f − p_i), eq. (36); p [m], ṗ [m/s], p̈ [m/s²].

    Attributes:
        start: p_i [m], shape (3,).
        goal: p_f [m], shape (3,).
        t0, t1: Motion interval [s] of the quintic s(t).
    """

    _name: ClassVar[str] = "line"
    _size: ClassVar[int | None] = 3


@dataclass(frozen=True, eq=False)
class JointTrajectory(_QuinticPath):
    """Joint motion q_d(t) = q_start + s(t) (q_goal − q_start) over [t0, t1], q_d in [rad].

    Attributes:
        start: q_start [rad], shape (n,).
        goal: q_goal [rad], shape (n,).
        t0, t1: Motion interval [s].
    """

    _name: ClassVar[str] = "joint_trajectory"
    _size: ClassVar[int | None] = None

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(np.asarray(self.start).size)


@dataclass(frozen=True)
class VelocityBump:
    """One smooth joint-velocity bump (the shape of the paper's Figs. 8 and 17).

    q̇(t) = peak_rate · ṡ(t) / max ṡ on the chosen joints, with s the quintic over [t0, t1]:
    zero rate and acceleration at both ends, ``peak_rate`` at mid-interval. Each joint moves
    by peak_rate · (t1 − t0) / (15/8).

    Attributes:
        t0, t1: Interval [s].
        joints: Joints that move (1-based paper numbering).
        peak_rate: Peak rate [rad/s]: one value for all joints or one per joint (any sign).
    """

    t0: float
    t1: float
    joints: tuple[int, ...]
    peak_rate: float | tuple[float, ...]

    def __post_init__(self) -> None:
        scaling = QuinticTimeScaling(self.t0, self.t1)
        object.__setattr__(self, "t0", scaling.t0)
        object.__setattr__(self, "t1", scaling.t1)
        joints = link_numbers("bump.joints", self.joints)
        object.__setattr__(self, "joints", joints)
        rates = np.atleast_1d(np.asarray(self.peak_rate, dtype=float))
        if rates.ndim != 1 or rates.size not in (1, len(joints)) or not np.all(np.isfinite(rates)):
            raise InvalidParameterError(
                "bump.peak_rate", self.peak_rate, f"a finite rate or {len(joints)} rates [rad/s]"
            )
        stored = float(rates[0]) if np.ndim(self.peak_rate) == 0 else tuple(rates.tolist())
        object.__setattr__(self, "peak_rate", stored)

    @classmethod
    def displacement(
        cls, t0: float, t1: float, joints: Sequence[int], delta: float | Sequence[float]
    ) -> VelocityBump:
        """The bump that moves ``joints`` by ``delta`` [rad] over [t0, t1]."""
        rate = np.asarray(delta, dtype=float) * QUINTIC_PEAK_RATE / (float(t1) - float(t0))
        peak = float(rate) if rate.ndim == 0 else tuple(rate.tolist())
        return cls(t0, t1, tuple(joints), peak)


@dataclass(frozen=True, eq=False)
class JointVelocityProfile:
    """Joint references from a start configuration and a sum of velocity bumps.

    q̇_d(t) = Σ_bumps q̇_bump(t), q_d(t) = start + Σ_bumps ∫ q̇_bump (exactly, through s(t)).
    Bumps may overlap in time and joints.

    Attributes:
        start: q_d at t = −∞ [rad], shape (n_joints,).
        bumps: The bumps; their joints must lie in 1..n_joints.
    """

    start: npt.ArrayLike
    bumps: tuple[VelocityBump, ...] = ()

    def __post_init__(self) -> None:
        start = _vector("velocity_profile.start", self.start)
        object.__setattr__(self, "start", start)
        bumps = tuple(self.bumps)
        n = start.size
        for index, bump in enumerate(bumps):
            if not isinstance(bump, VelocityBump):
                raise InvalidParameterError(f"bumps[{index}]", bump, "a VelocityBump")
            if max(bump.joints) > n:
                raise InvalidParameterError(
                    f"bumps[{index}].joints", bump.joints, f"joint numbers in 1..{n}"
                )
        object.__setattr__(self, "bumps", bumps)
        scalings = []
        travel = np.zeros((len(bumps), n))  # row b: how far bump b moves each joint [rad]
        for row, bump in enumerate(bumps):
            indices = np.asarray(bump.joints, dtype=int) - 1
            rates = np.broadcast_to(np.asarray(bump.peak_rate, dtype=float), indices.shape)
            scaling = QuinticTimeScaling(bump.t0, bump.t1)
            travel[row, indices] = rates * scaling.duration / QUINTIC_PEAK_RATE
            scalings.append(scaling)
        object.__setattr__(self, "_travel", travel)
        intervals = np.array([[b.t0, b.t1] for b in scalings], dtype=float).reshape(-1, 2)
        object.__setattr__(self, "_intervals", intervals)

    @property
    def n_joints(self) -> int:
        """Number of joints."""
        return int(np.asarray(self.start).size)

    def evaluate(self, t: float) -> Reference:
        """(q_d [rad], q̇_d [rad/s], q̈_d [rad/s²]) at time t [s], each of shape (n_joints,).

        One compiled call (:func:`velocity_profile_kernel`); fresh arrays. Its numpy form
        (each bump's (s, ṡ, s̈) times its travel, as matrices) is ``tests/reference``'s.
        """
        start = np.asarray(self.start)
        n = start.size
        q, dq, ddq = np.empty(n), np.empty(n), np.empty(n)
        intervals, travel = self._intervals, self._travel  # type: ignore[attr-defined]
        velocity_profile_kernel(float(t), intervals, travel, start, q, dq, ddq)
        return Reference(q, dq, ddq)


@njit(cache=True)
def velocity_profile_kernel(
    t: float,
    intervals: np.ndarray,
    travel: np.ndarray,
    start: np.ndarray,
    q: np.ndarray,
    dq: np.ndarray,
    ddq: np.ndarray,
) -> None:
    """q_d, q̇_d, q̈_d of :class:`JointVelocityProfile` at time t [s], into q, dq, ddq (n,).

    Each bump's quintic (s, ṡ, s̈) as :meth:`QuinticTimeScaling.evaluate` computes it (the
    powers by ``math.pow``, as Python's ``**``), times its travel row, summed over the bumps.

    Args:
        t: Time [s], finite.
        intervals: [t0, t1] of each bump [s], (n_bumps, 2).
        travel: How far each bump moves each joint [rad], (n_bumps, n).
        start: q_d at t = −∞ [rad], (n,).
        q: Output, q_d [rad], (n,).
        dq: Output, q̇_d [rad/s], (n,).
        ddq: Output, q̈_d [rad/s²], (n,).
    """
    n = start.shape[0]
    for i in range(n):
        q[i] = 0.0
        dq[i] = 0.0
        ddq[i] = 0.0
    for b in range(intervals.shape[0]):
        t0, t1 = intervals[b, 0], intervals[b, 1]
        if t <= t0:
            continue  # (0, 0, 0)
        if t >= t1:
            for i in range(n):
                q[i] += travel[b, i]
            continue
        T = t1 - t0
        tau = (t - t0) / T
        s = math.pow(tau, 3.0) * (10.0 + tau * (-15.0 + 6.0 * tau))
        ds = 30.0 * math.pow(tau, 2.0) * math.pow(1.0 - tau, 2.0) / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        for i in range(n):
            q[i] += s * travel[b, i]
            dq[i] += ds * travel[b, i]
            ddq[i] += dds * travel[b, i]
    for i in range(n):
        q[i] = start[i] + q[i]
