"""Turn a validated scenario file into the objects a run needs."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TypeVar

import numpy as np

from hrsm.analysis.metrics import ForcePhase, MetricsSpec
from hrsm.contact import ContactModel
from hrsm.control import (
    AttitudeConfig,
    AttitudeGains,
    AvoidanceConfig,
    AvoidanceGains,
    ForceGains,
    ForceSchedule,
    ForceTaskConfig,
    ImpedanceGains,
    JointVelocityProfile,
    ObjectStabilisationGains,
    ObjectTransportConfig,
    PaperController,
    PaperControllerConfig,
    PositionGains,
    SegmentConfig,
    SelfCollisionConfig,
    SelfCollisionGains,
    VelocityBump,
)
from hrsm.control.qp import QPController
from hrsm.errors import HrsmError, ScenarioError
from hrsm.model import Robot
from hrsm.model.world import Cylinder, FreeObject, World
from hrsm.params import (
    SCENARIO1_AXES,
    SCENARIO2_AXES,
    ArmParameters,
    axes_from_letters,
)
from hrsm.scenarios.qp_builder import build_qp_controller
from hrsm.scenarios.schema import CylinderSection, ForceSection, ScenarioFile
from hrsm.sim import ForceSensorConfig, SimulationConfig, Simulator

__all__ = ["ScenarioSetup", "build_scenario", "force_schedule"]

T = TypeVar("T")


@contextmanager
def _section(source: str, key: str) -> Iterator[None]:
    """Re-raise hrsm errors raised while building ``key`` as a ScenarioError naming it."""
    try:
        yield
    except ScenarioError:
        raise
    except HrsmError as error:
        raise ScenarioError(source, key, str(error)) from None


def _build(source: str, key: str, factory: Callable[[], T]) -> T:
    with _section(source, key):
        return factory()


@dataclass
class ScenarioSetup:
    """Everything a scenario run needs, built from its file.

    Attributes:
        scenario: The validated file.
        source: Where it came from (for messages).
        world: Arm, obstacles, object.
        controller: The paper's controller (eq. 64) or the QP controller, configured by the
            file.
        controller_kind: ``"paper"`` or ``"qp"``.
        config: Simulation settings.
        contact_model: The contact model of the world.
        q0: Initial world configuration.
        metrics: What the metrics refer to.
        impedance: Whether the impedance is on in this run.
        duration: Simulated time [s].
    """

    scenario: ScenarioFile
    source: str
    world: World
    controller: PaperController | QPController
    config: SimulationConfig
    contact_model: ContactModel
    q0: np.ndarray
    metrics: MetricsSpec
    impedance: bool
    duration: float
    controller_kind: str = "paper"

    def simulator(self) -> Simulator:
        """A simulator for this setup (fresh controller state is the caller's concern)."""
        return Simulator(
            self.world,
            self.controller,
            self.config,
            contact_model=self.contact_model,
            description={
                "scenario": self.scenario.name,
                "description": self.scenario.description,
                "impedance": self.impedance,
                "controller": self.controller_kind,
                "scenario_file": self.scenario.model_dump(mode="json"),
            },
        )


def _cylinder(section: CylinderSection) -> Cylinder:
    return Cylinder(
        name=section.name,
        radius=section.radius,
        length=section.length,
        center=tuple(section.center),
        axis=tuple(section.axis),
    )


def force_schedule(section: ForceSection | list[list[float]]) -> ForceSchedule:
    """F_d(t) from ``[[t_start, F_d], ...]``: zero before the first start time (if > 0)."""
    pairs = section if isinstance(section, list) else section.schedule
    times = [float(t) for t, _ in pairs]
    values = [float(f) for _, f in pairs]
    if times[0] <= 0.0:
        return ForceSchedule(tuple(times[1:]), tuple(values[1:]), initial=values[0])
    return ForceSchedule(tuple(times), tuple(values), initial=0.0)


def _arm(scenario: ScenarioFile, source: str) -> tuple[Robot, ArmParameters]:
    axes = scenario.model.axes
    base = scenario.model.base
    if axes in ("table1", "table4"):
        robot = _build(source, "model", lambda: Robot.paper(1 if axes == "table1" else 2, base))
        return robot, robot.arm
    letters = {"table1": SCENARIO1_AXES, "table4": SCENARIO2_AXES}.get(axes, axes)
    arm = _build(
        source,
        "model.axes",
        lambda: ArmParameters(
            n_links=len(letters), joint_axes=axes_from_letters(letters), name="hrsm_custom"
        ),
    )
    return _build(source, "model", lambda: Robot.from_params(arm, base)), arm


def build_scenario(
    scenario: ScenarioFile,
    source: str = "<scenario>",
    *,
    impedance: bool | None = None,
    duration: float | None = None,
    seed: int | None = None,
    controller: str | None = None,
) -> ScenarioSetup:
    """Build world, controller, simulation settings and metrics spec from a scenario.

    Args:
        scenario: The validated file (:func:`hrsm.scenarios.load_scenario`).
        source: Its name, for error messages.
        impedance: Override ``controller.impedance`` (``--no-impedance``; the paper
            controller's switch: the QP controller's force task is always the impedance).
        controller: Override ``controller.kind``: ``"paper"`` or ``"qp"`` (``--controller``).
        duration: Override ``simulation.duration`` [s].
        seed: Override ``simulation.seed``.

    Raises:
        ScenarioError: a value the file's schema accepts but the model rejects, naming the key.
    """
    robot, arm = _arm(scenario, source)
    n = arm.n_links
    cylinders: dict[str, Cylinder] = {}
    obstacles = []
    for index, section in enumerate(scenario.obstacles):
        cylinder = _build(source, f"obstacles[{index}]", lambda s=section: _cylinder(s))
        obstacles.append(cylinder)
        cylinders[cylinder.name] = cylinder
    free_object = None
    if scenario.object is not None:
        section = scenario.object
        free_object = _build(source, "object", lambda: FreeObject(_cylinder(section), section.mass))
        cylinders[section.name] = free_object.cylinder
    world = _build(source, "obstacles", lambda: World(robot, obstacles, free_object))

    # initial state
    angles = np.zeros(n)
    for key, value in scenario.initial.joint_angles_deg.items():
        joint = int(key)
        if joint > n:
            raise ScenarioError(source, f"initial.joint_angles_deg.{key}", f"no joint {joint}")
        angles[joint - 1] = math.radians(value)
    q_arm = _build(
        source,
        "initial",
        lambda: robot.configuration(angles, scenario.initial.base_quaternion),
    )
    q0 = world.initial_configuration(q_arm)

    def check_link(key: str, link: int) -> None:
        if not 1 <= link <= n:
            raise ScenarioError(source, key, f"link {link} is not a link of the arm (1..{n})")

    for i, sensor in enumerate(scenario.sensors):
        check_link(f"sensors[{i}].link", sensor.link)
    for i, segment in enumerate(scenario.controller.segments):
        for j in segment.joints:
            check_link(f"controller.segments[{i}].joints", j)
        if segment.force is not None:
            check_link(f"controller.segments[{i}].force.link", segment.force.link)
            if segment.force.link not in [s.link for s in scenario.sensors]:
                raise ScenarioError(
                    source,
                    f"controller.segments[{i}].force.link",
                    f"link {segment.force.link} has no [[sensors]] entry: the controller reads "
                    "its force from a sensor",
                )
    if scenario.controller.qp is not None:
        for i, task in enumerate(scenario.controller.qp.tasks):
            if task.kind == "contact_force" and task.link not in [s.link for s in scenario.sensors]:
                raise ScenarioError(
                    source,
                    f"controller.qp.tasks[{i}].link",
                    f"link {task.link} has no [[sensors]] entry: the force task reads a sensor",
                )
    check_link("metrics.force_link", scenario.metrics.force_link)
    for j in scenario.metrics.impedance_links:
        check_link("metrics.impedance_links", j)

    # simulation
    simulation = scenario.simulation
    sensors = tuple(
        _build(
            source,
            f"sensors[{i}]",
            lambda s=s: ForceSensorConfig(
                s.link,
                s.noise_std,
                s.bias,
                s.dropout_probability,
                math.inf if s.saturation is None else s.saturation,
            ),
        )
        for i, s in enumerate(scenario.sensors)
    )
    config = _build(
        source,
        "simulation",
        lambda: SimulationConfig(
            dt_sim=simulation.dt_sim,
            dt_ctrl=simulation.dt_ctrl,
            log_dt=simulation.log_dt,
            seed=simulation.seed if seed is None else seed,
            joint_torque_limit=simulation.joint_torque_limit,
            base_torque_limit=simulation.base_torque_limit,
            max_penetration=simulation.max_penetration,
            sensors=sensors,
            integrator=simulation.integrator,
        ),
    )

    # the planned motion
    bumps = []
    for i, bump in enumerate(scenario.reference.bumps):
        delta = (
            [math.radians(d) for d in bump.displacement_deg]
            if isinstance(bump.displacement_deg, list)
            else math.radians(bump.displacement_deg)
        )
        bumps.append(
            _build(
                source,
                f"reference.bumps[{i}]",
                lambda b=bump, d=delta: VelocityBump.displacement(b.t0, b.t1, tuple(b.joints), d),
            )
        )
    reference = _build(
        source, "reference", lambda: JointVelocityProfile(angles.copy(), tuple(bumps))
    )

    # the controller
    controller_section = scenario.controller

    def target(key: str, name: str) -> Cylinder:
        if name not in cylinders:
            raise ScenarioError(source, key, f"no obstacle or object named {name!r}")
        return cylinders[name]

    kind = controller_section.kind if controller is None else controller
    if kind not in ("paper", "qp"):
        raise ScenarioError(source, "controller.kind", f"{kind!r}: expected 'paper' or 'qp'")
    if kind == "qp":
        if controller_section.qp is None:
            raise ScenarioError(
                source, "controller.qp", "no [controller.qp] section: the file has no QP controller"
            )
        if impedance is False:
            raise ScenarioError(
                source,
                "--no-impedance",
                "switches the paper controller's impedance; the QP controller's force task is "
                "the impedance of eq. (23) itself",
            )
        use_impedance = True
        qp_section = controller_section.qp
        built_controller: PaperController | QPController = build_qp_controller(
            controller_section.qp,
            robot,
            reference,
            cylinders,
            None if scenario.object is None else scenario.object.name,
            angles.copy(),
            torque_limit=robot.arm.joint_torque_limit
            if simulation.joint_torque_limit is None
            else simulation.joint_torque_limit,
            base_torque_limit=simulation.base_torque_limit,
            schedule_of=force_schedule,
            build=lambda key, factory: _build(source, key, factory),
            source=source,
        )
    else:
        if not controller_section.segments:
            raise ScenarioError(
                source, "controller.segments", "the paper controller needs [[controller.segments]]"
            )
        use_impedance = controller_section.impedance if impedance is None else impedance
        qp_section = None
        built_controller = _paper_controller(
            scenario, source, robot, reference, target, free_object, use_impedance
        )

    # metrics
    run_duration = simulation.duration if duration is None else float(duration)
    metrics_section = scenario.metrics
    phases: list[ForcePhase] = []
    schedules = (
        [
            task.schedule
            for task in qp_section.tasks
            if task.kind == "contact_force" and task.link == metrics_section.force_link
        ]
        if qp_section is not None
        else [
            seg.force.schedule
            for seg in controller_section.segments
            if seg.force is not None and seg.force.link == metrics_section.force_link
        ]
    )
    for schedule in schedules:
        if schedule is not None:
            for k, (t_start, value) in enumerate(schedule):
                t_end = schedule[k + 1][0] if k + 1 < len(schedule) else simulation.duration
                phases.append(ForcePhase(float(t_start), float(t_end), float(value)))
    metrics = MetricsSpec(
        impedance_links=tuple(metrics_section.impedance_links),
        force_link=metrics_section.force_link,
        force_phases=tuple(phases),
        tracking_interval=tuple(metrics_section.tracking_interval)
        if metrics_section.tracking_interval
        else None,
        tracking_joints=tuple(metrics_section.tracking_joints)
        if metrics_section.tracking_joints
        else None,
        carrying_interval=tuple(metrics_section.carrying_interval)
        if metrics_section.carrying_interval
        else None,
        grip_start=metrics_section.grip_start,
        obstacles=tuple(metrics_section.obstacles),
    )
    if run_duration <= 0.0 or not math.isfinite(run_duration):
        raise ScenarioError(source, "simulation.duration", f"{run_duration} is not a time > 0")
    return ScenarioSetup(
        scenario=scenario,
        source=source,
        world=world,
        controller=built_controller,
        config=config,
        contact_model=ContactModel(world),
        q0=q0,
        metrics=metrics,
        impedance=use_impedance,
        duration=run_duration,
        controller_kind=kind,
    )


def _paper_controller(
    scenario: ScenarioFile,
    source: str,
    robot: Robot,
    reference: JointVelocityProfile,
    target: Callable[[str, str], Cylinder],
    free_object: FreeObject | None,
    use_impedance: bool,
) -> PaperController:
    """The paper's controller (eq. 64) of ``[controller]``."""
    controller_section = scenario.controller
    segments = []
    for i, seg in enumerate(controller_section.segments):
        key = f"controller.segments[{i}]"
        force = None
        if seg.force is not None:
            f = seg.force
            force = _build(
                source,
                f"{key}.force",
                lambda f=f, k=key: ForceTaskConfig(
                    sensor_link=f.link,
                    target=target(f"{k}.force.target", f.target),
                    schedule=force_schedule(f),
                    gains=ForceGains(f.kp, f.ki, tuple(f.damping), f.integral_limit),
                    follow_object=scenario.object is not None and f.target == scenario.object.name,
                    contact_threshold=f.contact_threshold,
                ),
            )
        impedance_gains = None
        if seg.impedance is not None:
            imp = seg.impedance
            impedance_gains = _build(
                source,
                f"{key}.impedance",
                lambda imp=imp: ImpedanceGains(
                    tuple(imp.joints),
                    imp.inertia if isinstance(imp.inertia, float) else tuple(imp.inertia),
                    imp.damping if isinstance(imp.damping, float) else tuple(imp.damping),
                ),
            )
        segments.append(
            _build(
                source,
                key,
                lambda seg=seg, force=force, imp=impedance_gains: SegmentConfig(
                    joints=tuple(seg.joints),
                    position=PositionGains(
                        seg.kp if isinstance(seg.kp, float) else tuple(seg.kp),
                        seg.kd if isinstance(seg.kd, float) else tuple(seg.kd),
                    ),
                    force=force,
                    impedance=imp,
                    name=seg.name,
                ),
            )
        )
    transport = None
    if controller_section.transport is not None:
        tr = controller_section.transport
        if free_object is None:
            raise ScenarioError(source, "controller.transport", "needs an [object] to carry")
        transport = _build(
            source,
            "controller.transport",
            lambda: ObjectTransportConfig(
                target=free_object.cylinder,
                goal=tuple(tr.goal),
                t0=tr.t0,
                t1=tr.t1,
                candidate_links=tuple(tr.candidate_links),
                contact_gap=tr.contact_gap,
                gains=ObjectStabilisationGains(
                    tuple(tr.kp1), tuple(tr.kp2), tuple(tr.ks), tuple(tr.cd)
                ),
                mass_weighted=tr.mass_weighted,
                axis_subspaces=tuple(tr.axis_subspaces),
            ),
        )
    avoidance = None
    if controller_section.avoidance is not None:
        av = controller_section.avoidance
        avoided = tuple(
            target(f"controller.avoidance.obstacles[{i}]", name)
            for i, name in enumerate(av.obstacles)
        )
        avoidance = _build(
            source,
            "controller.avoidance",
            lambda: AvoidanceConfig(
                avoided,
                AvoidanceGains(av.kp1, av.kp2, av.safety_distance, av.margin),
                av.mass_weighted,
            ),
        )
    self_collision = None
    if controller_section.self_collision is not None:
        sc = controller_section.self_collision
        self_collision = _build(
            source,
            "controller.self_collision",
            lambda: SelfCollisionConfig(
                tuple(sc.group_a),
                tuple(sc.group_b),
                SelfCollisionGains(sc.k1, sc.k2, sc.safety_distance, sc.margin),
                sc.null_space,
            ),
        )
    attitude = None
    if controller_section.attitude is not None:
        at = controller_section.attitude
        attitude = _build(
            source,
            "controller.attitude",
            lambda: AttitudeConfig(AttitudeGains(tuple(at.kp), tuple(at.kd)), tuple(at.target)),
        )
    controller_config = _build(
        source,
        "controller",
        lambda: PaperControllerConfig(
            reference=reference,
            segments=tuple(segments),
            impedance=use_impedance,
            object_transport=transport,
            avoidance=avoidance,
            self_collision=self_collision,
            attitude=attitude,
            bias_compensation=controller_section.bias_compensation,
            corrected_position=controller_section.corrected_position,
            force_before_contact=controller_section.force_before_contact,
        ),
    )
    return _build(source, "controller", lambda: PaperController(robot, controller_config))
