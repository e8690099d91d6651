"""The composed controller of eq. (64): configuration checks, what it reads, a short run."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control import (
    AttitudeConfig,
    AvoidanceConfig,
    AvoidanceGains,
    ForceGains,
    ForceSchedule,
    ForceTaskConfig,
    ImpedanceGains,
    JointTrajectory,
    JointVelocityProfile,
    ObjectTransportConfig,
    PaperController,
    PaperControllerConfig,
    PositionGains,
    ScenarioGains,
    SegmentConfig,
    SelfCollisionConfig,
    SelfCollisionGains,
    VelocityBump,
    scenario2_gains,
    scenario_segment,
)
from hrsm.errors import InvalidParameterError
from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.sim import ForceSensorConfig, Measurement, SimulationConfig, Simulator
from tests.reference.attitude import AttitudePD
from tests.reference.avoidance import ObstacleAvoidance, SelfCollisionAvoidance


@pytest.fixture(scope="module")
def robot1() -> Robot:
    return Robot.paper(1)


@pytest.fixture(scope="module")
def robot2() -> Robot:
    return Robot.paper(2)


def _measurement(
    robot: Robot,
    q: np.ndarray,
    v: np.ndarray,
    t: float = 0.0,
    sensors: dict[int, float] | None = None,
    object_pose: np.ndarray | None = None,
) -> Measurement:
    sensors = sensors or {}
    attitude = robot.base_v_slice.stop > 0
    return Measurement(
        time=t,
        arm_q=q,
        arm_v=v,
        joint_angles=q[robot.joint_q_indices],
        joint_rates=v[robot.joint_v_indices],
        base_quaternion=q[:4] if attitude else None,
        base_rate=v[:3] if attitude else None,
        object_pose=object_pose,
        object_twist=None if object_pose is None else np.zeros(6),
        sensor_links=np.array(list(sensors), dtype=int),
        sensor_forces=np.array(list(sensors.values()), dtype=float),
    )


def _truss_near_link14(robot: Robot, q: np.ndarray, gap: float = 0.02) -> Cylinder:
    """A truss parallel to z, beside the middle of link 14 (+x side)."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    placement = data.oMf[robot.link_frame_ids[13]]
    middle = placement.act(np.array([0.0, 0.1, 0.0]))
    side = placement.rotation @ np.array([1.0, 0.0, 0.0])
    side[2] = 0.0
    side /= np.linalg.norm(side)
    radius = 0.15
    center = middle + (radius + robot.arm.link.capsule_radius + gap) * side
    return Cylinder("truss", radius, 1.0, center=tuple(center), axis=(0.0, 0.0, 1.0))


def _scenario1_config(
    robot: Robot, q: np.ndarray, impedance: bool = True
) -> tuple[PaperControllerConfig, Cylinder]:
    gains = ScenarioGains(  # paper §6.1, as scenarios/scenario1.toml
        force=ForceGains(),
        position=PositionGains(),
        impedance=ImpedanceGains(joints=tuple(range(6, 16)), inertia=100.0, damping=2000.0),
        force_schedule=ForceSchedule.constant(10.0),
        force_link=14,
    )
    truss = _truss_near_link14(robot, q)
    angles = q[robot.joint_q_indices]
    reference = JointTrajectory(angles, angles, 0.0, 10.0)
    segments = (
        scenario_segment(range(1, 16), gains, truss, name="lean"),
        SegmentConfig(tuple(range(16, 25)), gains.position, name="free"),
    )
    return PaperControllerConfig(reference, segments, impedance=impedance), truss


def test_position_only_controller_holds_the_reference(
    robot1: Robot, rng: np.random.Generator
) -> None:
    q = robot1.random_configuration(rng, 0.5)
    v = rng.standard_normal(robot1.nv) * 0.2
    angles = q[robot1.joint_q_indices]
    reference = JointVelocityProfile(angles)  # q_d = q, q̇_d = 0
    config = PaperControllerConfig(reference, (SegmentConfig(tuple(range(1, 25))),))
    controller = PaperController(robot1, config)
    torque = controller.compute(_measurement(robot1, q, v)).joint_torques
    M = robot1.mass_matrix(q)
    h = robot1.bias_forces(q, v)
    expected = M @ (-16.0 * v) + h  # τ = M (K_d (0 − q̇)) + h
    assert np.allclose(torque, expected, atol=1e-9), "P = I segment ≠ M (q̈_d + K e) + h"


