"""Eq. (64) as a sum of terms: every term's contract, the composition, and reset()."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hrsm.control import PaperController
from hrsm.control.state import ControlState
from hrsm.control.terms import BaseAttitudeTerm, Term
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Measurement


def _setup_and_measurements(name: str) -> tuple[PaperController, list[Measurement]]:
    setup = build_scenario(load_scenario(name), name)
    world = setup.world
    robot = world.robot
    bends = range(7, 15) if name == "scenario1" else range(16, 25)
    angles = np.zeros(robot.n_links)
    angles[[j - 1 for j in bends]] = math.radians(35.0)
    q = world.initial_configuration(robot.configuration(angles))
    rng = np.random.default_rng(3)
    attitude = robot.base_v_slice.stop > 0
    links = [s.link for s in setup.config.sensors]
    measurements = []
    for k in range(3):
        v = 0.01 * rng.standard_normal(world.nv)
        measurements.append(
            Measurement(
                time=16.0 + 1e-3 * k,  # after t0 of the object transport
                arm_q=q[: robot.nq],
                arm_v=v[: robot.nv],
                joint_angles=q[robot.joint_q_indices],
                joint_rates=v[robot.joint_v_indices],
                base_quaternion=q[:4] if attitude else None,
                base_rate=v[:3] if attitude else None,
                object_pose=q[world.object_q_slice] if world.free_object else None,
                object_twist=v[world.object_v_slice] if world.free_object else None,
                sensor_links=np.array(links, dtype=int),
                sensor_forces=np.full(len(links), 12.0),
            )
        )
    controller = setup.controller
    assert isinstance(controller, PaperController)
    return controller, measurements


@pytest.fixture(scope="module", params=["scenario1", "scenario2"])
def scenario(request: pytest.FixtureRequest) -> tuple[PaperController, list[Measurement]]:
    return _setup_and_measurements(request.param)


def test_every_term_keeps_the_contract(scenario) -> None:
    controller, measurements = scenario
    controller.reset()
    state = ControlState(controller.robot)
    state.update(measurements[0])
    assert controller.terms, "no terms"
    for term in controller.terms:
        assert isinstance(term, Term)
        torque = term.torque(state, measurements[0])
        assert torque.shape == (controller.n_links,) and np.isfinite(torque).all(), term
        assert isinstance(term.signals(), dict)
        assert isinstance(term.summary(), dict)
    if controller.attitude is not None:
        assert isinstance(controller.attitude, BaseAttitudeTerm)
        assert controller.attitude.torque(state, measurements[0]).shape == (3,)
    merged: dict = {}
    for term in controller.terms:
        merged.update(term.summary())
    assert controller.summary() == merged


def test_compute_is_the_sum_of_the_terms(scenario, monkeypatch: pytest.MonkeyPatch) -> None:
    controller, measurements = scenario
    expected = np.zeros(controller.n_links)
    for k, term in enumerate(controller.terms):
        value = np.arange(controller.n_links, dtype=float) * (k + 1) + 0.5
        expected += value
        monkeypatch.setattr(term, "torque", lambda state, measurement, v=value: v.copy())
    command = controller.compute(measurements[0])
    np.testing.assert_allclose(command.joint_torques, expected, rtol=0.0, atol=0.0)


def test_reset_restores_the_first_tick(scenario) -> None:
    controller, measurements = scenario
    controller.reset()
    initial = controller.signals()
    first = [controller.compute(m).joint_torques for m in measurements]
    latched = controller.signals()
    controller.reset()
    after_reset = controller.signals()
    assert after_reset.keys() == initial.keys() == latched.keys()
    for key, value in initial.items():
        np.testing.assert_array_equal(after_reset[key], value, err_msg=key)
    again = [controller.compute(m).joint_torques for m in measurements]
    for k, (a, b) in enumerate(zip(first, again, strict=True)):
        np.testing.assert_array_equal(a, b, err_msg=f"tick {k} differs after reset()")
