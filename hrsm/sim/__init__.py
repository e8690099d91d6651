"""Simulation: the closed-loop simulator, its integrator, configuration, interface and logs."""

from hrsm.interface import Command, Controller, Measurement
from hrsm.sim.config import (
    Disturbance,
    ForceSensorConfig,
    SimulationConfig,
    default_physics_step,
    hertz_contact_duration,
)
from hrsm.sim.integrator import (
    INTEGRATORS,
    ConfigurationRate,
    heun_step,
    integrator_step,
    rk4_step,
    semi_implicit_euler_step,
)
from hrsm.sim.log import LogBuffer, RunRecord, load_run
from hrsm.sim.simulator import RunResult, SimulationDiverged, Simulator

__all__ = [
    "INTEGRATORS",
    "Command",
    "ConfigurationRate",
    "Controller",
    "Disturbance",
    "ForceSensorConfig",
    "LogBuffer",
    "Measurement",
    "RunRecord",
    "RunResult",
    "SimulationConfig",
    "SimulationDiverged",
    "Simulator",
    "default_physics_step",
    "hertz_contact_duration",
    "heun_step",
    "integrator_step",
    "load_run",
    "rk4_step",
    "semi_implicit_euler_step",
]