def test_force_segment_normal_contact_switch_and_signals(robot1: Robot) -> None:
    q = robot1.configuration(np.r_[np.zeros(5), np.full(10, 0.3), np.zeros(9)])
    v = np.zeros(robot1.nv)
    config, truss = _scenario1_config(robot1, q)
    controller = PaperController(robot1, config)
    first = controller.compute(_measurement(robot1, q, v, 0.0, {14: 0.0}))
    signals_before = controller.signals()
    assert not signals_before["lean_contact_active"], "contact declared with a 0 N reading"
    normal = signals_before["lean_normal"]
    data = robot1.model.createData()
    pin.framesForwardKinematics(robot1.model, data, q)
    middle = data.oMf[robot1.link_frame_ids[13]].act(np.array([0.0, 0.1, 0.0]))
    towards = np.asarray(truss.center) - middle
    towards[2] = 0.0
    assert np.allclose(normal, towards / np.linalg.norm(towards), atol=1e-9), (
        "the push direction is not from link 14 towards the truss axis"
    )
    assert np.all(first.joint_torques[15:] == 0.0), "the free segment holds with zero torque"
    for step in range(1, 20):
        controller.compute(_measurement(robot1, q, v, step * 1e-3, {14: 4.0}))
    signals = controller.signals()
    assert signals["lean_contact_active"], "contact not declared at 4 N"
    assert signals["lean_force_desired"] == 10.0 and signals["lean_force_measured"] == 4.0
    assert np.any(signals["lean_impedance_dq_rate"] != 0.0), "impedance inert after contact"
    assert signals.keys() == signals_before.keys(), "the logged channels changed"
    for key, value in signals.items():
        assert np.shape(value) == np.shape(signals_before[key]), f"{key} changed shape"
    assert signals["lean_impedance_dq"].shape == (10,), "impedance on joints 6-15"


def test_without_impedance_the_contact_does_not_correct(robot1: Robot) -> None:
    q = robot1.configuration(np.r_[np.zeros(5), np.full(10, 0.3), np.zeros(9)])
    v = np.zeros(robot1.nv)
    config, _ = _scenario1_config(robot1, q, impedance=False)
    controller = PaperController(robot1, config)
    readings = (0.0, 4.0, 4.0)  # free flight, then contact
    torques = [
        controller.compute(_measurement(robot1, q, v, k * 1e-3, {14: f})).joint_torques
        for k, f in enumerate(readings)
    ]
    signals = controller.signals()
    assert signals["lean_contact_active"], "the contact flag must still latch"
    assert "lean_impedance_dq" not in signals, "impedance built although impedance=False"
    with_impedance, _ = _scenario1_config(robot1, q, impedance=True)
    other = PaperController(robot1, with_impedance)
    reference = [
        other.compute(_measurement(robot1, q, v, k * 1e-3, {14: f})).joint_torques
        for k, f in enumerate(readings)
    ]
    assert np.allclose(torques[0], reference[0]), "eq. (33) must agree before the contact"
    assert not np.allclose(torques[2], reference[2]), "the impedance made no difference"


def test_scenario2_composition_reads_object_pose_and_base(
    robot2: Robot, rng: np.random.Generator
) -> None:
    base = np.array([0.0, 0.0, 0.1, 0.995]) / np.linalg.norm([0.1, 0.995])
    q = robot2.configuration(np.r_[np.zeros(13), np.full(11, 0.25)], base)
    v = rng.standard_normal(robot2.nv) * 0.05
    gains = scenario2_gains()
    target = Cylinder("object", 0.3, 1.0, center=(1.0, 4.0, 0.0))
    reference = JointVelocityProfile(np.zeros(24), (VelocityBump(0.0, 5.0, (20,), 0.1),))
    config = PaperControllerConfig(
        reference,
        (scenario_segment(range(1, 25), gains, target, follow_object=True),),
        object_transport=ObjectTransportConfig(target, (1.5, 4.0, 0.0), 0.0, 20.0, (15, 16, 24)),
        avoidance=AvoidanceConfig((Cylinder("post", 0.1, 1.0, center=(-1.0, 2.0, 0.0)),)),
        self_collision=SelfCollisionConfig(tuple(range(15, 25)), tuple(range(1, 15))),
        attitude=AttitudeConfig(),
    )
    controller = PaperController(robot2, config)
    pose = np.array([1.2, 4.1, 0.0, 0.0, 0.0, 0.0, 1.0])
    command = controller.compute(_measurement(robot2, q, v, 0.5, {24: 0.0}, pose))
    expected_base = AttitudePD().compute(q[:4], v[:3])
    assert np.allclose(command.base_torque, expected_base), "U_b ≠ eq. (63) of the measured base"
    assert np.all(np.isfinite(command.joint_torques))
    signals = controller.signals()
    assert signals["object_closest_link"] in (15, 16, 24)
    assert np.isfinite(signals["avoidance_min_distance"])
    assert np.isfinite(signals["self_min_distance"])
    moved = PaperController(robot2, config)
    shifted = pose.copy()
    shifted[0] += 0.3
    moved.compute(_measurement(robot2, q, v, 0.5, {24: 0.0}, shifted))
    assert not np.allclose(moved.signals()["seg1_normal"], signals["seg1_normal"]), (
        "follow_object: the normal ignores the observed object pose"
    )


