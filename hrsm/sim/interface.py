"""The controller contract, re-exported from :mod:`hrsm.interface` (its home, below sim)."""

from hrsm.interface import Command, Controller, Measurement

__all__ = ["Command", "Controller", "Measurement"]
