"""The references of a scenario: the planned joint motion and the force schedules F_d(t)."""

from __future__ import annotations

import math

import numpy as np

from hrsm.control import ForceSchedule, JointVelocityProfile, VelocityBump
from hrsm.scenarios.context import BuildContext
from hrsm.scenarios.schema import BumpSection, ForceSection, ReferenceSection

__all__ = ["build_joint_motion", "force_schedule"]


def force_schedule(section: ForceSection | list[list[float]]) -> ForceSchedule:
    """F_d(t) from ``[[t_start, F_d], ...]``: zero before the first start time (if > 0)."""
    pairs = section if isinstance(section, list) else section.schedule
    times = [float(t) for t, _ in pairs]
    values = [float(f) for _, f in pairs]
    if times[0] <= 0.0:
        return ForceSchedule(tuple(times[1:]), tuple(values[1:]), initial=values[0])
    return ForceSchedule(tuple(times), tuple(values), initial=0.0)


def _bump(context: BuildContext, key: str, bump: BumpSection) -> VelocityBump:
    """One ``[[reference.bumps]]`` entry (degrees in the file, radians here)."""
    delta = (
        [math.radians(d) for d in bump.displacement_deg]
        if isinstance(bump.displacement_deg, list)
        else math.radians(bump.displacement_deg)
    )
    with context.key(key):
        return VelocityBump.displacement(bump.t0, bump.t1, tuple(bump.joints), delta)


def build_joint_motion(
    context: BuildContext, section: ReferenceSection, initial_angles: np.ndarray
) -> JointVelocityProfile:
    """The planned motion of ``[reference]``: its bumps added to the initial angles [rad]."""
    bumps = tuple(
        _bump(context, f"reference.bumps[{i}]", bump) for i, bump in enumerate(section.bumps)
    )
    with context.key("reference"):
        return JointVelocityProfile(initial_angles.copy(), bumps)
