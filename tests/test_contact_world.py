"""Contact detection, relative velocities, generalised forces and memory on real worlds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import numpy.testing as npt
import pinocchio as pin
import pytest

from hrsm.contact import (
    IMPACT_SPEED_FLOOR,
    ContactGeometry,
    ContactKind,
    ContactMemory,
    ContactModel,
    capsule_cylinder_side_distance,
    contact_normal,
    hertz_stiffness,
    link_normal_force,
)
from hrsm.errors import GeometryError, InvalidParameterError, InvalidStateError
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.params import chain_arm
from tests.reference.contact import (
    detect_contacts,
    flores_normal_force,
    generalized_contact_force,
    point_jacobian_world,
    stribeck_friction_force,
)

LINK_RADIUS = 0.05


# ------------------------------------------------------------------------------- scenes
def joint_positions(robot: Robot, q: np.ndarray) -> np.ndarray:
    """Joints 1..n and the tip in the world from the robot's own kinematics, (n + 1, 3)."""
    pin.forwardKinematics(robot.model, robot.data, q)
    pin.updateFramePlacements(robot.model, robot.data)
    joints = [robot.model.getJointId(f"joint_{j}") for j in range(1, robot.n_links + 1)]
    points = [robot.data.oMi[j].translation.copy() for j in joints]
    points.append(robot.data.oMf[robot.tip_frame_id].translation.copy())
    return np.array(points)


def cylinder_beside(
    points: np.ndarray,
    link: int,
    inward: np.ndarray,
    axis: np.ndarray,
    radius: float,
    depth: float,
    name: str,
    length: float = 2.0,
) -> Cylinder:
    """A cylinder with the given axis whose side presses ``depth`` into ``link``'s middle."""
    middle = 0.5 * (points[link - 1] + points[link])
    centre = middle + inward * (radius + LINK_RADIUS - depth)
    return Cylinder(name, radius, length, tuple(centre), tuple(axis))


def wrap_directions(points: np.ndarray, link: int) -> tuple[np.ndarray, np.ndarray]:
    """Inward direction of a bent run at ``link`` and the normal of its bending plane."""
    chord = points[link] - points[link - 1]
    chord /= np.linalg.norm(chord)
    plane = np.cross(points[link - 1] - points[link - 2], points[link + 1] - points[link])
    plane /= np.linalg.norm(plane)
    inward = 0.5 * (points[link - 2] + points[link + 1]) - 0.5 * (points[link - 1] + points[link])
    inward -= (inward @ chord) * chord + (inward @ plane) * plane
    return inward / np.linalg.norm(inward), plane


def crossing_directions(points: np.ndarray, link: int) -> tuple[np.ndarray, np.ndarray]:
    """A side direction of a straight link and an axis crossing it at right angles."""
    chord = points[link] - points[link - 1]
    chord /= np.linalg.norm(chord)
    side = np.cross(chord, [0.3, 0.5, 0.8])
    side /= np.linalg.norm(side)
    return side, np.cross(chord, side)


def scene_wrap() -> tuple[World, np.ndarray]:
    """Scenario 1's arm, joints 6-14 bent 0.35 rad around a fixed truss touching links 9-11."""
    robot = Robot.paper(1)
    angles = np.zeros(robot.n_links)
    angles[5:14] = 0.35
    q = robot.configuration(angles)
    points = joint_positions(robot, q)
    inward, plane = wrap_directions(points, 10)
    truss = cylinder_beside(points, 10, inward, plane, 0.5, 2e-3, "truss")
    world = World(robot, [truss])
    return world, world.initial_configuration(q)


