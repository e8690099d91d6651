"""The controller gains of the paper (§6) and of the values it leaves open, in one typed place.

Every gain the control laws of :mod:`hrsm.control` use is defined here once, as a frozen
dataclass validated at construction. Values printed in the paper are marked "Paper §6"; every
other value says why it was chosen. :func:`scenario2_gains` bundles
the paper's §6.2 values (the scenario files are the source of truth for the runs).

The validators (:func:`gain_matrix`, :func:`gain_vector`, :func:`link_numbers`) are shared by
the control laws: each raises :class:`~hrsm.errors.InvalidParameterError` naming the field,
the value and what is allowed.

These dataclasses are also the scenario file's schema (one tier): their field annotations
carry the file's constraints (:mod:`hrsm.tables`), read by pydantic when a file is validated
and ignored when a dataclass is built in Python (``__post_init__`` checks that case).

Units: joint-space gains act on [rad], [rad/s]; Cartesian gains on [m], [m/s], [N].
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import numpy.typing as npt
from pydantic import Field

from hrsm.control.force_schedule import ForceSchedule
from hrsm.errors import InvalidParameterError
from hrsm.tables import Gain, Joints, NonNegative, Positive, toml_table
from hrsm.validation import finite, positive

__all__ = [
    "AttitudeGains",
    "AvoidanceGains",
    "ForceGains",
    "ImpedanceGains",
    "ObjectStabilisationGains",
    "PositionGains",
    "ScenarioGains",
    "SelfCollisionGains",
    "gain_matrix",
    "gain_vector",
    "index_or_slice",
    "link_numbers",
    "scenario2_gains",
]


# --------------------------------------------------------------------------------------------
# validators shared by the control laws
# --------------------------------------------------------------------------------------------
def gain_vector(
    field_name: str,
    value: npt.ArrayLike,
    n: int,
    *,
    allow_zero: bool = False,
    limit: bool = False,
) -> np.ndarray:
    """Return ``value`` broadcast to a float array of shape (n,) of finite gains > 0.

    Args:
        field_name: Name used in the error message.
        value: A scalar or n values.
        n: Expected size.
        allow_zero: Accept gains equal to 0 (positive semi-definite).
        limit: A bound rather than a gain: > 0, inf allowed (no bound).

    Raises:
        InvalidParameterError: wrong size, non-finite (NaN with ``limit``), or not > 0 (>= 0
            with ``allow_zero``).
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(field_name, value, f"a scalar or {n} numbers") from None
    if array.ndim > 1 or (array.ndim == 1 and array.size not in (1, n)):
        raise InvalidParameterError(
            field_name, array.tolist(), f"a scalar or {n} numbers (shape ({n},))"
        )
    array = np.broadcast_to(array.reshape(-1) if array.ndim else array, (n,)).astype(float)
    if limit:
        bound = "numbers > 0 (inf allowed)"
    else:
        bound = "finite numbers >= 0" if allow_zero else "finite numbers > 0"
    if np.any(np.isnan(array)) or (not limit and not np.all(np.isfinite(array))):
        raise InvalidParameterError(field_name, array.tolist(), bound)
    if np.any(array < 0.0) or (not allow_zero and np.any(array <= 0.0)):
        raise InvalidParameterError(field_name, array.tolist(), bound)
    return array


