"""The numpy form of :meth:`hrsm.control.trajectory.JointVelocityProfile.evaluate` (eq. 36).

Each bump's quintic (s, ṡ, s̈) by :meth:`~hrsm.control.trajectory.QuinticTimeScaling.evaluate`,
stacked as columns and multiplied by the bumps' travel rows.
"""

from __future__ import annotations

import numpy as np

from hrsm.control.trajectory import JointVelocityProfile, QuinticTimeScaling, Reference

__all__ = ["velocity_profile"]


def velocity_profile(profile: JointVelocityProfile, t: float) -> Reference:
    """(q_d [rad], q̇_d [rad/s], q̈_d [rad/s²]) of ``profile`` at t [s], each (n_joints,)."""
    start = np.asarray(profile.start, dtype=float)
    if not profile.bumps:
        return Reference(start.copy(), np.zeros_like(start), np.zeros_like(start))
    scalings = [QuinticTimeScaling(bump.t0, bump.t1) for bump in profile.bumps]
    scaling = np.array([s.evaluate(t) for s in scalings]).T
    q, dq, ddq = scaling @ profile._travel  # type: ignore[attr-defined]
    return Reference(start + q, dq, ddq)