def scene_object(seed: int = 0) -> tuple[World, np.ndarray]:
    """Scenario 2 at a random base attitude: the tail wraps a free object, a pillar crosses link 5.

    The object touches links 18-20; the pillar is a fixed obstacle.
    """
    robot = Robot.paper(2)
    rng = np.random.default_rng(seed)
    quaternion = rng.normal(size=4)
    angles = np.zeros(robot.n_links)
    angles[13:] = 0.35
    q = robot.configuration(angles, quaternion / np.linalg.norm(quaternion))
    points = joint_positions(robot, q)
    inward, plane = wrap_directions(points, 19)
    target = cylinder_beside(points, 19, inward, plane, 0.5, 1.5e-3, "object", length=1.0)
    side, axis = crossing_directions(points, 5)
    obstacle = cylinder_beside(points, 5, side, axis, 0.2, 1e-3, "pillar", length=1.0)
    world = World(robot, [obstacle], FreeObject(target, mass=100.0))
    return world, world.initial_configuration(q)


def scene_fold(seed: int = 1) -> tuple[World, np.ndarray]:
    """Scenario 2 folded on itself at joints 15-16, at a random base attitude.

    Links 16-17 press on links 13-14; a free object crosses link 5; no fixed obstacle.
    """
    robot = Robot.paper(2)
    geometry = ContactGeometry(World(robot))
    pair = next(p for p in geometry.pairs if (p.link, p.other_link) == (14, 16))

    def folded(alpha: float, quaternion: np.ndarray) -> np.ndarray:
        angles = np.zeros(robot.n_links)
        angles[14] = angles[15] = alpha
        angles[16] = -1.3
        return robot.configuration(angles, quaternion)

    identity = np.array([0.0, 0.0, 0.0, 1.0])
    low, high = 1.6, 3.0  # pair distance decreases with alpha: bisect for 2 mm
    for _ in range(50):
        middle = 0.5 * (low + high)
        geometry.update(folded(middle, identity))
        if geometry.pair_distance(pair.index).distance > -2e-3:
            low = middle
        else:
            high = middle
    quaternion = np.random.default_rng(seed).normal(size=4)
    q = folded(0.5 * (low + high), quaternion / np.linalg.norm(quaternion))
    points = joint_positions(robot, q)
    side, axis = crossing_directions(points, 5)
    target = cylinder_beside(points, 5, side, axis, 0.3, 1e-3, "object", length=1.0)
    world = World(robot, [], FreeObject(target, mass=100.0))
    return world, world.initial_configuration(q)


SCENES = {"wrap": scene_wrap, "object": scene_object, "fold": scene_fold}


# --------------------------------------------------------------------------- detection
def test_wrapped_arm_contacts_match_closed_form() -> None:
    world, q = scene_wrap()
    model = ContactModel(world)
    evaluation = model.evaluate(q, np.zeros(world.nv))
    contacts = evaluation.contacts
    assert [c.link for c in contacts] == [9, 10, 11], "links 9-11 must touch the truss"
    assert all(c.kind is ContactKind.LINK_OBSTACLE and c.other == "truss" for c in contacts)
    # independent check: eq. (8) on the capsule axes from the robot's joint positions
    points = joint_positions(world.robot, q[: world.arm_nq])
    truss = world.obstacles[0]
    half_axis = 0.5 * truss.length * np.asarray(truss.axis)
    closed = capsule_cylinder_side_distance(
        points[:-1],
        points[1:],
        LINK_RADIUS,
        np.asarray(truss.center) - half_axis,
        np.asarray(truss.center) + half_axis,
        truss.radius,
    )
    assert closed.valid.all()
    touching = np.flatnonzero(closed.distance < 0.0) + 1
    assert touching.tolist() == [c.link for c in contacts], "closed form finds other links"
    for contact in contacts:
        k = contact.link - 1
        assert 0.0 < contact.depth < 5e-3, f"link {contact.link}: depth {contact.depth}"
        assert np.all(np.isfinite(contact.normal_world))
        npt.assert_allclose(np.linalg.norm(contact.normal_world), 1.0, atol=1e-12)
        npt.assert_allclose(contact.depth, -closed.distance[k], atol=1e-7, err_msg="depth")
        npt.assert_allclose(contact.normal_world, closed.normal[k], atol=1e-6, err_msg="normal")
        npt.assert_allclose(contact.point_link_world, closed.point_a[k], atol=1e-4)
        npt.assert_allclose(contact.point_other_world, closed.point_b[k], atol=1e-4)
        npt.assert_allclose(
            contact.point_world,
            0.5 * (contact.point_link_world + contact.point_other_world),
            err_msg="the force acts at the midpoint of the witness points",
        )
        assert contact.sticking, "at rest every contact sticks"
    assert np.all(evaluation.normal_forces > 0.0)
    npt.assert_allclose(evaluation.friction_forces, 0.0, atol=1e-12, err_msg="no slip, no f_t")


