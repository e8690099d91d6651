"""Simulation settings: time steps, limits, sensors, disturbances, stopping rules."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, Strict

from hrsm.errors import InvalidParameterError
from hrsm.params import PAPER_LINK, TABLE3_MATERIAL, ContactMaterial, LinkParameters
from hrsm.sim.integrator import INTEGRATORS
from hrsm.tables import LinkNumber, NonNegative, Positive, Real, toml_table
from hrsm.validation import finite, positive, vector3

__all__ = [
    "MAX_TIME_STEP",
    "MIN_TIME_STEP",
    "Disturbance",
    "ForceSensorConfig",
    "SimulationConfig",
    "default_physics_step",
    "hertz_contact_duration",
]

#: Shortest time step accepted for dt_sim, dt_ctrl and log_dt [s]: 1 µs, 500× below the
#: default physics step (a shorter one is a typo: 1e-300 asked for 5e299 steps).
MIN_TIME_STEP = 1e-6
#: Longest time step accepted [s]: 1 s; a contact lasts ~7 ms, the arm's motions seconds.
MAX_TIME_STEP = 1.0


def _time_step(name: str, value: object) -> float:
    """``value`` as a time step in [MIN_TIME_STEP, MAX_TIME_STEP] [s], else raise naming it."""
    step = positive(name, value)
    if not MIN_TIME_STEP <= step <= MAX_TIME_STEP:
        raise InvalidParameterError(
            name, value, f"a time step in [{MIN_TIME_STEP:g}, {MAX_TIME_STEP:g}] s"
        )
    return step


def hertz_contact_duration(
    mass: float, radius_a: float, radius_b: float, material: ContactMaterial, speed: float
) -> float:
    """Duration of a Hertz impact [s] (Johnson, Contact Mechanics, 1985, eq. 11.24).

    t_c = 2.87 (m² / (R* E*² V))^(1/5), with m the effective mass [kg], R* = (1/R_a + 1/R_b)⁻¹
    [m], E* the effective modulus [Pa] of Table 3 and V the approach speed [m/s].
    """
    effective_radius = 1.0 / (1.0 / radius_a + 1.0 / radius_b)
    modulus = material.effective_modulus
    return 2.87 * (mass**2 / (effective_radius * modulus**2 * speed)) ** 0.2


def default_physics_step(
    dt_ctrl: float = 1e-3,
    link: LinkParameters = PAPER_LINK,
    material: ContactMaterial = TABLE3_MATERIAL,
) -> float:
    """Default physics step [s]: a contact lasts at least 10 steps, and dt_ctrl is a multiple.

    Derivation. The shortest contact the scenarios produce is a link hitting a cylinder at the
    fastest approach speed they reach, V = 1 m/s, with the smallest effective mass, which we
    bound by a quarter of a link's mass (the distal links of a chain carry less than their own
    mass at the contact point): m = 1.95 / 4 = 0.49 kg. With the link capsule's radius
    (0.05 m) against a 0.15 m cylinder (R* = 0.0375 m) and Table 3's E* = 10.07 MPa, Johnson's
    t_c = 2.87 (m² / (R* E*² V))^(1/5) = 6.6 ms. Ten steps per contact need dt <= 0.66 ms;
    the largest divisor of dt_ctrl = 1 ms below that is 0.5 ms.
    """
    duration = hertz_contact_duration(
        link.mass / 4.0, link.capsule_radius, 0.15, material, speed=1.0
    )
    return dt_ctrl / math.ceil(dt_ctrl / (duration / 10.0))


@toml_table(required=("link",))
@dataclass(frozen=True)
class ForceSensorConfig:
    """A normal-force sensor on one link (paper Fig. 9: noise on link 14's force); ``[[sensors]]``.

    The reading is the sum of the normal-force magnitudes acting on the link, plus
    ``bias`` and zero-mean Gaussian noise of standard deviation ``noise_std``, clipped to
    [0, saturation]. With probability ``dropout_probability`` a sample is lost and the
    previous reading is held (what a sensor bus does when a packet is missing).

    Attributes:
        link: Link carrying the sensor (1-based).
        noise_std: [N], >= 0.
        bias: [N].
        dropout_probability: In [0, 1).
        saturation: [N], > 0 (inf for none).
    """

    link: LinkNumber
    noise_std: NonNegative = 0.0
    bias: Real = 0.0
    dropout_probability: Annotated[float, Strict(), Field(ge=0.0, lt=1.0)] = 0.0
    saturation: Annotated[float, Strict(), Field(gt=0.0)] = math.inf

    def __post_init__(self) -> None:
        if isinstance(self.link, bool) or not isinstance(self.link, int) or self.link < 1:
            raise InvalidParameterError("sensor.link", self.link, "a link number >= 1")
        noise = finite("sensor.noise_std", self.noise_std)
        if noise < 0.0:
            raise InvalidParameterError("sensor.noise_std", noise, "a number >= 0")
        object.__setattr__(self, "noise_std", noise)
        object.__setattr__(self, "bias", finite("sensor.bias", self.bias))
        dropout = finite("sensor.dropout_probability", self.dropout_probability)
        if not 0.0 <= dropout < 1.0:
            raise InvalidParameterError("sensor.dropout_probability", dropout, "a number in [0, 1)")
        object.__setattr__(self, "dropout_probability", dropout)
        saturation = float(self.saturation)
        if not saturation > 0.0:
            raise InvalidParameterError("sensor.saturation", self.saturation, "a number > 0")
        object.__setattr__(self, "saturation", saturation)


@dataclass(frozen=True)
class Disturbance:
    """A constant wrench on the free object between ``start`` and ``end``.

    Attributes:
        start, end: [s], start < end.
        force: World-frame force at the object's centre [N], shape (3,).
        torque: World-frame torque about the object's centre [N m], shape (3,).
    """

    start: float
    end: float
    force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    torque: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        start = finite("disturbance.start", self.start)
        end = finite("disturbance.end", self.end)
        if end <= start:
            raise InvalidParameterError("disturbance.end", end, f"a time > start ({start})")
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        object.__setattr__(self, "force", vector3("disturbance.force", self.force))
        object.__setattr__(self, "torque", vector3("disturbance.torque", self.torque))


@toml_table()
@dataclass(frozen=True)
class SimulationConfig:
    """How the simulator integrates, limits, measures and stops (a scenario's ``[simulation]``).

    Attributes:
        dt_sim: Physics step [s]; None for :func:`default_physics_step` (0.5 ms).
        dt_ctrl: Control period [s] (zero-order hold), a multiple of dt_sim. Default 1 ms.
        log_dt: Log period [s], a multiple of dt_sim. Default 1 ms.
        seed: Seed of the sensor-noise generator; the same seed gives a bit-identical log.
        joint_torque_limit: Actuator saturation [N m]; None for the arm's parameter (100 N m).
        base_torque_limit: Base (reaction wheel) torque saturation per axis [N m]. Not in the
            paper: chosen 50 N m, enough to hold the base against the arm's reaction.
        max_penetration: Penetration beyond which the run is declared diverged [m] (2 cm).
        state_bound: |x| beyond which the state is declared diverged (1e10).
        quaternion_tolerance: Allowed |‖q‖ − 1| of a quaternion before renormalisation (1e-6).
        sensors: Force sensors.
        disturbances: Wrenches on the free object.
        integrator: The physics integrator, a key of :data:`hrsm.sim.integrator.INTEGRATORS`:
            ``"rk4"`` (default; fourth order), ``"heun"`` (second order, half RK4's contact
            evaluations per step) or ``"semi_implicit_euler"`` (first order). Their
            work-precision comparison is ``benchmarks/bench_integrators.py`` (results in
            ``benchmarks/results/integrators.json`` and ``integrators.png``). The golden logs
            and the claims are recorded with RK4.
    """

    dt_sim: Positive | None = None
    dt_ctrl: Positive = 1e-3
    log_dt: Positive = 1e-3
    seed: Annotated[int, Strict(), Field(ge=0)] = 0
    joint_torque_limit: Positive | None = None
    base_torque_limit: Positive = 50.0
    max_penetration: Positive = 0.02
    state_bound: Positive = 1e10
    quaternion_tolerance: Positive = 1e-6
    sensors: tuple[ForceSensorConfig, ...] = ()
    disturbances: tuple[Disturbance, ...] = field(default=())
    integrator: Literal["rk4", "heun", "semi_implicit_euler"] = "rk4"

    def __post_init__(self) -> None:
        if self.integrator not in INTEGRATORS:
            raise InvalidParameterError(
                "integrator", self.integrator, f"one of {sorted(INTEGRATORS)}"
            )
        dt_ctrl = _time_step("dt_ctrl", self.dt_ctrl)
        object.__setattr__(self, "dt_ctrl", dt_ctrl)
        dt_sim = default_physics_step(dt_ctrl) if self.dt_sim is None else self.dt_sim
        dt_sim = _time_step("dt_sim", dt_sim)
        object.__setattr__(self, "dt_sim", dt_sim)
        object.__setattr__(self, "log_dt", _time_step("log_dt", self.log_dt))
        for name in ("dt_ctrl", "log_dt"):
            ratio = getattr(self, name) / dt_sim
            if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
                raise InvalidParameterError(
                    name, getattr(self, name), f"a whole multiple of dt_sim = {dt_sim}"
                )
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, int | np.integer)
            or self.seed < 0
        ):
            raise InvalidParameterError("seed", self.seed, "an integer >= 0")
        if self.joint_torque_limit is not None:
            object.__setattr__(
                self, "joint_torque_limit", positive("joint_torque_limit", self.joint_torque_limit)
            )
        for name in ("base_torque_limit", "max_penetration", "state_bound", "quaternion_tolerance"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        object.__setattr__(self, "sensors", tuple(self.sensors))
        object.__setattr__(self, "disturbances", tuple(self.disturbances))
        links = [s.link for s in self.sensors]
        if len(set(links)) != len(links):
            raise InvalidParameterError("sensors.link", links, "one sensor per link")

    @property
    def steps_per_control(self) -> int:
        """Physics steps per control period."""
        return round(self.dt_ctrl / self.physics_step)

    @property
    def steps_per_log(self) -> int:
        """Physics steps per log sample."""
        return round(self.log_dt / self.physics_step)

    @property
    def physics_step(self) -> float:
        """dt_sim as a float [s] (never None after construction)."""
        return float(self.dt_sim if self.dt_sim is not None else default_physics_step(self.dt_ctrl))