def test_closed_loop_run_logs_the_signals(robot2: Robot) -> None:
    obj = FreeObject(Cylinder("object", 0.3, 1.0, center=(1.5, 4.0, 0.0)), 100.0)
    world = World(robot2, free_object=obj)
    gains = scenario2_gains()
    config = PaperControllerConfig(
        JointVelocityProfile(np.zeros(24)),
        (scenario_segment(range(1, 25), gains, obj.cylinder, follow_object=True),),
        attitude=AttitudeConfig(),
    )
    controller = PaperController(robot2, config)
    simulator = Simulator(
        world, controller, SimulationConfig(sensors=(ForceSensorConfig(24, noise_std=0.1),))
    )
    result = simulator.run(
        world.initial_configuration(robot2.neutral()), duration=0.03, progress=False
    )
    assert result.status == "completed"
    forces = result.log["ctrl_seg1_force_desired"]
    assert forces.shape[0] == result.log["time"].shape[0] and np.all(forces == 0.0), (
        "F_d before 1.5 s must be 0 N in scenario 2"
    )
    assert result.log["ctrl_seg1_impedance_dq"].shape[1:] == (11,)


def test_interleaved_position_segments_apply_the_whole_computed_torque(
    robot2: Robot, rng: np.random.Generator
) -> None:
    """Position-only segments (one of them not contiguous) sum to M q̈_cmd + h of the arm."""
    q = robot2.configuration(rng.uniform(-0.4, 0.4, 24), np.array([0.0, 0.0, 0.0, 1.0]))
    v = rng.standard_normal(robot2.nv) * 0.2
    start = q[robot2.joint_q_indices] + 0.05
    reference = JointVelocityProfile(start, (VelocityBump(0.0, 2.0, (3, 12, 20), 0.4),))
    outer = (*range(1, 9), *range(17, 25))
    segments = (SegmentConfig(outer), SegmentConfig(tuple(range(9, 17))))
    controller = PaperController(robot2, PaperControllerConfig(reference, segments))
    torque = controller.compute(_measurement(robot2, q, v, 0.8)).joint_torques
    jv = robot2.joint_v_indices
    M = robot2.mass_matrix(q)[np.ix_(jv, jv)]
    h = robot2.bias_forces(q, v)[jv]
    planned = reference.evaluate(0.8)
    command = (
        planned.acceleration
        + 10.0 * (planned.position - q[robot2.joint_q_indices])
        + 16.0 * (planned.rate - v[jv])
    )
    assert np.allclose(torque, M @ command + h, rtol=1e-12, atol=1e-9)


