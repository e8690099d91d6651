"""The planned joint motion of a scenario (``[reference]``)."""

from __future__ import annotations

import math

import numpy as np

from hrsm.control import JointVelocityProfile, VelocityBump
from hrsm.scenarios.context import BuildContext
from hrsm.scenarios.schema import BumpSection, ReferenceSection

__all__ = ["build_joint_motion"]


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