def test_broad_phase_keeps_every_pair_within_margin() -> None:
    world, q0 = scene_wrap()
    geometry = ContactGeometry(world)
    rng = np.random.default_rng(5)
    n_nearby = 0
    for _ in range(40):
        q = q0 + rng.normal(scale=0.03, size=q0.shape)
        geometry.update(q)
        nearby = geometry.nearby_pairs()
        reference = geometry.all_distances()
        expected = np.flatnonzero(reference < geometry.margin)
        assert [p.pair.index for p in nearby] == expected.tolist(), "broad phase missed a pair"
        npt.assert_allclose([p.distance for p in nearby], reference[expected], rtol=0, atol=1e-8)
        n_nearby += len(nearby)
    assert n_nearby > 40, "the perturbed wraps must stay near the truss"


def test_parallel_and_coaxial_contacts_have_defined_normals() -> None:
    robot = Robot.paper(1)
    q = robot.neutral()  # straight along +y; link 5's axis is y in [1.4, 1.6] at x = z = 0
    parallel = Cylinder("parallel", 0.3, 0.1, (0.348, 1.5, 0.0), (0.0, 1.0, 0.0))
    coaxial = Cylinder("coaxial", 0.3, 0.08, (0.0, 1.5, 0.0), (0.0, 1.0, 0.0))
    for cylinder, deep in ((parallel, False), (coaxial, True)):
        world = World(robot, [cylinder])
        model = ContactModel(world)
        q_world = world.initial_configuration(q)
        first = model.evaluate(q_world, np.zeros(world.nv))
        assert [c.link for c in first.contacts] == [5], f"{cylinder.name}: only link 5 touches"
        contact = first.contacts[0]
        assert np.all(np.isfinite(contact.normal_world)), f"{cylinder.name}: NaN normal"
        npt.assert_allclose(np.linalg.norm(contact.normal_world), 1.0, atol=1e-12)
        assert abs(contact.normal_world[1]) < 1e-9, "the normal is perpendicular to the link"
        assert np.all(np.isfinite(first.generalized_force))
        if not deep:
            npt.assert_allclose(contact.normal_world, [-1.0, 0.0, 0.0], atol=1e-9)
            npt.assert_allclose(contact.depth, 2e-3, atol=1e-9)
            continue
        assert contact.depth > LINK_RADIUS, "the link's axis is inside the cylinder"
        # with a remembered normal the fallback follows it, whatever coal's EPA says
        remembered = dataclasses.replace(
            first.memory, normals={contact.pair.index: (0.0, 0.6, 0.8)}
        )
        model.commit(remembered)
        for shift in (0.0, 1e-7, -1e-7):
            nudged = q_world.copy()
            nudged[2] += shift
            again = model.evaluate(nudged, np.zeros(world.nv))
            npt.assert_allclose(
                again.contacts[0].normal_world,
                [0.0, 0.0, 1.0],
                atol=1e-6,
                err_msg="coaxial fallback: the remembered normal, projected off the axis",
            )


def test_degenerate_normal_falls_back_perpendicular_to_the_link() -> None:
    world, q = scene_wrap()
    geometry = ContactGeometry(world)
    geometry.update(q)
    found = geometry.nearby_pairs()[1]
    broken = dataclasses.replace(found, normal_world=np.zeros(3), distance=-0.2)
    axis = geometry.geometry_data.oMg[found.pair.link_geometry_id].rotation[:, 2]
    for previous in (None, (0.0, 0.0, 1.0), tuple(axis)):
        normal = contact_normal(geometry, broken, previous)
        npt.assert_allclose(np.linalg.norm(normal), 1.0, atol=1e-12, err_msg=f"{previous}")
        assert abs(normal @ axis) < 1e-9, "fallback normals are perpendicular to the link"
    npt.assert_allclose(contact_normal(geometry, broken, (0.0, 0.0, 1.0)), [0, 0, 1], atol=1e-9)