def gain_matrix(
    field_name: str, value: npt.ArrayLike, n: int, *, allow_zero: bool = False
) -> np.ndarray:
    """Return ``value`` as a symmetric positive-definite (n, n) float matrix.

    Args:
        field_name: Name used in the error message.
        value: A scalar (times identity), n diagonal entries, or an (n, n) matrix.
        n: Expected size.
        allow_zero: Accept positive semi-definite matrices (e.g. no damping).

    Raises:
        InvalidParameterError: wrong shape, non-finite, asymmetric or not positive definite.
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        allowed = f"a scalar, {n} numbers or {n}x{n}"
        raise InvalidParameterError(field_name, value, allowed) from None
    if array.ndim < 2:
        return np.diag(gain_vector(field_name, array, n, allow_zero=allow_zero))
    if array.shape != (n, n) or not np.all(np.isfinite(array)):
        raise InvalidParameterError(
            field_name, array.tolist(), f"a finite {n}x{n} matrix, {n} numbers or a scalar"
        )
    if not np.allclose(array, array.T, rtol=0.0, atol=1e-12 * max(1.0, np.abs(array).max())):
        raise InvalidParameterError(field_name, array.tolist(), "a symmetric matrix")
    eigenvalues = np.linalg.eigvalsh(0.5 * (array + array.T))
    if eigenvalues[0] < 0.0 or (not allow_zero and eigenvalues[0] <= 0.0):
        kind = "positive semi-definite" if allow_zero else "positive definite"
        raise InvalidParameterError(
            field_name, array.tolist(), f"a {kind} matrix (eigenvalues {eigenvalues.tolist()})"
        )
    return 0.5 * (array + array.T)


def index_or_slice(indices: npt.ArrayLike) -> np.ndarray | slice:
    """0-based ``indices`` as a slice when consecutive and increasing (then indexing is a view).

    Either form selects the same entries: ``x[index_or_slice(i)]`` equals ``x[i]``.
    """
    array = np.asarray(indices, dtype=int).reshape(-1)
    if array.size and np.all(np.diff(array) == 1):
        return slice(int(array[0]), int(array[-1]) + 1)
    return array


def link_numbers(field_name: str, numbers: Sequence[int], kind: str = "joint") -> tuple[int, ...]:
    """1-based paper ``kind`` numbers, at least one and distinct, as a tuple of ints.

    The arm size is checked later, where the robot is known.

    Raises:
        InvalidParameterError: empty, not integers, below 1 or repeated.
    """
    values = tuple(numbers)
    allowed = f"distinct {kind} numbers >= 1"
    if not values:
        raise InvalidParameterError(field_name, values, allowed)
    for value in values:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise InvalidParameterError(field_name, values, allowed)
    if len(set(values)) != len(values):
        raise InvalidParameterError(field_name, values, allowed)
    return tuple(int(v) for v in values)


# --------------------------------------------------------------------------------------------
# gain sets
# --------------------------------------------------------------------------------------------
@toml_table()
@dataclass(frozen=True)
class ForceGains:
    """PI force law with velocity damping, eqs. (28)-(30).

    Attributes:
        kp: K_fp, dimensionless. Paper §6: K_p_force = 15.
        ki: K_fi [1/s]. Paper §6: K_i_force = 7.
        damping: Diagonal of K_damp, 6 values [N s/m] (linear) and [N m s/rad] (angular).
            Paper §6: diag(10, 10, 10, 10, 10, 10).
        integral_force_limit: Anti-windup bound on the integral term's contribution
            |K_fi ∫F_e dt| [N]. Not in the paper: chosen 20 N, twice the largest desired force
            (10 N): room to cancel a 100 % error of the quasi-static eq. (27), while the integral
            wound up in free flight (F_e = F_d for seconds) adds at most 20 N at impact.
    """

    kp: Positive = 15.0
    ki: Positive = 7.0
    damping: Annotated[tuple[Positive, ...], Field(min_length=6, max_length=6)] = (10.0,) * 6
    integral_force_limit: Annotated[Positive, Field(validation_alias="integral_limit")] = 20.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", positive("force.kp", self.kp))
        object.__setattr__(self, "ki", positive("force.ki", self.ki))
        damping = gain_vector("force.damping", self.damping, 6)
        object.__setattr__(self, "damping", tuple(float(d) for d in damping))
        object.__setattr__(
            self,
            "integral_force_limit",
            positive("force.integral_force_limit", self.integral_force_limit),
        )

    @property
    def integral_limit(self) -> float:
        """Bound on |∫F_e dt| [N s]: integral_force_limit / ki."""
        return self.integral_force_limit / self.ki


@toml_table()
@dataclass(frozen=True)
class PositionGains:
    """Joint PD of the position subspace, eq. (31): q̈_ref + K_p1 q_e + K_d1 q̇_e.

    The gains multiply M̂, so they are accelerations per error: K_p1 [1/s²], K_d1 [1/s].

    Attributes:
        kp: K_p1, a scalar or one value per segment joint. Paper §6: K_p_sec1 = diag(10, ...)
            (four entries printed; one per joint of the segment used).
        kd: K_d1, same shape rule. Paper §6: K_d_sec1 = diag(16, ...).
    """

    kp: Gain = 10.0
    kd: Gain = 16.0

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            value = getattr(self, name)
            array = np.atleast_1d(np.asarray(value, dtype=float))
            gain_vector(f"position.{name}", array, array.size)
            stored = float(array[0]) if np.ndim(value) == 0 else tuple(array.tolist())
            object.__setattr__(self, name, stored)

    def vectors(self, n: int) -> tuple[np.ndarray, np.ndarray]:
        """(K_p1, K_d1) as arrays of shape (n,), or raise if a per-joint tuple has another size."""
        return gain_vector("position.kp", self.kp, n), gain_vector("position.kd", self.kd, n)


@toml_table()
@dataclass(frozen=True)
class ImpedanceGains:
    """Desired joint-space impedance of the leaning segment, eqs. (23)-(24), no stiffness.

    Attributes:
        joints: Joints carrying the impedance (1-based paper numbering).
        inertia: M_H,d [kg m²] per joint (scalar or one per joint). Scenario 1: 100; 2: 400.
        damping: B_H,d [N m s/rad] per joint. Scenario 1: 2000; scenario 2: 5000.
    """

    joints: Joints
    inertia: Gain
    damping: Gain

    def __post_init__(self) -> None:
        joints = link_numbers("impedance.joints", self.joints)
        object.__setattr__(self, "joints", joints)
        for name in ("inertia", "damping"):
            value = getattr(self, name)
            array = gain_vector(f"impedance.{name}", value, len(joints))
            stored = float(array[0]) if np.ndim(value) == 0 else tuple(array.tolist())
            object.__setattr__(self, name, stored)


@toml_table()
@dataclass(frozen=True)
class ObjectStabilisationGains:
    """Proportional–exponential plus spring–damper stabilisation of C_j, eqs. (40)-(48).

    f_a = sign(e_a) [k_p1 (e^{k_p2 |e_a|} − 1) + k_s |e_a|] + c_d ė_a, per axis a ∈ {x, y, z}.
    None of these is in the paper. With the paper's mapping τ = M Jᵀ f (eq. 49), f is an
    acceleration-level command (q̈ ≈ Jᵀ f), so its "force" unit is really [1/s²]·(1/m)·m; the
    values below are chosen for that mapping: the C_j acceleration ≈ J Jᵀ f, and J Jᵀ of a
    point 2–4 m down the chain has eigenvalues of order 1–10 m², so these gains give a
    Cartesian stiffness of order 1–10 s⁻² (a settling time of seconds, the paper's 10–30 s
    transport phase).

    Attributes:
        kp1: k_p1a per axis (3,). Chosen 0.05: the exponential's small-error slope
            k_p1 k_p2 = 0.5 equals k_s, and at |e| = 0.2 m the term is 3.2 times its
            linearisation (it stiffens large errors).
        kp2: k_p2a per axis (3,) [1/m]. Chosen 10 /m (the e-folding length 0.1 m ≈ a link
            half-length).
        ks: Spring stiffness k_s (3,). Chosen 0.5.
        cd: Damping c_d (3,) [s]. Chosen 0.5: with k_s + k_p1 k_p2 = 1 this is roughly
            critical for J Jᵀ ≈ 1 m².
    """

    kp1: tuple[NonNegative, NonNegative, NonNegative] = (0.05, 0.05, 0.05)
    kp2: tuple[NonNegative, NonNegative, NonNegative] = (10.0, 10.0, 10.0)
    ks: tuple[NonNegative, NonNegative, NonNegative] = (0.5, 0.5, 0.5)
    cd: tuple[NonNegative, NonNegative, NonNegative] = (0.5, 0.5, 0.5)

    def __post_init__(self) -> None:
        for name in ("kp1", "kp2", "ks", "cd"):
            array = gain_vector(f"object.{name}", getattr(self, name), 3, allow_zero=True)
            object.__setattr__(self, name, tuple(float(x) for x in array))


@toml_table()
@dataclass(frozen=True)
class AvoidanceGains:
    """Obstacle repulsion, eqs. (56)-(58): h = k_p1 (e^{k_p2 (d_safety + d_0 − d_min)} − 1).

    Not in the paper. Chosen for the paper's mapping τ = M Jᵀ f (acceleration level):

    Attributes:
        kp1: k_p1. Chosen 0.01: at touching (d_min = 0) h = 0.01 (e² − 1) = 0.064, a joint
            acceleration command Jᵀ f of at most about 0.25 rad/s² for a point 4 m out, about
            the paper's reference accelerations.
        kp2: k_p2 [1/m]. Chosen 20 /m: e-folding over 5 cm, half the activation band.
        safety_distance: d_safety [m]. Chosen 0.05 m: one link radius of clearance.
        margin: d_0 [m]. Chosen 0.05 m: the force starts 0.10 m (half a link) from contact.
    """

    kp1: Positive = 0.01
    kp2: Positive = 20.0
    safety_distance: Positive = 0.05
    margin: NonNegative = 0.05

    def __post_init__(self) -> None:
        for name in ("kp1", "kp2", "safety_distance"):
            object.__setattr__(self, name, positive(f"avoidance.{name}", getattr(self, name)))
        margin = finite("avoidance.margin", self.margin)
        if margin < 0.0:
            raise InvalidParameterError("avoidance.margin", margin, "a distance >= 0 [m]")
        object.__setattr__(self, "margin", margin)

    @property
    def activation_distance(self) -> float:
        """d_safety + d_0 [m]: the repulsion is active below this distance."""
        return self.safety_distance + self.margin


@toml_table()
@dataclass(frozen=True)
class SelfCollisionGains:
    """Self-collision repulsion, eqs. (59)-(61): h = k1 / (1 + e^{k2 (d − (d_safety + d_0))}).

    Not in the paper.

    Attributes:
        k1: Peak magnitude. Chosen 0.02 (half of it at the threshold): smaller than the
            obstacle term because it acts in the null space of the primary tasks, where the
            arm is lighter, and between links only centimetres apart.
        k2: Sigmoid sharpness [1/m]. Chosen 100 /m: the force falls from 88 % to 12 % of k1
            over ±2 cm around the threshold.
        safety_distance: d_safety [m]. Chosen 0.03 m.
        margin: d_0 [m]. Chosen 0.02 m: threshold 5 cm (half a link diameter) between capsule
            surfaces.
    """

    k1: Positive = 0.02
    k2: Positive = 100.0
    safety_distance: Positive = 0.03
    margin: NonNegative = 0.02

    def __post_init__(self) -> None:
        for name in ("k1", "k2", "safety_distance"):
            object.__setattr__(self, name, positive(f"self_collision.{name}", getattr(self, name)))
        margin = finite("self_collision.margin", self.margin)
        if margin < 0.0:
            raise InvalidParameterError("self_collision.margin", margin, "a distance >= 0 [m]")
        object.__setattr__(self, "margin", margin)

    @property
    def threshold(self) -> float:
        """d_safety + d_0 [m], where h_self = k1 / 2."""
        return self.safety_distance + self.margin


@toml_table()
@dataclass(frozen=True)
class AttitudeGains:
    """Base attitude PD, eq. (63): U = K_p e_A + K_d ė_A (base frame).

    Not in the paper. The base alone has inertia 100 kg m² (hrsm.params); with the arm
    attached the inertia about the base's centre is several hundred kg m².

    Attributes:
        kp: K_p per base axis [N m/rad]. Chosen 200: natural frequency 1.4 rad/s on the bare
            base, 0.6 rad/s with ~500 kg m² of arm; a 0.25 rad error meets the simulator's
            50 N m base torque limit.
        kd: K_d per base axis [N m s/rad]. Chosen 400: damping ratio 1.4 bare, 0.6 loaded.
    """

    kp: tuple[Positive, Positive, Positive] = (200.0, 200.0, 200.0)
    kd: tuple[Positive, Positive, Positive] = (400.0, 400.0, 400.0)

    def __post_init__(self) -> None:
        for name in ("kp", "kd"):
            array = gain_vector(f"attitude.{name}", getattr(self, name), 3)
            object.__setattr__(self, name, tuple(float(x) for x in array))


@dataclass(frozen=True)
class ScenarioGains:
    """All gains of one scenario of the paper.

    Attributes:
        force: PI force law (eqs. 28-30).
        position: Segment PD (eq. 31).
        impedance: Hybrid impedance of the leaning joints (eqs. 23-24).
        force_schedule: F_d(t).
        force_link: The link whose normal force is regulated (and carries the sensor).
        object_stabilisation, avoidance, self_collision, attitude: The terms of §5.
    """

    force: ForceGains
    position: PositionGains
    impedance: ImpedanceGains
    force_schedule: ForceSchedule
    force_link: int
    object_stabilisation: ObjectStabilisationGains = ObjectStabilisationGains()
    avoidance: AvoidanceGains = AvoidanceGains()
    self_collision: SelfCollisionGains = SelfCollisionGains()
    attitude: AttitudeGains = AttitudeGains()

    def __post_init__(self) -> None:
        link_numbers("force_link", (self.force_link,), "link")


def scenario2_gains() -> ScenarioGains:
    """Paper §6.2: M_H,d = 400, B_H,d = 5000 on joints 14-24; F_d = 5 N (1.5-10 s), 10 N after.

    Before 1.5 s the paper gives no force: F_d = 0 there.
    """
    return ScenarioGains(
        force=ForceGains(),
        position=PositionGains(),
        impedance=ImpedanceGains(joints=tuple(range(14, 25)), inertia=400.0, damping=5000.0),
        force_schedule=ForceSchedule(times=(1.5, 10.0), values=(5.0, 10.0), initial=0.0),
        force_link=24,
    )
