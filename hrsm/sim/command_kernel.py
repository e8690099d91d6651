"""The held command: one compiled call checks, saturates and holds a controller's torques.

The simulator calls :func:`hold_command` once per control tick in place of a dozen small numpy
calls (two finiteness reductions, the copies, ``maximum``/``minimum``, the saturation flag and
the writes into the held generalised force), each a few µs when the physics step has just
evicted the caches. The reference it must equal, bit for bit, is
:func:`hold_command_reference` (``tests/test_sim.py``).
"""

from __future__ import annotations

import numpy as np

from hrsm.jit import njit

__all__ = ["hold_command", "hold_command_reference"]


@njit(cache=True)
def hold_command(
    joint: np.ndarray,
    base: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    commanded: np.ndarray,
    applied: np.ndarray,
    tau: np.ndarray,
    joint_v: np.ndarray,
    attitude: bool,
) -> int:
    """Check, saturate and hold one command.

    Args:
        joint: Commanded joint torques Γ_M [N m], (n,).
        base: Commanded base torque U_b [N m], (3,).
        lower: Lower saturation limits [joint; base] [N m], (n + 3,).
        upper: Upper saturation limits [joint; base] [N m], (n + 3,).
        commanded: Output, the held command [joint; base] as commanded, (n + 3,).
        applied: Output, the held command [joint; base] saturated, (n + 3,).
        tau: Output, the held generalised force (nv,): zero but for the joints' entries and,
            for an attitude base, the base's first three.
        joint_v: Index in v of each joint, (n,) int.
        attitude: Whether the base is attitude-controlled (its torque applied and flagged).

    Returns:
        -1 when a torque is NaN or infinite (nothing is written), else 1 when a torque the
        arm applies was saturated (the base's only for an attitude base), else 0.
    """
    n = joint.shape[0]
    for i in range(n):
        if not np.isfinite(joint[i]):
            return -1
    for i in range(3):
        if not np.isfinite(base[i]):
            return -1
    saturated = False
    for i in range(n + 3):
        value = joint[i] if i < n else base[i - n]
        commanded[i] = value
        clipped = min(max(value, lower[i]), upper[i])
        applied[i] = clipped
        if clipped != value and (i < n or attitude):
            saturated = True
    tau[:] = 0.0
    for i in range(n):
        tau[joint_v[i]] = applied[i]
    if attitude:
        for i in range(3):
            tau[i] = applied[n + i]
    return 1 if saturated else 0


def hold_command_reference(
    joint: np.ndarray,
    base: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    commanded: np.ndarray,
    applied: np.ndarray,
    tau: np.ndarray,
    joint_v: np.ndarray,
    attitude: bool,
) -> int:
    """:func:`hold_command` in numpy: the obvious form it is tested against."""
    if not (np.all(np.isfinite(joint)) and np.all(np.isfinite(base))):
        return -1
    n = len(joint)
    commanded[:n], commanded[n:] = joint, base
    np.clip(commanded, lower, upper, out=applied)
    saturated = bool(np.any(np.abs(joint) > upper[:n]))
    saturated |= bool(attitude and np.any(np.abs(base) > upper[n:]))
    tau[:] = 0.0
    tau[joint_v] = applied[:n]
    if attitude:
        tau[:3] = applied[n:]
    return int(saturated)