def test_bad_states_raise_named_errors() -> None:
    world, q = scene_object()
    model = ContactModel(world)
    v = np.zeros(world.nv)
    bad = q.copy()
    bad[6] = np.nan
    with pytest.raises(GeometryError, match="q"):
        model.evaluate(bad, v)
    unnormalised = q.copy()
    unnormalised[:4] *= 2.0
    with pytest.raises(GeometryError, match="quaternion"):
        model.evaluate(unnormalised, v)
    with pytest.raises(GeometryError, match="shape"):
        model.evaluate(q[:-1], v)
    with pytest.raises(InvalidStateError, match="v"):
        model.evaluate(q, np.full(world.nv, np.inf))
    with pytest.raises(InvalidParameterError, match="margin"):
        ContactModel(world, margin=0.0)
    with pytest.raises(InvalidParameterError, match="impact_speed_floor"):
        ContactModel(world, impact_speed_floor=-1.0)
    with pytest.raises(InvalidParameterError, match="radius"):
        Cylinder("thin", 0.0, 1.0)
    geometry = ContactGeometry(world)
    geometry.update(q)  # no velocity: velocity queries must refuse stale data
    with pytest.raises(InvalidStateError, match="velocit"):
        geometry.point_velocity_world(5, np.zeros(3))


def test_world_without_pairs_has_no_contacts() -> None:
    world = World(Robot.from_params(chain_arm(2)))
    assert len(world.geometry_model.collisionPairs) == 0
    evaluation = ContactModel(world).evaluate(
        world.initial_configuration(world.robot.neutral()), np.zeros(world.nv)
    )
    assert evaluation.contacts == () and evaluation.nearby == ()
    npt.assert_array_equal(evaluation.generalized_force, np.zeros(world.nv))


# -------------------------------------------------------------------- kinematics and forces
def _body_point_jacobian_fd(
    model: pin.Model, q: np.ndarray, joint_id: int, point_world: np.ndarray, eps: float = 1e-6
) -> np.ndarray:
    """Finite-difference Jacobian of a point fixed to a joint's body, perturbing with integrate."""
    data = model.createData()
    if joint_id == 0:
        return np.zeros((3, model.nv))
    pin.forwardKinematics(model, data, q)
    local = data.oMi[joint_id].actInv(point_world)
    J = np.empty((3, model.nv))
    for k in range(model.nv):
        step = np.zeros(model.nv)
        step[k] = eps
        pin.forwardKinematics(model, data, pin.integrate(model, q, step))
        plus = data.oMi[joint_id].act(local)
        pin.forwardKinematics(model, data, pin.integrate(model, q, -step))
        minus = data.oMi[joint_id].act(local)
        J[:, k] = (plus - minus) / (2 * eps)
    return J


