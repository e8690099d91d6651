"""The held command in numpy: the readable form of :func:`hrsm.sim.command_kernel.hold_command`."""

from __future__ import annotations

import numpy as np


def hold_command(params, work, joint: np.ndarray, base: np.ndarray) -> int:
    """:func:`hrsm.sim.command_kernel.hold_command`, same signature, in numpy."""
    if not (np.all(np.isfinite(joint)) and np.all(np.isfinite(base))):
        return -1
    n = len(joint)
    work.commanded[:n], work.commanded[n:] = joint, base
    np.clip(work.commanded, params.lower, params.upper, out=work.applied)
    saturated = bool(np.any(np.abs(joint) > params.upper[:n]))
    saturated |= bool(params.attitude and np.any(np.abs(base) > params.upper[n:]))
    work.tau[:] = 0.0
    work.tau[params.joint_v] = work.applied[:n]
    if params.attitude:
        work.tau[:3] = work.applied[n:]
    return int(saturated)
