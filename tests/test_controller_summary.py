"""Every controller summarises its run (``summary()``), which the runner writes to metrics.json."""

from __future__ import annotations

import numpy as np

from hrsm.control import JointPDController, ZeroTorqueController
from hrsm.scenarios import build_scenario, load_scenario
from hrsm.sim import Command, Controller, Measurement


def _measurement(setup, t: float, force: float, *, nan: bool = False) -> Measurement:
    """The scenario's initial state as the controller sees it, with ``force`` on the sensor."""
    world = setup.world
    robot = world.robot
    q = setup.q0.copy()
    v = np.zeros(world.model.nv)
    arm_q, arm_v = q[: robot.nq], v[: robot.nv]
    if nan:
        arm_q[-1] = np.nan
    attitude = robot.nq != robot.nv
    has_object = world.free_object is not None
    return Measurement(
        time=t,
        arm_q=arm_q,
        arm_v=arm_v,
        joint_angles=arm_q[robot.joint_q_indices],
        joint_rates=arm_v[robot.joint_v_indices],
        base_quaternion=arm_q[:4] if attitude else None,
        base_rate=arm_v[:3] if attitude else None,
        object_pose=q[world.object_q_slice] if has_object else None,
        object_twist=v[world.object_v_slice] if has_object else None,
        sensor_links=np.array([s.link for s in setup.config.sensors]),
        sensor_forces=np.full(len(setup.config.sensors), force),
    )


def test_qp_summary_counts_a_held_tick_as_a_failure_and_a_hold() -> None:
    setup = build_scenario(load_scenario("scenario1"), "scenario1", controller="qp")
    controller = setup.controller
    assert controller.summary() == {"failures": 0, "holds": 0, "warm_retries": 0, "events": []}
    controller.compute(_measurement(setup, 0.0, 0.0, nan=True))
    summary = controller.summary()
    assert (summary["failures"], summary["holds"]) == (1, 1)
    assert summary["failures"] == controller.cascade.failures
    assert summary["holds"] == controller.cascade.holds
    (event,) = summary["events"]
    assert event["action"] == "held" and event["status"] == "INPUT_ERROR" and event["time"] == 0.0


def test_paper_summary_reports_its_latches() -> None:
    setup = build_scenario(load_scenario("scenario2"), "scenario2")
    controller = setup.controller
    assert controller.summary() == {
        "arm_contact_latched": False,
        "object_grip_link": None,
        "object_grip_time_s": None,
    }
    controller.compute(_measurement(setup, 1.0, 1.0))  # below the 3 N contact threshold
    assert controller.summary()["arm_contact_latched"] is False
    controller.compute(_measurement(setup, 12.0, 5.0))  # first contact, and the carry's t0
    summary = controller.summary()
    assert summary["arm_contact_latched"] is True
    assert summary["object_grip_link"] in range(15, 25) and summary["object_grip_time_s"] == 12.0
    controller.reset()
    assert controller.summary()["object_grip_link"] is None


def test_the_contract_summarises_nothing_by_default() -> None:
    class Zero(Controller):
        def compute(self, measurement: Measurement) -> Command:
            return Command.of(np.zeros(measurement.joint_angles.size))

    assert Zero().summary() == {}
    assert ZeroTorqueController(24).summary() == {}
    assert JointPDController(np.zeros(24), 10.0, 1.0).summary() == {}