@pytest.mark.parametrize("scene", SCENES)
def test_generalized_force_is_jacobian_transpose(scene: str) -> None:
    world, q = SCENES[scene]()
    model = ContactModel(world)
    rng = np.random.default_rng(11)
    v = rng.normal(scale=0.05, size=world.nv)
    evaluation = model.evaluate(q, v)
    kinds = {c.kind for c in evaluation.contacts}
    expected_kinds = {
        "wrap": {ContactKind.LINK_OBSTACLE},
        "object": {ContactKind.LINK_OBSTACLE, ContactKind.LINK_OBJECT},
        "fold": {ContactKind.LINK_LINK, ContactKind.LINK_OBJECT},
    }[scene]
    assert kinds == expected_kinds, f"{scene}: contacts {kinds}"
    tau = np.zeros(world.nv)
    data = model.geometry.data
    for contact, force in zip(evaluation.contacts, evaluation.forces_world, strict=True):
        pair = contact.pair
        J_link = _body_point_jacobian_fd(world.model, q, pair.link_joint_id, contact.point_world)
        J_other = _body_point_jacobian_fd(world.model, q, pair.other_joint_id, contact.point_world)
        npt.assert_allclose(
            point_jacobian_world(world.model, data, pair.link_joint_id, contact.point_world),
            J_link,
            atol=1e-7,
            err_msg=f"{scene}: wrong point Jacobian of link {pair.link}",
        )
        tau += (J_link - J_other).T @ force
        # the relative velocity at the contact point, from the same Jacobians
        relative = (J_link - J_other) @ v
        normal = contact.normal_world
        npt.assert_allclose(
            contact.depth_rate, -relative @ normal, atol=1e-9, err_msg="normal velocity"
        )
        npt.assert_allclose(
            contact.tangential_velocity_world,
            relative - (relative @ normal) * normal,
            atol=1e-9,
            err_msg="tangential velocity",
        )
    scale = max(1.0, float(np.max(np.abs(evaluation.forces_world))))
    npt.assert_allclose(
        evaluation.generalized_force,
        tau,
        rtol=0,
        atol=1e-6 * scale,
        err_msg=f"{scene}: generalised force is not J^T f",
    )


@pytest.mark.parametrize("scene", SCENES)
def test_depth_rate_is_the_rate_of_penetration(scene: str) -> None:
    world, q = SCENES[scene]()
    # a tight GJK/EPA tolerance: finite differences amplify the distance error by 1/h
    geometry = ContactGeometry(world, tolerance=1e-12)
    model = ContactModel(world)
    v = np.random.default_rng(12).normal(scale=0.05, size=world.nv)
    evaluation = model.evaluate(q, v)
    h = 1e-4
    for contact in evaluation.contacts:
        distances = []
        for sign in (1.0, -1.0):
            geometry.update(pin.integrate(world.model, q, sign * h * v))
            distances.append(geometry.pair_distance(contact.pair.index).distance)
        rate = -(distances[0] - distances[1]) / (2 * h)
        npt.assert_allclose(
            contact.depth_rate,
            rate,
            atol=1e-6,
            err_msg=f"{scene}: δ̇ of link {contact.link} / {contact.other}",
        )


@pytest.mark.parametrize("scene", SCENES)
def test_newtons_third_law(scene: str) -> None:
    world, q = SCENES[scene]()
    model = ContactModel(world)
    rng = np.random.default_rng(13)
    v = rng.normal(scale=1e-3, size=world.nv)  # slow: every contact still pushes
    evaluation = model.evaluate(q, v)
    # every contact: F on the link and -F on the other body at the same point
    for point in rng.normal(size=(3, 3)):
        for contact, force in zip(evaluation.contacts, evaluation.forces_world, strict=True):
            arm = contact.point_world - point
            moment = np.cross(arm, force) + np.cross(arm, -force)
            npt.assert_allclose(moment, 0.0, atol=1e-12)
    if world.free_object is None:
        return
    # the object's wrench is minus the sum over its contacts, and its part of tau
    data = model.geometry.data
    placement = data.oMi[world.object_joint_id]
    force = np.zeros(3)
    moment = np.zeros(3)
    for contact, f in zip(evaluation.contacts, evaluation.forces_world, strict=True):
        if contact.kind is ContactKind.LINK_OBJECT:
            force -= f
            moment -= np.cross(contact.point_world - placement.translation, f)
    assert np.linalg.norm(force) > 0.0
    npt.assert_allclose(evaluation.object_force_world, force, atol=1e-9)
    npt.assert_allclose(evaluation.object_moment_world, moment, atol=1e-9)
    local = evaluation.generalized_force[world.object_v_slice]
    R = placement.rotation
    npt.assert_allclose(local, np.r_[R.T @ force, R.T @ moment], atol=1e-8, err_msg="object tau")
    if world.obstacles:
        return
    # internal forces only: a rigid rotation of the whole system about the base's pivot does
    # no work against them (action = reaction at the same point)
    omega = rng.normal(size=3)
    rigid = np.zeros(world.nv)
    base_rotation = pin.Quaternion(q[:4]).matrix()
    rigid[:3] = base_rotation.T @ omega
    centre = placement.translation
    rigid[world.object_v_slice] = np.r_[R.T @ np.cross(omega, centre), R.T @ omega]
    power = evaluation.generalized_force @ rigid
    assert abs(power) < 1e-9 * np.abs(evaluation.generalized_force).sum(), (
        f"contact forces do work {power:.3g} W in a rigid motion"
    )


