"""The compiled contact kernel equals the Python/numpy references (1e-12, seeded states)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import numpy.testing as npt
import pinocchio as pin
import pytest

from hrsm.contact import (
    ContactGeometry,
    ContactKind,
    ContactModel,
    capsule_capsule_distance,
    capsule_cylinder_side_distance,
    hertz_stiffness,
)
from hrsm.contact.kernel import capsule_distance_kernel, numba_cache_dir
from hrsm.errors import InvalidParameterError
from tests.reference.contact import (
    detect_contacts,
    flores_normal_force,
    generalized_contact_force,
    stribeck_friction_force,
)
from tests.test_contact_world import SCENES

TOLERANCE = 1e-12


def _reference(model: ContactModel, nearby: tuple):
    """The evaluation rebuilt from the Python reference path and the array laws.

    From the same coal distances (``nearby``, at the state of the last evaluation): coal's
    GJK/EPA is warm-started, so a repeated query may differ at its tolerance (1e-9 m).
    """
    geometry = model.geometry
    memory = model.memory
    contacts = detect_contacts(
        geometry, nearby, memory.normals, model.friction_regularisation_velocity
    )
    forces, normal_forces, stiffness, speeds = [], [], [], []
    for contact in contacts:
        pair = contact.pair
        material = model.self_material if pair.kind is ContactKind.LINK_LINK else model.material
        face = geometry.cylinder_face_contact(pair, contact.point_other_world)
        K = hertz_stiffness(material, pair.link_radius, math.inf if face else pair.other_radius)
        speed = memory.impact_speeds.get(
            pair.index, max(contact.depth_rate, model.impact_speed_floor)
        )
        f_n = float(
            flores_normal_force(
                K,
                contact.depth,
                contact.depth_rate,
                speed,
                material.restitution,
                material.force_exponent,
                model.impact_speed_floor,
            )
        )
        f_t = stribeck_friction_force(
            contact.tangential_velocity_world, f_n, material, model.friction_regularisation_velocity
        )
        forces.append(f_n * contact.normal_world + f_t)
        normal_forces.append(f_n)
        stiffness.append(K)
        speeds.append(speed)
    generalized = generalized_contact_force(
        model.world.model,
        geometry.data,  # forward kinematics fresh at q
        contacts,
        np.array(forces).reshape(-1, 3),
        model.world.object_joint_id,
    )
    return contacts, np.array(normal_forces), np.array(stiffness), np.array(speeds), generalized


def _close(actual: np.ndarray, expected: np.ndarray, what: str) -> None:
    scale = max(1.0, float(np.max(np.abs(expected), initial=0.0)))
    npt.assert_allclose(actual, expected, rtol=0.0, atol=TOLERANCE * scale, err_msg=what)


@pytest.mark.parametrize("scene", sorted(SCENES))
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_equals_the_reference_path(scene: str, seed: int) -> None:
    world, q = SCENES[scene]()
    model = ContactModel(world)
    rng = np.random.default_rng(seed)
    model.commit(model.evaluate(q, rng.normal(scale=0.1, size=world.nv)).memory)
    v = rng.normal(scale=0.1, size=world.nv)
    evaluation = model.evaluate(q, v)
    # reading the memory of an evaluation of a touching state: some pairs remembered
    assert evaluation.contacts, f"{scene}: the scene should touch"
    contacts, f_n, K, speeds, generalized = _reference(model, evaluation.nearby)
    assert [c.pair for c in evaluation.contacts] == [c.pair for c in contacts]
    for mine, theirs in zip(evaluation.contacts, contacts, strict=True):
        for name in ("point_world", "normal_world", "tangential_velocity_world"):
            _close(getattr(mine, name), getattr(theirs, name), f"{scene}: contact {name}")
        _close(np.array(mine.depth_rate), np.array(theirs.depth_rate), f"{scene}: δ̇")
        assert mine.sticking == theirs.sticking
    _close(evaluation.normal_forces, f_n, f"{scene}: Flores f_n")
    _close(evaluation.stiffness, K, f"{scene}: Hertz K")
    _close(evaluation.impact_speeds, speeds, f"{scene}: δ̇⁽⁻⁾")
    _close(evaluation.generalized_force, generalized.generalized_force, f"{scene}: τ_c")
    _close(evaluation.object_force_world, generalized.object_force_world, f"{scene}: object F")
    _close(evaluation.object_moment_world, generalized.object_moment_world, f"{scene}: object M")


def _segments(rng: np.random.Generator, n: int) -> np.ndarray:
    """Random segment pairs (n, 4, 3) with parallel cases mixed in (axes: positive length)."""
    points = rng.normal(size=(n, 4, 3))
    points[::7, 3] = points[::7, 2] + 2.0 * (points[::7, 1] - points[::7, 0])  # parallel
    return points


def test_closed_form_kernel_equals_the_array_reference() -> None:
    rng = np.random.default_rng(21)
    points = _segments(rng, 500)
    a1, a2, b1, b2 = (points[:, k] for k in range(4))
    radius_a, radius_b = 0.05, 0.3
    capsules = capsule_capsule_distance(a1, a2, radius_a, b1, b2, radius_b)
    sides = capsule_cylinder_side_distance(a1, a2, radius_a, b1, b2, radius_b)
    surface = np.empty(10)
    for k in range(len(points)):
        for cylinder, reference in ((False, capsules), (True, sides)):
            valid = capsule_distance_kernel(
                a1[k], a2[k], radius_a, b1[k], b2[k], radius_b, cylinder, surface
            )
            # the kernel's side form is stricter: the capsule within the end-face planes
            assert valid == reference.valid[k] if not cylinder else not valid or reference.valid[k]
            if valid:
                npt.assert_allclose(surface[0], reference.distance[k], rtol=0, atol=TOLERANCE)
                npt.assert_allclose(surface[1:4], reference.point_a[k], rtol=0, atol=TOLERANCE)
                npt.assert_allclose(surface[4:7], reference.point_b[k], rtol=0, atol=TOLERANCE)
                npt.assert_allclose(surface[7:], reference.normal[k], rtol=0, atol=TOLERANCE)


def test_closed_form_kernel_hands_intersecting_axes_back() -> None:
    """Where the axes meet the normal is undefined: the kernel says the closed form fails."""
    a1, a2 = np.zeros(3), np.array([1.0, 0.0, 0.0])
    b1, b2 = np.array([0.5, 0.0, 0.0]), np.array([0.5, 1.0, 0.0])
    out = np.empty(10)
    for cylinder in (False, True):
        assert not capsule_distance_kernel(a1, a2, 0.05, b1, b2, 0.1, cylinder, out)
    # and a capsule beyond a cylinder's end face, or poking into it, is not the side's
    assert not capsule_distance_kernel(
        np.array([0.0, 2.0, 0.0]), np.array([1.0, 2.0, 0.0]), 0.05, b1, b2, 0.1, True, out
    )
    poking = np.array([0.55, 0.99, 0.0]), np.array([0.55, 1.5, 0.0])  # 1 cm into the face
    assert not capsule_distance_kernel(*poking[:1], poking[1], 0.05, b1, b2, 0.1, True, out)
    # while one lying along the side, within the faces' planes, is
    side = np.array([0.7, 0.2, 0.0]), np.array([0.7, 0.8, 0.0])
    assert capsule_distance_kernel(side[0], side[1], 0.05, b1, b2, 0.1, True, out)
    npt.assert_allclose(out[0], 0.2 - 0.15, rtol=0, atol=1e-15)


def test_numba_cache_folder_for_read_only_installs(tmp_path: Path) -> None:
    package = tmp_path / "site-packages" / "hrsm" / "contact"
    writable_dirs: set[Path] = set()

    def writable(folder: Path) -> bool:
        return folder in writable_dirs

    home = tmp_path / "cache"
    environ = {"XDG_CACHE_HOME": str(home)}
    # the user chose: numba's own setting stands
    assert numba_cache_dir(package, {"NUMBA_CACHE_DIR": "/x"}, writable) is None
    # a writable install: numba caches next to the module
    writable_dirs.add(package / "__pycache__")
    assert numba_cache_dir(package, environ, writable) is None
    # read-only install: the user cache folder, else a per-user temporary folder
    writable_dirs.clear()
    writable_dirs.add(home / "hrsm" / "numba")
    assert numba_cache_dir(package, environ, writable) == home / "hrsm" / "numba"
    writable_dirs.clear()
    fallback = numba_cache_dir(package, environ, writable)
    assert fallback is not None and fallback.name.startswith("hrsm-numba-")


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_narrow_phases_agree_with_coal(scene: str) -> None:
    """The compiled closed form finds coal's pairs, distances to coal's EPA tolerance."""
    world, q = SCENES[scene]()
    v = np.random.default_rng(5).normal(scale=0.05, size=world.nv)
    reference = ContactModel(world, narrow_phase="coal").evaluate(q, v)
    for narrow_phase in ("closed_form_capsules", "closed_form"):
        evaluation = ContactModel(world, narrow_phase=narrow_phase).evaluate(q, v)
        assert [p.pair for p in evaluation.nearby] == [p.pair for p in reference.nearby]
        npt.assert_allclose(
            [p.distance for p in evaluation.nearby],
            [p.distance for p in reference.nearby],
            rtol=0,
            atol=1e-9,  # DISTANCE_TOLERANCE
            err_msg=f"{scene}, {narrow_phase}: distances",
        )
        scale = np.abs(reference.generalized_force).max()
        npt.assert_allclose(
            evaluation.generalized_force,
            reference.generalized_force,
            rtol=0,
            atol=1e-6 * scale,
            err_msg=f"{scene}, {narrow_phase}: τ_c",
        )


def test_unknown_narrow_phase_is_named() -> None:
    world, _ = SCENES["wrap"]()
    with pytest.raises(InvalidParameterError, match="narrow_phase"):
        ContactModel(world, narrow_phase="gjk")


@pytest.mark.parametrize("scene", sorted(SCENES))
def test_compiled_placements_equal_pinocchio(scene: str) -> None:
    """The narrow phase's forward kinematics is Pinocchio's (revolute, spherical, free)."""
    world, _ = SCENES[scene]()
    geometry = ContactGeometry(world)
    pin.seed(3)
    data = world.model.createData()
    for _ in range(5):
        q = pin.randomConfiguration(world.model, -np.ones(world.nq) * 3.0, np.ones(world.nq) * 3.0)
        geometry.update(q)
        geometry.near_pairs()  # runs the compiled placements
        pin.forwardKinematics(world.model, data, q)
        for joint in range(world.model.njoints):
            npt.assert_allclose(
                geometry._near_work.rotation[joint],
                data.oMi[joint].rotation,
                rtol=0,
                atol=TOLERANCE,
            )
            npt.assert_allclose(
                geometry._near_work.translation[joint],
                data.oMi[joint].translation,
                rtol=0,
                atol=TOLERANCE,
            )
