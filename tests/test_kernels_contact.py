"""The compiled contact kernels equal their numpy references (1e-12, seeded states).

:mod:`hrsm.contact.kernel` against ``tests/reference/contact.py``: each kernel runs on a copy
of the same :class:`ContactWork` (a scene's state with a committed memory, the contact
step's outputs filled in), the reference on another; every work array is compared.
"""

from __future__ import annotations

import numpy as np
import numpy.testing as npt
import pytest

from hrsm.contact import ContactModel
from hrsm.contact import kernel as compiled
from hrsm.jit import as_struct
from tests.reference import contact as reference
from tests.test_contact_world import SCENES

TOLERANCE = 1e-12


def _seeded(scene: str, seed: int):
    """A scene's model, state (q, v) and a work holding the compiled step's outputs."""
    world, q = SCENES[scene]()
    model = ContactModel(world)
    rng = np.random.default_rng(seed)
    model.commit(model.evaluate(q, rng.normal(scale=0.1, size=world.nv)).memory)
    v = rng.normal(scale=0.1, size=world.nv)
    model._stored_speeds(model.memory)
    work = compiled.ContactWork(*(array.copy() for array in model.work))
    n = compiled.contact_step(as_struct(model.params), as_struct(work), q, v)
    assert n > 0, f"{scene}: the scene should touch"
    return model.params, work, q, v


# name: call(module, params, work, the work's NamedTuple, q, v) -> returned value
CASES = {
    "placements": lambda m, p, w, t, q, v: m.placements(p, w, q),
    "joint_jacobian": lambda m, p, w, t, q, v: m.joint_jacobian(p, w),
    "narrow_phase": lambda m, p, w, t, q, v: m.narrow_phase(p, w),
    "contact_forces": lambda m, p, w, t, q, v: m.contact_forces(
        p, w, int(t.near_count[0]), t.jacobian, v
    ),
    "contact_step": lambda m, p, w, t, q, v: m.contact_step(p, w, q, v),
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("seed", [0, 1])
def test_kernel_equals_reference(case: str, scene: str, seed: int) -> None:
    params, work, q, v = _seeded(scene, seed)
    work.fixed[:] = False
    outputs = []
    for module, struct in ((compiled, as_struct), (reference, None)):
        w = compiled.ContactWork(*(array.copy() for array in work))
        if struct is None:
            value = CASES[case](module, params, w, w, q.copy(), v.copy())
        else:
            value = CASES[case](module, struct(params), struct(w), w, q.copy(), v.copy())
        outputs.append((value, w))
    (value, actual), (expected, wanted) = outputs
    assert value == expected, f"{case}: returned {value}, the reference {expected}"
    for name, mine, theirs in zip(actual._fields, actual, wanted, strict=True):
        scale = max(1.0, float(np.max(np.abs(theirs), initial=0.0)))
        npt.assert_allclose(
            mine, theirs, rtol=0, atol=TOLERANCE * scale, err_msg=f"{scene}/{case}: {name}"
        )