def test_force_sensor_reading() -> None:
    world, q = scene_fold()
    evaluation = ContactModel(world).evaluate(q, np.zeros(world.nv))
    for link in range(1, world.n_links + 1):
        expected = sum(
            f
            for c, f in zip(evaluation.contacts, evaluation.normal_forces, strict=True)
            if link in (c.link, c.pair.other_link)
        )
        assert evaluation.link_normal_force(link) == pytest.approx(expected)
    assert evaluation.link_normal_force(16) > 0.0, "link 16 presses on link 14"
    assert evaluation.link_normal_force(1) == 0.0
    assert set(evaluation.links_in_contact()) == {5, 13, 14, 16, 17}
    with pytest.raises(InvalidParameterError, match="normal_forces"):
        link_normal_force(evaluation.contacts, [1.0], 5)


# ------------------------------------------------------------------------------- memory
def test_first_touch_memory_is_committed_explicitly() -> None:
    world, q = scene_wrap()
    model = ContactModel(world)
    rng = np.random.default_rng(21)
    v = rng.normal(scale=0.2, size=world.nv)
    first = model.evaluate(q, v)
    assert model.memory == ContactMemory(), "evaluate must not change the committed memory"
    for contact in first.contacts:
        expected = max(contact.depth_rate, IMPACT_SPEED_FLOOR)
        assert first.memory.impact_speeds[contact.pair.index] == pytest.approx(expected)
    snapshot = model.memory
    model.commit(first.memory)
    # at another velocity the committed impact speeds are used, not the new δ̇
    second = model.evaluate(q, -v)
    npt.assert_allclose(
        second.impact_speeds,
        [first.memory.impact_speeds[c.pair.index] for c in second.contacts],
        err_msg="stored first-touch speeds must be reused",
    )
    assert dict(second.memory.impact_speeds) == dict(first.memory.impact_speeds)
    # separated: the memory of the pair is cleared
    straight = world.initial_configuration(world.robot.neutral())
    apart = model.evaluate(straight, v)
    assert apart.contacts == () and apart.memory.pairs == frozenset()
    npt.assert_allclose(apart.generalized_force, 0.0)
    # roll back to the snapshot (a rejected step)
    model.commit(snapshot)
    assert model.memory == ContactMemory()
    with pytest.raises(InvalidParameterError, match="memory"):
        model.commit({1: 0.1})  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        first.memory.impact_speeds[0] = 1.0  # type: ignore[index]


# ------------------------------------------------------------ the fast path vs its references
@pytest.mark.parametrize("scene", SCENES)
def test_generalized_force_matches_the_jacobian_loop(scene: str) -> None:
    """The vectorised τ_c and object wrench of evaluate equal generalized_contact_force's."""
    world, q = SCENES[scene]()
    model = ContactModel(world)
    v = np.random.default_rng(14).normal(scale=0.05, size=world.nv)
    evaluation = model.evaluate(q, v)
    assert evaluation.contacts
    data = world.model.createData()
    pin.forwardKinematics(world.model, data, q)
    reference = generalized_contact_force(
        world.model, data, evaluation.contacts, evaluation.forces_world, world.object_joint_id
    )
    scale = max(1.0, float(np.abs(evaluation.forces_world).max()))
    npt.assert_allclose(
        evaluation.generalized_force, reference.generalized_force, rtol=0, atol=1e-12 * scale
    )
    npt.assert_allclose(
        evaluation.object_force_world, reference.object_force_world, rtol=0, atol=1e-12 * scale
    )
    npt.assert_allclose(
        evaluation.object_moment_world, reference.object_moment_world, rtol=0, atol=1e-12 * scale
    )


