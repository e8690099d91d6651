"""The study's options of the paper controller: skin sensing, bounded approach, arm (a).

``impedance.sensing = "segment"`` (τ_ext of eq. 23 from every impedance link),
``force.approach_speed`` (eq. 33's pre-contact drive, bounded) and
``controller.force_control = false`` (position control only), all off by default.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from typing import Any

import numpy as np
import pinocchio as pin
import pytest

from hrsm.contact import ContactModel
from hrsm.control import PaperController
from hrsm.geometry import closest_points_of_segment_pair
from hrsm.model import Robot
from hrsm.model.world import World
from hrsm.scenarios.builder import build_scenario
from hrsm.scenarios.loader import packaged_scenario_path
from hrsm.scenarios.schema import ScenarioFile
from hrsm.sim import ForceSensorConfig, SimulationConfig, SimulationDiverged, Simulator
from hrsm.sweep import apply_overrides
from tests.reference.hybrid import ForceLaw, contact_jacobian_world, contact_wrench
from tests.test_control_paper_controller import _measurement, _scenario1_config


@pytest.fixture(scope="module")
def robot1() -> Robot:
    return Robot.paper(1)


def _scenario1(overrides: dict[str, Any]) -> ScenarioFile:
    raw = tomllib.loads(packaged_scenario_path("scenario1").read_text())
    return ScenarioFile.model_validate(apply_overrides(raw, overrides))


def _run(scenario: ScenarioFile, duration: float) -> dict[str, np.ndarray]:
    setup = build_scenario(scenario, "scenario1", duration=duration)
    try:
        result = setup.simulator().run(setup.q0, duration=setup.duration, progress=False)
    except SimulationDiverged as error:  # pragma: no cover - the assertion says why
        raise AssertionError(f"the run diverged: {error}") from None
    return result.log


# ------------------------------------------------------------------ impedance.sensing
def _row(robot: Robot, q: np.ndarray, link: int, truss: Any) -> np.ndarray:
    """n̂ᵀ J_lin(p_c) of ``link`` towards the truss axis on joints 1-15, from Pinocchio."""
    model, data = robot.model, robot.model.createData()
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    frame = robot.link_frame_ids[link - 1]
    placement = data.oMf[frame]
    start = placement.translation.copy()
    end = placement.act(np.array([0.0, robot.arm.link.length, 0.0]))
    center = np.asarray(truss.center)
    axis = 0.5 * truss.length * np.asarray(truss.axis)
    on_link, on_axis = closest_points_of_segment_pair(start, end, center - axis, center + axis)
    normal = (on_axis - on_link) / np.linalg.norm(on_axis - on_link)
    point = on_link + robot.arm.link.capsule_radius * normal
    J = contact_jacobian_world(model, data, frame, point)
    return (normal @ J[:3])[robot.joint_v_indices][:15]


def test_segment_sensing_adds_every_impedance_link_to_tau_ext(robot1: Robot) -> None:
    q = robot1.configuration(np.r_[np.zeros(5), np.full(10, 0.3), np.zeros(9)])
    v = np.zeros(robot1.nv)
    config, truss = _scenario1_config(robot1, q)
    lean = replace(config.segments[0], impedance_sensing="segment")
    skin = PaperController(robot1, replace(config, segments=(lean, *config.segments[1:])))
    single = PaperController(robot1, config)
    links = range(6, 16)
    alone = {link: 0.0 for link in links} | {14: 4.0}
    for controller in (skin, single):  # the first tick has dt = 0, the second 1 ms
        for t in (0.0, 1e-3):
            controller.compute(_measurement(robot1, q, v, t, alone))
    assert np.any(single.signals()["lean_impedance_dq_rate"] != 0.0)
    assert np.array_equal(
        skin.signals()["lean_impedance_dq_rate"], single.signals()["lean_impedance_dq_rate"]
    ), "with only the force link touching, the skin must read what its sensor reads"
    both = alone | {10: 6.0}  # link 10 also pushes on the truss
    for controller in (skin, single):
        controller.reset()
        for t in (0.0, 1e-3):
            controller.compute(_measurement(robot1, q, v, t, both))
    dt_over_inertia = 1e-3 / 100.0  # one tick of eq. (24) from rest: Δq̇ = dt rhs / M_H,d
    difference = (
        skin.signals()["lean_impedance_dq_rate"] - single.signals()["lean_impedance_dq_rate"]
    )
    expected = -dt_over_inertia * 6.0 * _row(robot1, q, 10, truss)[5:15]
    assert np.allclose(difference, expected, rtol=1e-9, atol=1e-15), (
        "τ_ext of the skin ≠ Σ_k f_k n̂_kᵀ J_k: link 10's contact is not in eq. (23)"
    )
    assert np.any(expected != 0.0)


def test_segment_sensing_puts_the_force_links_sensor_on_every_impedance_link() -> None:
    key = "controller.segments[0].impedance.sensing"
    nominal = build_scenario(_scenario1({}), "scenario1").config.sensors
    assert [s.link for s in nominal] == [14], "the default must keep the file's one sensor"
    sensors = build_scenario(_scenario1({key: "segment"}), "scenario1").config.sensors
    assert sorted(s.link for s in sensors) == list(range(6, 16))
    assert sensors[0] == nominal[0], "the force link's sensor keeps its place and model"
    assert all(replace(s, link=14) == nominal[0] for s in sensors), "not the same noise model"
    with pytest.raises(Exception, match="sensing"):
        _scenario1({key: "skin"})


# ------------------------------------------------------------------ force_control = false
def test_position_only_arm_applies_no_force_law_torque() -> None:
    """Arm (a) applies the torques of pure position control, eq. (33) switched on or not.

    A closed-loop run of 0.05 s (no contact yet) with force_before_contact = true.
    """
    duration = 0.05
    before = "controller.force_before_contact"
    position_only = _run(_scenario1({"controller.force_control": False, before: True}), duration)
    reference = _run(_scenario1({before: False}), duration)  # PD alone until contact
    hybrid = _run(_scenario1({before: True}), duration)  # eq. (33)'s drive from t = 0
    assert np.array_equal(position_only["tau_commanded"], reference["tau_commanded"]), (
        "force_control = false applied a force-law torque"
    )
    assert np.all(position_only["ctrl_sec1_force_integral"] == 0.0)
    assert "ctrl_sec1_impedance_dq" not in position_only, "arm (a) built an impedance"
    gap = np.abs(hybrid["tau_commanded"] - reference["tau_commanded"]).max()
    assert gap > 1.0, f"eq. (33)'s drive changed the torques by only {gap:.3g} N m"


# ------------------------------------------------------------------ force.approach_speed
def _approach_run(robot: Robot, approach_speed: float | None, duration: float) -> Any:
    """The straight arm holding its pose, a truss 2 cm beside link 14 that the plan misses.

    Scenario 1's gains (paper §6.1), link 14's sensor with scenario 1's noise (0.5 N).
    """
    q = robot.configuration(np.zeros(robot.n_links))
    config, truss = _scenario1_config(robot, q)
    config = replace(config, force_before_contact=False)
    task = replace(config.segments[0].force, approach_speed=approach_speed, contact_threshold=3.0)
    lean = replace(config.segments[0], force=task)
    config = replace(config, segments=(lean, *config.segments[1:]))
    world = World(robot, obstacles=(truss,))
    simulator = Simulator(
        world,
        PaperController(robot, config),
        SimulationConfig(seed=1, sensors=(ForceSensorConfig(14, noise_std=0.5),)),
        contact_model=ContactModel(world),
    )
    result = simulator.run(world.initial_configuration(q), duration=duration, progress=False)
    assert result.status == "completed"
    return result.log


def test_bounded_approach_finds_a_target_the_plan_missed(robot1: Robot) -> None:
    duration = 2.0  # at 2 cm/s link 14 crosses the 2 cm gap at about 1.05 s
    planned_only = _approach_run(robot1, None, 1.2)
    assert planned_only["link_normal_force"][:, 13].max() == 0.0, "the plan reached the truss"
    log = _approach_run(robot1, 0.02, duration)
    force = log["link_normal_force"][:, 13]
    time = log["time"]
    touching = np.flatnonzero(force > 0.0)
    assert touching.size, "link 14 never touched the truss with the bounded approach"
    assert time[touching[0]] < 1.5, f"first contact at {time[touching[0]]:.2f} s"
    assert log["ctrl_lean_contact_active"][-1], "the first contact was never declared"
    last = time >= duration - 0.5
    mean = float(force[last].mean())
    assert math.isclose(mean, 10.0, abs_tol=1.0), f"link 14 settles on {mean:.2f} N, not 10 N"
    assert force.max() < 30.0, f"the approach hit with {force.max():.1f} N"


def test_bounded_force_law_holds_its_integral_while_saturated(rng: np.random.Generator) -> None:
    J = rng.standard_normal((6, 5))
    normal = np.array([0.0, 0.6, 0.8])
    velocity = rng.standard_normal(6) * 0.1
    bounded, free = ForceLaw(), ForceLaw()
    for _ in range(3):
        out = bounded.compute(J, normal, 10.0, 0.0, velocity, 1e-3, magnitude_limit=2.0)
    expected = contact_wrench(normal, 2.0) - bounded.damping @ velocity
    assert np.allclose(out.wrench, expected), "the PI output is not held at the bound"
    assert bounded.integral == 0.0, "the integral wound up while the output was bounded"
    loose = ForceLaw()
    for _ in range(3):
        a = loose.compute(J, normal, 10.0, 7.0, velocity, 1e-3, magnitude_limit=1e6)
        b = free.compute(J, normal, 10.0, 7.0, velocity, 1e-3)
    assert np.array_equal(a.torque, b.torque) and a.integral == b.integral, (
        "an inactive bound changed eq. (30)"
    )
