"""The compiled integrator kernels equal their numpy references (1e-12, seeded states).

:mod:`hrsm.sim.stage_kernel` against ``tests/reference/integrator.py``: each kernel on a copy
of the same :class:`Rk4Work`, every output compared.
"""

from __future__ import annotations

import numpy as np
import numpy.testing as npt
import pinocchio as pin
import pytest

from hrsm.jit import as_struct
from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.sim import stage_kernel
from hrsm.sim.integrator import ConfigurationRate, rk4_step
from tests.reference import integrator as reference

TOLERANCE = 1e-12


def _world() -> World:
    """Attitude base (spherical joint) and a free object (free-flyer): every joint kind."""
    robot = Robot.paper(2, "attitude")
    cylinder = Cylinder("object", 0.2, 0.8, center=(-0.27, 0.6 + 0.2 * 19.5, 0.0))
    return World(robot, free_object=FreeObject(cylinder, mass=100.0))


def _seeded(world: World, seed: int):
    """A state with quaternions off unit by O(dt) (an RK4 stage's) and a filled work."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)
    q = pin.randomConfiguration(world.model, -np.ones(world.nq), np.ones(world.nq))
    q = q + rng.normal(scale=1e-3, size=world.nq)
    v = rng.normal(size=world.nv)
    work = stage_kernel.rk4_work(world.nq, world.nv)
    for array in work:
        array[...] = rng.normal(size=array.shape)
    return q, v, work


def _copy(work: stage_kernel.Rk4Work) -> stage_kernel.Rk4Work:
    return stage_kernel.Rk4Work(*(array.copy() for array in work))


# name: call(module, params, work, the work's NamedTuple, q, v) -> returned value
CASES = {
    "configuration_rate": lambda m, p, w, t, q, v: m.configuration_rate(p, w, q, v, t.dq[1]),
    "normalise": lambda m, p, w, t, q, v: m.normalise(p, q),
    "rk4_stage_1": lambda m, p, w, t, q, v: m.rk4_stage(p, w, q, v, 1, 0.025),
    "rk4_stage_3": lambda m, p, w, t, q, v: m.rk4_stage(p, w, q, v, 3, 0.05),
    "rk4_combine": lambda m, p, w, t, q, v: m.rk4_combine(p, w, q, v, 0.05),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_equals_reference(case: str, seed: int) -> None:
    world = _world()
    params = ConfigurationRate(world.model).params
    assert [len(t) for t in params[1:3]] == [1, 1], "one spherical and one free-flyer joint"
    q, v, work = _seeded(world, seed)
    outputs = []
    for module, struct in ((stage_kernel, as_struct), (reference, None)):
        w, q_copy, v_copy = _copy(work), q.copy(), v.copy()
        if struct is None:
            value = CASES[case](module, params, w, w, q_copy, v_copy)
        else:
            value = CASES[case](module, struct(params), struct(w), w, q_copy, v_copy)
        outputs.append((value, w, q_copy, v_copy))
    (value, w, q_k, v_k), (expected, w_r, q_r, v_r) = outputs
    if expected is not None:
        assert abs(value - expected) <= TOLERANCE
    for name, actual, wanted in zip(w._fields, w, w_r, strict=True):
        if name != "rotation":  # the kernel's scratch
            npt.assert_allclose(actual, wanted, rtol=0, atol=TOLERANCE, err_msg=f"{case}: {name}")
    npt.assert_allclose(q_k, q_r, rtol=0, atol=TOLERANCE, err_msg=f"{case}: q")
    npt.assert_allclose(v_k, v_r, rtol=0, atol=TOLERANCE, err_msg=f"{case}: v")


@pytest.mark.parametrize("seed", [0, 1])
def test_rk4_step_equals_the_reference_step(seed: int) -> None:
    """:func:`hrsm.sim.rk4_step` (the kernels in sequence) against the numpy step."""
    world = _world()
    rate = ConfigurationRate(world.model)
    model, data = world.model, world.model.createData()
    tau = np.linspace(-1.0, 1.0, world.nv)

    def acceleration(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        return pin.aba(model, data, q, v, tau)

    pin.seed(seed)
    q = pin.randomConfiguration(world.model, -np.ones(world.nq), np.ones(world.nq))
    v = np.random.default_rng(seed).normal(size=world.nv)
    dt = 0.05  # long enough that RK4 moves the quaternions off unit measurably
    q_actual, v_actual = rk4_step(rate, q, v, acceleration, dt, normalise=False)
    error = rate.quaternion_norm_error(q_actual)
    q_expected, v_expected = q.copy(), v.copy()
    work = stage_kernel.rk4_work(world.nq, world.nv)
    error_expected = reference.rk4_step(rate.params, work, q_expected, v_expected, acceleration, dt)
    assert error > 0.0, "RK4 leaves the quaternions slightly off unit before renormalising"
    assert abs(error - error_expected) <= TOLERANCE
    rate.normalise(q_actual)
    npt.assert_allclose(q_actual, q_expected, rtol=0, atol=TOLERANCE, err_msg="q")
    npt.assert_allclose(v_actual, v_expected, rtol=0, atol=TOLERANCE, err_msg="v")