@pytest.mark.parametrize("scene", SCENES)
def test_contact_forces_are_the_public_laws(scene: str) -> None:
    """Stiffness, Flores force and Stribeck friction of evaluate equal the array functions."""
    world, q = SCENES[scene]()
    model = ContactModel(world)
    v = np.random.default_rng(15).normal(scale=0.2, size=world.nv)
    model.commit(model.evaluate(q, 0.5 * v).memory)  # impact speeds from another state
    evaluation = model.evaluate(q, v)
    geometry = model.geometry
    for k, contact in enumerate(evaluation.contacts):
        pair = contact.pair
        material = model.self_material if pair.kind is ContactKind.LINK_LINK else model.material
        face = geometry.cylinder_face_contact(pair, contact.point_other_world)
        K = hertz_stiffness(material, pair.link_radius, math.inf if face else pair.other_radius)
        assert abs(evaluation.stiffness[k] - K) <= 1e-15 * K
        impact = model.memory.impact_speeds[pair.index]
        assert evaluation.impact_speeds[k] == impact, "the committed first-touch speed"
        f_n = flores_normal_force(
            K,
            contact.depth,
            contact.depth_rate,
            impact,
            material.restitution,
            material.force_exponent,
        )
        npt.assert_allclose(evaluation.normal_forces[k], f_n, rtol=1e-13)
        f_t = stribeck_friction_force(
            contact.tangential_velocity_world,
            evaluation.normal_forces[k],
            material,
            model.friction_regularisation_velocity,
        )
        npt.assert_allclose(evaluation.friction_forces[k], f_t, rtol=1e-12, atol=1e-300)
        npt.assert_allclose(
            evaluation.forces_world[k],
            evaluation.normal_forces[k] * contact.normal_world + evaluation.friction_forces[k],
            rtol=1e-14,
            atol=1e-14 * abs(evaluation.normal_forces[k]),
        )
        assert contact.sticking == bool(
            np.linalg.norm(contact.tangential_velocity_world)
            < model.friction_regularisation_velocity
        )


def test_evaluations_keep_their_own_state() -> None:
    """Contacts, nearby pairs and memory read later are those of the evaluated state."""
    world, q = scene_object()
    rng = np.random.default_rng(16)
    v = rng.normal(scale=0.05, size=world.nv)
    model = ContactModel(world)
    first = model.evaluate(q, v)
    other = pin.integrate(world.model, q, 0.02 * rng.normal(size=world.nv))
    model.evaluate(other, -v)  # overwrites the geometry's data and coal's results
    fresh = ContactModel(world).evaluate(q, v)
    assert [c.pair.index for c in first.contacts] == [c.pair.index for c in fresh.contacts]
    for late, now in zip(first.contacts, fresh.contacts, strict=True):
        for name in (
            "point_link_world",
            "point_other_world",
            "point_world",
            "normal_world",
            "tangential_velocity_world",
        ):
            npt.assert_array_equal(getattr(late, name), getattr(now, name), err_msg=name)
            assert not getattr(late, name).flags.writeable, f"{name} must be read-only"
        assert (late.depth, late.depth_rate, late.sticking) == (
            now.depth,
            now.depth_rate,
            now.sticking,
        )
    assert [(p.pair.index, p.distance) for p in first.nearby] == [
        (p.pair.index, p.distance) for p in fresh.nearby
    ]
    for late, now in zip(first.nearby, fresh.nearby, strict=True):
        npt.assert_array_equal(late.point_link_world, now.point_link_world)
        npt.assert_array_equal(late.normal_world, now.normal_world)
    assert first.memory == fresh.memory
    assert first.contacts is first.contacts, "built once"
    # detect_contacts on the same distance queries finds the same contacts; its velocities
    # are a numpy product where the compiled kernel sums a loop: equal to the last bits
    geometry = ContactGeometry(world)
    geometry.update(q, v)
    detected = detect_contacts(geometry, geometry.near_pairs().pair_distances(geometry.pairs))
    for found, now in zip(detected, fresh.contacts, strict=True):
        assert found.pair == now.pair
        npt.assert_array_equal(found.point_world, now.point_world)
        npt.assert_allclose(
            found.tangential_velocity_world, now.tangential_velocity_world, rtol=0, atol=1e-15
        )
        assert found.depth_rate == pytest.approx(now.depth_rate, rel=0, abs=1e-15)