def test_avoidance_terms_add_their_stacked_jacobian_torques(robot2: Robot) -> None:
    """τ_avoid and τ_self through the controller's world Jacobians = the laws with J_link."""
    base = np.array([0.0, 0.0, 0.05, 1.0]) / np.linalg.norm([0.05, 1.0])
    q = robot2.configuration(np.full(24, 0.45), base)
    v = np.full(robot2.nv, 0.02)
    data = robot2.model.createData()
    pin.computeJointJacobians(robot2.model, data, q)
    pin.updateFramePlacements(robot2.model, data)
    step = np.asarray(robot2.arm.link.next_joint_position)
    starts = np.array([data.oMf[f].translation for f in robot2.link_frame_ids])
    ends = np.array([data.oMf[f].act(step) for f in robot2.link_frame_ids])
    jacobians = np.stack(
        [
            pin.getFrameJacobian(robot2.model, data, f, pin.LOCAL_WORLD_ALIGNED)[
                :, robot2.joint_v_indices
            ]
            for f in robot2.link_frame_ids
        ]
    )
    post = Cylinder("post", 0.1, 1.5, center=tuple(starts[6] + [0.2, 0.05, 0.0]))
    avoidance = AvoidanceConfig((post,), AvoidanceGains(kp1=0.5))
    own = SelfCollisionConfig(tuple(range(15, 25)), tuple(range(1, 15)), SelfCollisionGains(k1=1.0))
    reference = JointVelocityProfile(np.full(24, 0.4))
    segments = (SegmentConfig(tuple(range(1, 25))),)
    plain = PaperController(robot2, PaperControllerConfig(reference, segments))
    full = PaperController(
        robot2,
        PaperControllerConfig(reference, segments, avoidance=avoidance, self_collision=own),
    )
    measurement = _measurement(robot2, q, v, 0.2)
    extra = full.compute(measurement).joint_torques - plain.compute(measurement).joint_torques
    jv = robot2.joint_v_indices
    M = robot2.mass_matrix(q)[np.ix_(jv, jv)]
    radius = robot2.arm.link.capsule_radius
    tau_avoid = ObstacleAvoidance((post,), avoidance.gains, radius).compute(
        M, jacobians, starts, ends
    )
    tau_self = SelfCollisionAvoidance(own.pairs, own.gains, radius).compute(
        M, jacobians, starts, ends
    )
    assert np.any(tau_avoid.magnitudes > 0.0), "test setup: the post is out of range"
    expected = tau_avoid.torque + tau_self.torque
    assert np.allclose(extra, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())
    signals = full.signals()
    assert signals["avoidance_min_distance"] == pytest.approx(tau_avoid.distances.min(), abs=1e-14)
    assert signals["self_min_distance"] == pytest.approx(tau_self.distances.min(), abs=1e-14)
    no_obstacle = PaperController(
        robot2, PaperControllerConfig(reference, segments, avoidance=AvoidanceConfig(()))
    )
    torque = no_obstacle.compute(measurement).joint_torques
    assert np.array_equal(torque, plain.compute(measurement).joint_torques)
    assert no_obstacle.signals()["avoidance_min_distance"] == np.inf


def test_signals_have_their_shapes_before_the_first_call(robot1: Robot) -> None:
    q = robot1.configuration(np.r_[np.zeros(5), np.full(10, 0.3), np.zeros(9)])
    config, _ = _scenario1_config(robot1, q)
    controller = PaperController(robot1, config)
    before = controller.signals()
    controller.compute(_measurement(robot1, q, np.zeros(robot1.nv), 0.0, {14: 0.0}))
    after = controller.signals()
    assert set(before) == set(after), set(before) ^ set(after)
    for key, value in before.items():
        assert np.shape(value) == np.shape(after[key]), key


def test_configuration_errors_name_the_field(robot1: Robot) -> None:
    truss = Cylinder("truss", 0.15, 1.0, center=(1.0, 3.0, 0.0))
    reference = JointVelocityProfile(np.zeros(24))
    force = ForceTaskConfig(14, truss, ForceSchedule.constant(10.0))
    with pytest.raises(InvalidParameterError, match="partition"):
        PaperController(robot1, PaperControllerConfig(reference, (SegmentConfig((1, 2, 3)),)))
    with pytest.raises(InvalidParameterError, match="already in segments"):
        PaperController(
            robot1,
            PaperControllerConfig(
                reference, (SegmentConfig(tuple(range(1, 25))), SegmentConfig((3,)))
            ),
        )
    with pytest.raises(InvalidParameterError, match=r"segment\.impedance\.joints"):
        SegmentConfig((1, 2, 3), force=force, impedance=ImpedanceGains((3, 4), 100.0, 2000.0))
    with pytest.raises(InvalidParameterError, match=r"segment\.impedance"):
        SegmentConfig((1, 2, 3), impedance=ImpedanceGains((3,), 100.0, 2000.0))
    with pytest.raises(InvalidParameterError, match="sensor_link"):
        SegmentConfig((16, 17), force=force)
    with pytest.raises(InvalidParameterError, match=r"reference\.n_joints"):
        PaperController(
            robot1,
            PaperControllerConfig(JointVelocityProfile(np.zeros(5)), (SegmentConfig((1,)),)),
        )
    with pytest.raises(InvalidParameterError, match=r"position\.kp"):
        SegmentConfig((1, 2, 3), position=PositionGains(kp=(1.0, 2.0)))
    with pytest.raises(InvalidParameterError, match=r"force\.contact_threshold"):
        ForceTaskConfig(14, truss, ForceSchedule.constant(10.0), contact_threshold=0.0)
