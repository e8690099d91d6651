"""The compiled RK4 stage's contact forces equal the full evaluation (1e-12, seeded states).

:meth:`hrsm.contact.ContactModel.stage_forces`, :meth:`ContactModel.evaluate_lean` and
:func:`hrsm.contact.kernel.joint_jacobian` against :meth:`ContactModel.evaluate` and
Pinocchio's ``data.J``.
"""

from __future__ import annotations

import numpy as np
import numpy.testing as npt
import pinocchio as pin
import pytest

from hrsm.contact import ContactModel
from hrsm.contact.kernel import joint_jacobian, placements
from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from tests.test_contact_world import SCENES

TOLERANCE = 1e-12


def _world() -> World:
    """Attitude base (spherical joint) and a free object (free-flyer): every joint kind."""
    robot = Robot.paper(2, "attitude")
    cylinder = Cylinder("object", 0.2, 0.8, center=(-0.27, 0.6 + 0.2 * 19.5, 0.0))
    return World(robot, free_object=FreeObject(cylinder, mass=100.0))


def _state(world: World, rng: np.random.Generator, unit: bool = True) -> tuple:
    q = pin.randomConfiguration(world.model, -np.ones(world.nq), np.ones(world.nq))
    if not unit:  # an RK4 stage state: quaternions off unit by O(dt)
        q = q + rng.normal(scale=1e-3, size=world.nq)
    return q, rng.normal(size=world.nv)


@pytest.mark.parametrize("seed", [0, 1])
def test_compiled_jacobian_equals_pinocchio(seed: int) -> None:
    world = _world()
    model, data = world.model, world.model.createData()
    q, _ = _state(world, np.random.default_rng(seed))
    pin.computeJointJacobians(model, data, q)
    contact = ContactModel(world)
    work = contact.work._replace(jacobian=np.full((6, model.nv), np.nan))
    placements(contact.params, work, q)
    joint_jacobian(contact.params, work)
    jacobian = work.jacobian
    npt.assert_allclose(jacobian, data.J, rtol=0, atol=TOLERANCE)


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_stage_forces_equal_the_evaluation(scene: str, seed: int) -> None:
    """The lean per-stage forces are evaluate()'s, read from the same committed memory."""
    world, q = SCENES[scene]()
    model = ContactModel(world)
    rng = np.random.default_rng(seed)
    model.commit(model.evaluate(q, rng.normal(scale=0.1, size=world.nv)).memory)
    v = rng.normal(scale=0.1, size=world.nv)
    tau, object_force = (array.copy() for array in model.stage_forces(q, v))
    normal_forces = model.stage_normal_forces.copy()
    evaluation = model.evaluate(q, v)
    assert evaluation.contacts, f"{scene}: the scene should touch"
    assert np.abs(tau).max() > 0.0
    scale = max(1.0, float(np.abs(evaluation.generalized_force).max()))
    npt.assert_allclose(
        tau, evaluation.generalized_force, rtol=0, atol=TOLERANCE * scale, err_msg="τ_c"
    )
    npt.assert_allclose(object_force, evaluation.object_force_world, rtol=0, atol=TOLERANCE * scale)
    npt.assert_allclose(
        normal_forces, evaluation.normal_forces, rtol=0, atol=TOLERANCE * scale, err_msg="f_n"
    )


def test_stage_forces_hand_invalid_states_to_evaluate() -> None:
    """A non-finite pose raises what evaluate raises (the simulator's divergence stop)."""
    world, q = SCENES["wrap"]()
    model = ContactModel(world)
    q = q.copy()
    q[3] = np.nan
    with pytest.raises(Exception) as stage_error:
        model.stage_forces(q, np.zeros(world.nv))
    with pytest.raises(Exception) as evaluate_error:
        model.evaluate(q, np.zeros(world.nv))
    assert type(stage_error.value) is type(evaluate_error.value)
    assert str(stage_error.value) == str(evaluate_error.value)


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("seed", [0, 1])
def test_lean_evaluation_equals_the_evaluation(scene: str, seed: int) -> None:
    """evaluate_lean (one compiled call, the simulator's state evaluation) is evaluate's."""
    world, q = SCENES[scene]()
    model = ContactModel(world)
    rng = np.random.default_rng(seed)
    model.commit(model.evaluate(q, rng.normal(scale=0.1, size=world.nv)).memory)
    v = rng.normal(scale=0.1, size=world.nv)
    lean = model.evaluate_lean(q, v)
    full = model.evaluate(q, v)
    assert full.contacts, f"{scene}: the scene should touch"
    assert [c.pair for c in lean.contacts] == [c.pair for c in full.contacts]
    assert [d.pair for d in lean.nearby] == [d.pair for d in full.nearby]
    assert lean.memory.pairs == full.memory.pairs
    scale = max(1.0, float(np.abs(full.forces_world).max()))
    for name in (
        "stiffness",
        "impact_speeds",
        "normal_forces",
        "friction_forces",
        "forces_world",
        "generalized_force",
        "object_force_world",
        "object_moment_world",
    ):
        npt.assert_allclose(
            getattr(lean, name), getattr(full, name), rtol=0, atol=TOLERANCE * scale, err_msg=name
        )
    for mine, theirs in zip(lean.contacts, full.contacts, strict=True):
        for name in ("point_world", "normal_world", "tangential_velocity_world"):
            npt.assert_allclose(
                getattr(mine, name), getattr(theirs, name), rtol=0, atol=TOLERANCE, err_msg=name
            )
        assert abs(mine.depth - theirs.depth) <= TOLERANCE
    assert abs(lean.max_depth - full.max_depth) <= TOLERANCE
