"""The simulator: conservation, control, stopping rules, determinism and logs (no contact)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.control import JointPDController, ZeroTorqueController
from hrsm.errors import InvalidParameterError, InvalidStateError, SimulationDiverged
from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.params import chain_arm
from hrsm.sim import (
    Command,
    Disturbance,
    ForceSensorConfig,
    Measurement,
    SimulationConfig,
    Simulator,
    default_physics_step,
    load_run,
)


@pytest.fixture(scope="module")
def attitude_world() -> World:
    return World(Robot.paper(2, "attitude"))


def _angular_momentum_about_pivot(world: World, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    pin.computeCentroidalMomentum(world.model, world.data, q, v)
    return world.data.hg.angular + np.cross(world.data.com[0], world.data.hg.linear)


def test_default_step_gives_ten_steps_per_contact() -> None:
    assert default_physics_step() == pytest.approx(5e-4)
    assert SimulationConfig().dt_sim == pytest.approx(5e-4)


def test_free_motion_conserves_energy_and_momentum(attitude_world: World) -> None:
    world = attitude_world
    rng = np.random.default_rng(11)
    q0 = world.initial_configuration(world.robot.random_configuration(rng, 0.5))
    v0 = 0.3 * rng.standard_normal(world.nv)
    simulator = Simulator(world, ZeroTorqueController(24), SimulationConfig(log_dt=0.01))
    result = simulator.run(q0, v0, duration=5.0, progress=False)
    q, v = result.log["q"], result.log["v"]
    energy = [
        pin.computeKineticEnergy(world.model, world.data, a, b) for a, b in zip(q, v, strict=True)
    ]
    momentum = np.array(
        [_angular_momentum_about_pivot(world, a, b) for a, b in zip(q, v, strict=True)]
    )
    energy_drift = np.max(np.abs(np.array(energy) - energy[0])) / energy[0]
    momentum_drift = np.max(np.linalg.norm(momentum - momentum[0], axis=1)) / np.linalg.norm(
        momentum[0]
    )
    assert energy_drift < 1e-6, f"kinetic energy drifted by {energy_drift:.3g} over 5 s"
    assert momentum_drift < 1e-6, f"angular momentum drifted by {momentum_drift:.3g} over 5 s"
    assert np.linalg.norm(q[-1, 4:] - q[0, 4:]) > 0.1, "the arm should actually have moved"


def test_joint_pd_reaches_set_point() -> None:
    # A short chain of paper links: decentralised PD on all 24 joints converges too, but its
    # slowest coupled modes take tens of seconds (cond(M) ~ 4e5).
    world = World(Robot.from_params(chain_arm(6), "fixed"))
    target = 0.3 * np.sin(np.arange(1, 7))
    # gains from each joint's inertia M_jj: 2 rad/s, critically damped per joint
    inertia = np.diag(world.robot.mass_matrix(target))
    controller = JointPDController(target, kp=4.0 * inertia, kd=4.0 * inertia)
    result = Simulator(world, controller, SimulationConfig(log_dt=0.01)).run(
        world.initial_configuration(np.zeros(6)), duration=8.0, progress=False
    )
    final = result.log["q"][-1]
    error = np.max(np.abs(final - target))
    assert error < 2e-3, f"PD left an error of {error:.3g} rad after 8 s"
    assert np.max(np.abs(result.log["v"][-1])) < 1e-2


def test_torques_saturate_and_are_logged() -> None:
    world = World(Robot.paper(1, "fixed"))
    controller = JointPDController(np.full(24, 1.0), kp=1000.0, kd=1.0)
    config = SimulationConfig(joint_torque_limit=5.0)
    result = Simulator(world, controller, config).run(
        world.initial_configuration(np.zeros(24)), duration=0.01, progress=False
    )
    assert np.max(np.abs(result.log["tau_applied"])) <= 5.0
    assert np.max(np.abs(result.log["tau_commanded"])) > 5.0
    assert result.log["torque_saturated"][0]
    assert result.info["torque_saturation_ticks"] > 0


def test_unstable_run_raises_and_keeps_partial_log(tmp_path) -> None:
    world = World(Robot.paper(1, "fixed"))
    controller = JointPDController(np.full(24, 0.5), kp=1e9, kd=1.0)
    config = SimulationConfig(joint_torque_limit=1e12)
    with pytest.raises(SimulationDiverged) as info:
        Simulator(world, controller, config).run(
            world.initial_configuration(np.zeros(24)),
            duration=2.0,
            out_dir=tmp_path,
            progress=False,
        )
    error = info.value
    assert 0.0 < error.time < 2.0 and error.cause
    assert f"t = {error.time:.6f}" in str(error)
    run = load_run(tmp_path)
    assert run.info["status"] == "diverged" and run.info["failure_cause"] == error.cause
    assert 1 <= run.log["time"].size < 2001
    assert np.all(np.isfinite(run.log["q"])), "the log keeps only accepted, finite samples"


def test_interrupt_saves_partial_log(tmp_path) -> None:
    class Interrupting:
        def compute(self, measurement: Measurement) -> Command:
            if measurement.time >= 0.05:
                raise KeyboardInterrupt
            return Command.of(np.zeros(24))

    world = World(Robot.paper(1, "fixed"))
    with pytest.raises(KeyboardInterrupt):
        Simulator(world, Interrupting()).run(
            world.initial_configuration(np.zeros(24)),
            duration=1.0,
            out_dir=tmp_path,
            progress=False,
        )
    run = load_run(tmp_path)
    assert run.info["status"] == "interrupted"
    assert run.log["time"][-1] == pytest.approx(0.049, abs=1e-9)


def test_measurement_is_read_only(attitude_world: World) -> None:
    seen = {}

    class Meddling:
        def compute(self, measurement: Measurement) -> Command:
            with pytest.raises(ValueError, match="read-only"):
                measurement.joint_angles[0] = 1.0
            seen["base"] = measurement.base_quaternion.copy()
            return Command.of(np.zeros(24))

    world = attitude_world
    Simulator(world, Meddling()).run(
        world.initial_configuration(world.robot.neutral()), duration=0.002, progress=False
    )
    np.testing.assert_allclose(seen["base"], [0, 0, 0, 1])


def _object_world() -> World:
    cylinder = Cylinder("object", radius=0.3, length=0.6, center=(2.0, 3.0, 0.0))
    return World(Robot.paper(2, "attitude"), free_object=FreeObject(cylinder, mass=100.0))


def test_measurements_are_snapshots_nothing_can_write_into(attitude_world: World) -> None:
    """Each tick's arrays are views of that tick's read-only copies: later ticks leave them."""
    kept: list[tuple[Measurement, dict[str, np.ndarray]]] = []
    fields = ("arm_q", "arm_v", "joint_angles", "joint_rates", "base_quaternion", "base_rate")

    class Keeping:
        def compute(self, measurement: Measurement) -> Command:
            values = {name: getattr(measurement, name) for name in fields}
            for name, array in values.items():
                owner = array if array.base is None else array.base
                assert not array.flags.writeable and not owner.flags.writeable, name
            kept.append((measurement, {name: array.copy() for name, array in values.items()}))
            return Command.of(np.ones(24), np.full(3, 0.1))

    world = attitude_world
    Simulator(world, Keeping()).run(
        world.initial_configuration(world.robot.neutral()), duration=0.01, progress=False
    )
    assert len(kept) == 10
    for measurement, copies in kept:
        for name, copy in copies.items():
            np.testing.assert_array_equal(getattr(measurement, name), copy, err_msg=name)
    moved = kept[-1][0].joint_rates
    assert not np.array_equal(kept[0][0].joint_rates, moved)  # the state moved on
    np.testing.assert_array_equal(kept[-1][0].joint_angles, kept[-1][0].arm_q[4:])


@pytest.mark.parametrize("base", ["fixed", "attitude"])
def test_measurement_views_of_the_row_equal_the_general_path(base: str) -> None:
    """The per-tick plan (shared views of one row copy) gives the fields the general path does."""
    cylinder = Cylinder("object", radius=0.3, length=0.6, center=(2.0, 3.0, 0.0))
    world = World(Robot.paper(2, base), free_object=FreeObject(cylinder, mass=100.0))
    config = SimulationConfig(sensors=(ForceSensorConfig(3), ForceSensorConfig(20)))
    simulator = Simulator(world, ZeroTorqueController(24), config)
    q0 = world.initial_configuration(world.robot.neutral())
    rng = np.random.default_rng(3)
    simulator.reset(q0, rng.normal(size=world.nv))
    simulator._readings[:] = [1.5, 2.5]
    simulator._sensor_parameters = ()  # keep these readings (no draws between the two)
    assert simulator._plan is not None
    planned = simulator._measure(0.25)
    simulator._plan = None
    general = simulator._measure(0.25)
    for name in Measurement.__dataclass_fields__:
        value, expected = getattr(planned, name), getattr(general, name)
        if expected is None:
            assert value is None, name
            continue
        if isinstance(expected, np.ndarray):
            assert value.dtype == expected.dtype and not value.flags.writeable, name
        np.testing.assert_array_equal(value, expected, err_msg=name)
    np.testing.assert_array_equal(planned.sensor_forces, [1.5, 2.5])


def test_measurement_copies_what_it_is_given() -> None:
    angles = np.zeros(3)
    view_of_writeable = angles[:]
    view_of_writeable.flags.writeable = False
    frozen = np.ones(3)
    frozen.flags.writeable = False
    measurement = Measurement(
        time=0.0,
        arm_q=[0.0, 0.0, 0.0],
        arm_v=view_of_writeable,
        joint_angles=angles,
        joint_rates=frozen,
        base_quaternion=None,
        base_rate=None,
        object_pose=None,
        object_twist=None,
        sensor_links=[2],
        sensor_forces=np.array([1], dtype=int),
    )
    angles[:] = 5.0  # the caller's arrays change; the snapshot does not
    np.testing.assert_array_equal(measurement.joint_angles, np.zeros(3))
    np.testing.assert_array_equal(measurement.arm_v, np.zeros(3))
    assert measurement.joint_rates is frozen  # already read-only and owning: kept
    assert measurement.sensor_forces.dtype == float and measurement.sensor_links.dtype == int
    for array in (measurement.arm_q, measurement.joint_angles, measurement.sensor_links):
        assert not array.flags.writeable


def test_disturbance_changes_object_momentum_by_its_impulse() -> None:
    world = _object_world()
    force = np.array([3.0, -2.0, 1.0])
    config = SimulationConfig(disturbances=(Disturbance(0.1, 0.6, tuple(force), (0.0, 0.0, 0.5)),))
    q0 = world.initial_configuration(world.robot.neutral())
    result = Simulator(world, ZeroTorqueController(24), config).run(
        q0, duration=1.0, progress=False
    )
    pose, twist = result.log["object_pose"][-1], result.log["object_velocity"][-1]
    rotation = pin.XYZQUATToSE3(pose).rotation
    momentum = 100.0 * rotation @ twist[:3]
    np.testing.assert_allclose(momentum, force * 0.5, rtol=1e-9, atol=1e-9)


def test_determinism_and_round_trip(tmp_path) -> None:
    world = World(Robot.paper(1, "fixed"))
    config = SimulationConfig(seed=5, sensors=(ForceSensorConfig(14, noise_std=0.5, bias=1.0),))
    controller = JointPDController(np.full(24, 0.1), kp=50.0, kd=5.0)
    q0 = world.initial_configuration(np.zeros(24))
    first = Simulator(world, controller, config).run(
        q0, duration=0.2, out_dir=tmp_path / "a", progress=False
    )
    second = Simulator(world, controller, config).run(q0, duration=0.2, progress=False)
    assert first.log.keys() == second.log.keys()
    for name in first.log:
        assert np.array_equal(first.log[name], second.log[name]), f"channel {name} differs"
    assert np.std(first.log["sensor_forces"]) > 0.1, "sensor noise should be present"
    loaded = load_run(tmp_path / "a")
    for name in first.log:
        assert np.array_equal(loaded.log[name], first.log[name]), f"channel {name} round trip"
    assert loaded.info["seed"] == 5 and loaded.info["realtime_factor"] > 0
    assert loaded.info["versions"]["pin"]
    with np.load(tmp_path / "a" / "log.npz", allow_pickle=False) as archive:
        assert "q" in archive.files


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"dt_sim": 3e-4}, "dt_ctrl"),
        ({"dt_sim": -1.0}, "dt_sim"),
        ({"log_dt": 7.5e-4}, "log_dt"),
        ({"base_torque_limit": 0.0}, "base_torque_limit"),
        ({"sensors": (ForceSensorConfig(3), ForceSensorConfig(3))}, "sensors.link"),
        ({"integrator": "rk45"}, "integrator"),
    ],
)
def test_bad_config(kwargs: dict, field: str) -> None:
    with pytest.raises(InvalidParameterError, match=field.replace(".", r"\.")):
        SimulationConfig(**kwargs)


def test_bad_sensor_and_state() -> None:
    with pytest.raises(InvalidParameterError, match=r"sensor\.noise_std"):
        ForceSensorConfig(3, noise_std=-1.0)
    world = World(Robot.paper(1, "fixed"))
    with pytest.raises(InvalidParameterError, match=r"sensor\.link"):
        Simulator(
            world, ZeroTorqueController(24), SimulationConfig(sensors=(ForceSensorConfig(30),))
        )
    simulator = Simulator(world, ZeroTorqueController(24))
    with pytest.raises(InvalidStateError, match="q"):
        simulator.run(np.zeros(5), duration=0.1, progress=False)
    q = world.initial_configuration(np.zeros(24))
    q[3] = np.nan
    with pytest.raises(InvalidStateError, match="finite"):
        simulator.run(q, duration=0.1, progress=False)
    with pytest.raises(InvalidParameterError, match="duration"):
        simulator.run(world.initial_configuration(np.zeros(24)), duration=0.0, progress=False)


def test_load_run_errors(tmp_path) -> None:
    from hrsm.errors import HrsmError

    with pytest.raises(HrsmError, match="does not exist"):
        load_run(tmp_path / "nothing")
    with pytest.raises(HrsmError, match=r"no log\.npz"):
        load_run(tmp_path)


def test_overflow_inside_a_step_is_a_divergence(tmp_path) -> None:
    class Exploding:
        """A contact model whose force overflows at the second stage of the fifth step."""

        calls = 0

        def reset(self) -> None:
            self.calls = 0

        def commit(self, memory) -> None:
            pass

        def evaluate(self, q, v):
            self.calls += 1
            if self.calls > 17:
                raise OverflowError(34, "Numerical result out of range")
            return _NoContact(q.size, v.size)

    world = World(Robot.paper(1, "fixed"))
    simulator = Simulator(world, ZeroTorqueController(24), contact_model=Exploding())
    with pytest.raises(SimulationDiverged, match="numerical failure") as info:
        simulator.run(
            world.initial_configuration(np.zeros(24)),
            duration=0.1,
            out_dir=tmp_path,
            progress=False,
        )
    assert info.value.time == pytest.approx(5e-4 * 5)
    assert load_run(tmp_path).info["status"] == "diverged"


class _NoContact:
    def __init__(self, nq: int, nv: int) -> None:
        self.generalized_force = np.zeros(nv)
        self.contacts = ()
        self.normal_forces = np.zeros(0)
        self.forces_world = np.zeros((0, 3))
        self.object_force_world = np.zeros(3)
        self.object_moment_world = np.zeros(3)
        self.memory = None
