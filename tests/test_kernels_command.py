"""The compiled held command equals its numpy reference (tests/reference/command.py), exactly."""

from __future__ import annotations

import numpy as np
import pytest

from hrsm.jit import as_struct
from hrsm.sim.command_kernel import HoldParams, HoldWork, hold_command
from tests.reference import command as reference


@pytest.mark.parametrize("attitude", [False, True])
def test_the_held_command_equals_its_numpy_reference_exactly(attitude: bool) -> None:
    rng = np.random.default_rng(3)
    n, nv = 24, 34
    upper = np.concatenate([np.full(n, 100.0), np.full(3, 20.0)])
    upper[5] = np.inf  # an unlimited joint
    joint_v = np.arange(n, dtype=np.int64) + (3 if attitude else 0)
    params = HoldParams(-upper, upper, joint_v, attitude)
    for scale in (1.0, 50.0, 200.0):
        joint = scale * rng.standard_normal(n)
        base = scale * rng.standard_normal(3)
        joint[7] = 100.0  # exactly at the limit: not saturated
        outputs = []
        for step, as_argument in ((hold_command, as_struct), (reference.hold_command, None)):
            work = HoldWork(np.zeros(n + 3), np.zeros(n + 3), np.full(nv, 7.0))
            if as_argument is None:
                status = step(params, work, joint, base)
            else:
                status = step(as_argument(params), as_argument(work), joint, base)
            outputs.append((status, work))
        (status, kernel), (expected, wanted) = outputs
        assert status == expected
        for actual, value in zip(kernel, wanted, strict=True):
            np.testing.assert_array_equal(actual, value)
    assert status == 1  # 200 N m commands saturate
    np.testing.assert_array_equal(kernel.tau[joint_v], kernel.applied[:n])
    np.testing.assert_array_equal(
        kernel.tau[:3], kernel.applied[n:] if attitude else kernel.applied[:3]
    )
    joint[3] = np.nan
    work = HoldWork(np.zeros(n + 3), np.zeros(n + 3), np.zeros(nv))
    assert hold_command(as_struct(params), as_struct(work), joint, base) == -1
    assert not any(buffer.any() for buffer in work)  # nothing written
