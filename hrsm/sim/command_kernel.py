"""The held command: one compiled call checks, saturates and holds a controller's torques.

The law in the (Params, Work) shape: :class:`HoldParams` (the saturation limits, the joints'
velocity indices, whether the base is attitude-controlled; built once by the simulator) and
:class:`HoldWork` (the held command as commanded and as applied, and the held generalised
force: views of the simulator's row), with the step :func:`hold_command`. The simulator calls
it once per control tick. Its readable numpy form, with the same signature, is
``tests/reference/command.py`` (``tests/test_kernels_command.py`` holds them equal).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from hrsm.jit import njit

__all__ = ["HoldParams", "HoldWork", "hold_command"]


class HoldParams(NamedTuple):
    """The saturation of a command. Frozen.

    Attributes:
        lower: Lower saturation limits [joint; base] [N m], (n + 3,).
        upper: Upper saturation limits [joint; base] [N m], (n + 3,).
        joint_v: Index in v of each joint, (n,) int.
        attitude: Whether the base is attitude-controlled (its torque applied and flagged).
    """

    lower: np.ndarray
    upper: np.ndarray
    joint_v: np.ndarray
    attitude: bool


class HoldWork(NamedTuple):
    """The held command.

    Attributes:
        commanded: The held command [joint; base] as commanded [N m], (n + 3,).
        applied: The held command [joint; base] saturated [N m], (n + 3,).
        tau: The held generalised force (nv,): zero but for the joints' entries and, for an
            attitude base, the base's first three.
    """

    commanded: np.ndarray
    applied: np.ndarray
    tau: np.ndarray


@njit(cache=True)
def hold_command(params, work, joint: np.ndarray, base: np.ndarray) -> int:
    """Check, saturate and hold one command into ``work``.

    Args:
        params: :class:`HoldParams` (or its struct).
        work: :class:`HoldWork` (or its struct).
        joint: Commanded joint torques Γ_M [N m], (n,).
        base: Commanded base torque U_b [N m], (3,).

    Returns:
        -1 when a torque is NaN or infinite (nothing is written), else 1 when a torque the
        arm applies was saturated (the base's only for an attitude base), else 0.
    """
    lower, upper, attitude = params.lower, params.upper, params.attitude
    commanded, applied, tau = work.commanded, work.applied, work.tau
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
    joint_v = params.joint_v
    for i in range(n):
        tau[joint_v[i]] = applied[i]
    if attitude:
        for i in range(3):
            tau[i] = applied[n + i]
    return 1 if saturated else 0
