"""The simulator with contacts: impacts conserve what they must, sensors read the contacts."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.contact import ContactModel
from hrsm.control import ZeroTorqueController
from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.sim import ForceSensorConfig, SimulationConfig, Simulator
from hrsm.sim.contact_summary import is_contact_free, summarise_links


@pytest.fixture(scope="module")
def impact_run():
    """The distal arm swings into a free 100 kg cylinder: several impacts in 2 s."""
    robot = Robot.paper(2, "attitude")
    cylinder = Cylinder("object", 0.2, 0.8, center=(-0.27, 0.6 + 0.2 * 19.5, 0.0))
    world = World(robot, free_object=FreeObject(cylinder, mass=100.0))
    q0 = world.initial_configuration(robot.neutral())
    v0 = np.zeros(world.nv)
    v0[robot.v_indices([14])] = 0.3  # joint 14 turns about z: links 14-24 sweep towards -x
    config = SimulationConfig(log_dt=5e-4, sensors=(ForceSensorConfig(20),))
    simulator = Simulator(
        world, ZeroTorqueController(24), config, contact_model=ContactModel(world)
    )
    return world, simulator.run(q0, v0, duration=2.0, progress=False)


def _angular_momentum_about_pivot(world: World, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    pin.computeCentroidalMomentum(world.model, world.data, q, v)
    return world.data.hg.angular + np.cross(world.data.com[0], world.data.hg.linear)


def test_impacts_happen(impact_run) -> None:
    _, result = impact_run
    contacts = result.log["link_in_contact"]
    transitions = int(np.abs(np.diff(contacts.astype(int), axis=0)).sum())
    assert contacts.any(axis=1).mean() > 0.05, "the arm should touch the object"
    assert transitions >= 4, f"expected several make/break events, saw {transitions}"
    assert 0.0 < result.log["max_penetration"].max() < 5e-3


def test_total_angular_momentum_conserved_through_impacts(impact_run) -> None:
    world, result = impact_run
    q, v = result.log["q"], result.log["v"]
    initial = _angular_momentum_about_pivot(world, q[0], v[0])
    drift = max(
        np.linalg.norm(_angular_momentum_about_pivot(world, a, b) - initial)
        for a, b in zip(q[::50], v[::50], strict=True)
    ) / np.linalg.norm(initial)
    assert drift < 1e-4, f"angular momentum about the pivot drifted by {drift:.3g}"


def test_object_momentum_changes_by_contact_impulse(impact_run) -> None:
    world, result = impact_run
    log = result.log
    mass = world.free_object.mass
    momentum = np.array(
        [
            mass * pin.XYZQUATToSE3(pose).rotation @ twist[:3]
            for pose, twist in zip(log["object_pose"], log["object_velocity"], strict=True)
        ]
    )
    change = momentum - momentum[0]
    impulse = log["object_contact_impulse"]
    assert np.linalg.norm(change[-1]) > 1.0, "the impacts should push the object"
    np.testing.assert_allclose(change, impulse, atol=1e-6 * np.abs(change).max())


def test_noise_free_sensor_reads_the_link_normal_force(impact_run) -> None:
    _, result = impact_run
    # sensors are sampled every control period (1 ms) and held; the log runs at 0.5 ms
    ticks = slice(0, None, 2)
    np.testing.assert_allclose(
        result.log["sensor_forces"][ticks, 0],
        result.log["link_normal_force"][ticks, 19],
        atol=1e-12,
    )
    assert result.log["sensor_forces"][:, 0].max() > 1.0


def test_stop_rule_depth_equals_the_summary_max_penetration(impact_run) -> None:
    # the every-step stop rule reads evaluation.max_depth (the kernel's rows); the logged
    # max_penetration comes from the per-link summary: the same number at every state
    world, result = impact_run
    model = ContactModel(world)
    touching = np.flatnonzero(result.log["max_penetration"] > 0.0)
    assert touching.size > 10
    for k in np.concatenate((touching[:: max(touching.size // 15, 1)], [0])):
        evaluation = model.evaluate(result.log["q"][k], result.log["v"][k])
        summary = summarise_links(evaluation, world.n_links)
        assert evaluation.max_depth == summary.max_penetration
        assert evaluation.max_depth == result.log["max_penetration"][k]
        depths = [contact.depth for contact in evaluation.contacts]
        assert evaluation.max_depth == max([*depths, 0.0])


def _summary_by_loop(evaluation, n_links: int) -> dict[str, np.ndarray]:
    """The obvious reference: one pass over the contacts, each added to its link(s)."""
    normal = np.zeros(n_links)
    depth = np.zeros(n_links)
    weighted = np.zeros((n_links, 3))
    force = np.zeros((n_links, 3))
    in_contact = np.zeros(n_links, dtype=bool)
    on_object = np.zeros(n_links, dtype=bool)
    for k, contact in enumerate(evaluation.contacts):
        if contact.pair.kind == "link_object":
            on_object[contact.pair.link - 1] = True
        sides = [(contact.pair.link - 1, 1.0)]
        if contact.pair.other_link is not None:
            sides.append((contact.pair.other_link - 1, -1.0))
        for index, sign in sides:
            in_contact[index] = True
            normal[index] += evaluation.normal_forces[k]
            depth[index] = max(depth[index], contact.depth)
            weighted[index] += evaluation.normal_forces[k] * contact.point_world
            force[index] += sign * evaluation.forces_world[k]
    point = np.zeros((n_links, 3))
    loaded = normal > 0.0
    point[loaded] = weighted[loaded] / normal[loaded, np.newaxis]
    return {
        "in_contact": in_contact,
        "object_contact": on_object,
        "normal_force": normal,
        "penetration": depth,
        "contact_point": point,
        "contact_force": force,
    }


class _Pair:
    def __init__(self, kind: str, link: int, other_link: int | None) -> None:
        self.kind, self.link, self.other_link = kind, link, other_link


class _Contact:
    def __init__(self, pair: _Pair, depth: float, point: np.ndarray) -> None:
        self.pair, self.depth, self.point_world = pair, depth, point


class _Evaluation:
    """What summarise_links reads of a ContactEvaluation, with chosen contacts."""

    def __init__(self, rng: np.random.Generator, n_links: int, n: int) -> None:
        kinds = ["link_obstacle", "link_object", "link_link"]
        self.contacts = []
        for _ in range(n):
            kind = kinds[rng.integers(3)]
            link = int(rng.integers(1, n_links + 1))
            other = int(rng.integers(1, n_links + 1)) if kind == "link_link" else None
            pair = _Pair(kind, link, other)
            self.contacts.append(_Contact(pair, float(rng.uniform(0, 1e-3)), rng.normal(size=3)))
        self.normal_forces = rng.uniform(0.0, 50.0, n) * (rng.random(n) > 0.2)
        self.forces_world = rng.normal(size=(n, 3)) * 20.0
        self.object_force_world = rng.normal(size=3)
        self.object_moment_world = rng.normal(size=3)


@pytest.mark.parametrize("seed", range(6))
def test_summary_equals_the_loop_over_contacts_exactly(seed: int) -> None:
    # few links and many contacts: links shared by several contacts and both pair sides
    rng = np.random.default_rng(seed)
    n_links = 6
    evaluation = _Evaluation(rng, n_links, int(rng.integers(1, 14)))
    summary = summarise_links(evaluation, n_links)
    for name, expected in _summary_by_loop(evaluation, n_links).items():
        actual = getattr(summary, name)
        assert actual.dtype == expected.dtype and actual.shape == expected.shape, name
        np.testing.assert_array_equal(actual, expected, err_msg=name)  # the same floats
    assert summary.max_penetration == max(c.depth for c in evaluation.contacts)
    np.testing.assert_array_equal(
        summary.object_wrench,
        np.concatenate([evaluation.object_force_world, evaluation.object_moment_world]),
    )


def test_a_contact_free_summary_is_zeros_and_keeps_a_wrench_on_the_object() -> None:
    evaluation = _Evaluation(np.random.default_rng(0), 6, 0)  # no contact
    moving = summarise_links(evaluation, 6)  # a wrench on the object, say from a model's own
    np.testing.assert_array_equal(
        moving.object_wrench,
        np.concatenate([evaluation.object_force_world, evaluation.object_moment_world]),
    )
    evaluation.object_force_world = np.zeros(3)
    evaluation.object_moment_world = np.zeros(3)
    at_rest = summarise_links(evaluation, 6)
    assert summarise_links(evaluation, 6) is at_rest  # shared, read-only
    for summary in (moving, at_rest):
        assert is_contact_free(summary) and summary.max_penetration == 0.0
        assert not summary.in_contact.any() and not summary.contact_force.any()
    np.testing.assert_array_equal(at_rest.object_wrench, np.zeros(6))
    assert not at_rest.object_wrench.flags.writeable
