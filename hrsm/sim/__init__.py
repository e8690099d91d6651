"""Simulation: integrators (and, with the [sim] issue, the closed-loop simulator)."""

from hrsm.sim.integrator import ConfigurationRate, rk4_step

__all__ = ["ConfigurationRate", "rk4_step"]