def test_point_velocity_matches_pinocchio() -> None:
    world, q = scene_object()
    v = np.random.default_rng(17).normal(size=world.nv)
    geometry = ContactGeometry(world)
    geometry.update(q, v)
    data = world.model.createData()
    pin.forwardKinematics(world.model, data, q, v)
    point = np.array([0.3, -0.2, 1.1])
    for joint in range(world.model.njoints):
        motion = data.oMi[joint].act(data.v[joint])
        expected = motion.linear + np.cross(motion.angular, point)
        npt.assert_allclose(
            geometry.point_velocity_world(joint, point), expected, atol=1e-12, err_msg=f"{joint}"
        )


@pytest.mark.parametrize("free", [False, True])
def test_end_face_contact_uses_the_flat_stiffness(free: bool) -> None:
    """A link's side pressed on a cylinder's end face: K of a flat face (R₂ = ∞)."""
    robot = Robot.paper(1)
    q = robot.neutral()  # straight along +y; link 5's axis is y in [1.4, 1.6] at x = z = 0
    # axis along x, its -x face 2 mm into the link's +x side
    cylinder = Cylinder("face", 0.08, 0.2, (LINK_RADIUS + 0.1 - 2e-3, 1.5, 0.0), (1.0, 0.0, 0.0))
    world = World(robot, [], FreeObject(cylinder, mass=10.0)) if free else World(robot, [cylinder])
    model = ContactModel(world)
    evaluation = model.evaluate(world.initial_configuration(q), np.zeros(world.nv))
    assert [c.link for c in evaluation.contacts] == [5]
    contact = evaluation.contacts[0]
    npt.assert_allclose(contact.depth, 2e-3, atol=1e-9)
    assert model.geometry.cylinder_face_contact(contact.pair, contact.point_other_world)
    flat = hertz_stiffness(model.material, LINK_RADIUS, math.inf)
    assert abs(evaluation.stiffness[0] - flat) <= 1e-15 * flat
    # the lateral contacts of the wrap use the curved stiffness
    world, q = scene_wrap()
    model = ContactModel(world)
    wrap = model.evaluate(q, np.zeros(world.nv))
    curved = hertz_stiffness(model.material, LINK_RADIUS, 0.5)
    for contact, K in zip(wrap.contacts, wrap.stiffness, strict=True):
        assert not model.geometry.cylinder_face_contact(contact.pair, contact.point_other_world)
        assert abs(K - curved) <= 1e-15 * curved


def test_one_dof_world_matches_the_same_link_in_a_longer_chain() -> None:
    """A one-link world (eigenpy gives its Jacobian as (6,)) has link 1's forces of two links."""
    rate = np.array([-2.0, 0.0])  # link 1 swings into the cylinder, link 2 rigidly with it
    evaluations = []
    for n_links in (1, 2):
        robot = Robot.from_params(chain_arm(n_links, "x"), "fixed")
        points = joint_positions(robot, robot.neutral())
        truss = cylinder_beside(points, 1, np.array([0.0, 0.0, -1.0]), (1, 0, 0), 0.25, 2e-4, "t")
        world = World(robot, obstacles=[truss])
        q = world.initial_configuration(robot.neutral())
        evaluations.append(ContactModel(world).evaluate(q, rate[:n_links]))
    one, two = evaluations
    assert len(one.contacts) == len(two.contacts) == 1, "link 1 touches the cylinder"
    assert one.normal_forces[0] > 0.0
    npt.assert_allclose(one.forces_world, two.forces_world, rtol=1e-12)
    npt.assert_allclose(one.generalized_force, two.generalized_force[:1], rtol=1e-12)
