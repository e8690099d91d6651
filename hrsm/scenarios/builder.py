"""Turn a validated scenario file into the objects a run needs: one builder per section.

``[model]``, ``[[obstacles]]``/``[object]``, ``[initial]``, ``[simulation]``/``[[sensors]]``
and ``[metrics]`` are built here, ``[reference]`` in :mod:`~hrsm.scenarios.references`, the
controllers in :mod:`~hrsm.scenarios.paper_builder` and :mod:`~hrsm.scenarios.qp_builder`;
``[[claims]]`` in :func:`build_claims`. Every builder names the key it builds in its errors
(:class:`~hrsm.scenarios.context.BuildContext`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from hrsm.analysis.claims import Claim
from hrsm.analysis.metrics import ForcePhase, MetricsSpec
from hrsm.contact import ContactModel
from hrsm.control import ForceSchedule, JointVelocityProfile, PaperController
from hrsm.control.qp import QPController
from hrsm.model import Robot
from hrsm.model.world import FreeObject, World
from hrsm.params import (
    SCENARIO1_AXES,
    SCENARIO2_AXES,
    ArmParameters,
    axes_from_letters,
)
from hrsm.scenarios.context import BuildContext, pair
from hrsm.scenarios.paper_builder import build_paper_controller
from hrsm.scenarios.qp_builder import build_qp_controller
from hrsm.scenarios.references import build_joint_motion
from hrsm.scenarios.schema import ContactForceTaskSection, ScenarioFile
from hrsm.sim import SimulationConfig, Simulator

__all__ = ["ScenarioSetup", "build_claims", "build_metrics_spec", "build_scenario"]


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

    def simulator(self, record: Mapping[str, Any] | None = None) -> Simulator:
        """A simulator for this setup (fresh controller state is the caller's concern).

        ``record``: further entries of run.json's ``description`` (a comparison arm's changes).
        """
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
                "scenario_file": self.scenario.data,
                **(record or {}),
            },
        )


def _arm(context: BuildContext, scenario: ScenarioFile) -> Robot:
    """The arm of ``[model]``: a paper table or one axis letter per joint."""
    axes = scenario.model.axes
    base = scenario.model.base
    if axes in ("table1", "table4"):
        with context.key("model"):
            return Robot.paper(1 if axes == "table1" else 2, base)
    letters = {"table1": SCENARIO1_AXES, "table4": SCENARIO2_AXES}.get(axes, axes)
    with context.key("model.axes"):
        arm = ArmParameters(
            n_links=len(letters), joint_axes=axes_from_letters(letters), name="hrsm_custom"
        )
    with context.key("model"):
        return Robot.from_params(arm, base)


def _world(context: BuildContext, scenario: ScenarioFile, robot: Robot) -> World:
    """Arm, ``[[obstacles]]`` and ``[object]``."""
    obstacles = []
    for index, section in enumerate(scenario.obstacles):
        with context.key(f"obstacles[{index}]"):
            obstacles.append(section.cylinder())
    free_object = None
    if scenario.object is not None:
        with context.key("object"):
            free_object = FreeObject(scenario.object.cylinder(), scenario.object.mass)
    with context.key("obstacles"):
        return World(robot, obstacles, free_object)


def _initial_angles(context: BuildContext, scenario: ScenarioFile, n_links: int) -> np.ndarray:
    """θ(0) [rad] of ``[initial]``, shape (n_links,): the file's angles, others 0."""
    angles = np.zeros(n_links)
    for key, value in scenario.initial.joint_angles_deg.items():
        joint = int(key)
        if joint > n_links:
            raise context.error(f"initial.joint_angles_deg.{key}", f"no joint {joint}")
        angles[joint - 1] = math.radians(value)
    return angles


def _check_links(context: BuildContext, scenario: ScenarioFile, n_links: int) -> None:
    """Every link a table names is a link of the arm; every force task reads a sensor."""

    def check(key: str, link: int) -> None:
        if not 1 <= link <= n_links:
            raise context.error(key, f"link {link} is not a link of the arm (1..{n_links})")

    sensed = [s.link for s in scenario.sensors]
    for i, sensor in enumerate(scenario.sensors):
        check(f"sensors[{i}].link", sensor.link)
    for i, segment in enumerate(scenario.controller.segments):
        for j in segment.joints:
            check(f"controller.segments[{i}].joints", j)
        if segment.force is not None:
            link = segment.force.sensor_link
            check(f"controller.segments[{i}].force.link", link)
            if link not in sensed:
                raise context.error(
                    f"controller.segments[{i}].force.link",
                    f"link {link} has no [[sensors]] entry: the controller reads "
                    "its force from a sensor",
                )
    if scenario.controller.qp is not None:
        for i, task in enumerate(scenario.controller.qp.tasks):
            if isinstance(task, ContactForceTaskSection) and task.link not in sensed:
                raise context.error(
                    f"controller.qp.tasks[{i}].link",
                    f"link {task.link} has no [[sensors]] entry: the force task reads a sensor",
                )
    check("metrics.force_link", scenario.metrics.force_link)
    for j in scenario.metrics.impedance_links:
        check("metrics.impedance_links", j)


def _simulation(
    context: BuildContext, scenario: ScenarioFile, seed: int | None
) -> SimulationConfig:
    """``[simulation]`` and ``[[sensors]]`` (``seed`` overrides the file's), plus the skins.

    A segment whose impedance reads ``sensing = "segment"`` gets a sensor on every link of
    its impedance joints that has none, with its force link's noise model (bias, noise,
    dropout, saturation), after the file's sensors.
    """
    sensors = list(scenario.sensors)
    for segment in scenario.controller.segments:
        if segment.impedance is None or segment.impedance_sensing != "segment":
            continue
        if segment.force is None:
            continue  # SegmentConfig rejects an impedance without a force task
        model = next(s for s in sensors if s.link == segment.force.sensor_link)
        for link in segment.impedance.joints:
            if all(s.link != link for s in sensors):
                sensors.append(replace(model, link=link))
    simulation = scenario.simulation.config
    with context.key("simulation"):
        return replace(
            simulation,
            seed=simulation.seed if seed is None else seed,
            sensors=tuple(sensors),
        )


def _controller(
    context: BuildContext,
    scenario: ScenarioFile,
    kind: str,
    impedance: bool | None,
    world: World,
    reference: JointVelocityProfile,
    initial_angles: np.ndarray,
) -> tuple[PaperController | QPController, bool]:
    """The ``kind`` controller of ``[controller]`` and whether its impedance is on."""
    section = scenario.controller
    robot = world.robot
    if kind == "paper":
        use_impedance = section.impedance if impedance is None else impedance
        controller = build_paper_controller(context, section, robot, reference, use_impedance)
        return controller, use_impedance
    if kind != "qp":
        raise context.error("controller.kind", f"{kind!r}: expected 'paper' or 'qp'")
    if section.qp is None:
        raise context.error(
            "controller.qp", "no [controller.qp] section: the file has no QP controller"
        )
    if impedance is False:
        raise context.error(
            "--no-impedance",
            "switches the paper controller's impedance; the QP controller's force task is "
            "the impedance of eq. (23) itself",
        )
    joint_limit = scenario.simulation.config.joint_torque_limit
    controller_qp = build_qp_controller(
        context,
        section.qp,
        robot,
        reference,
        initial_angles,
        torque_limit=robot.arm.joint_torque_limit if joint_limit is None else joint_limit,
        base_torque_limit=scenario.simulation.config.base_torque_limit,
    )
    return controller_qp, True


def build_metrics_spec(scenario: ScenarioFile, controller: str = "paper") -> MetricsSpec:
    """What the metrics of ``[metrics]`` refer to, for a run of the ``controller`` kind.

    The force phases are the F_d schedule of the force task on ``metrics.force_link``: the
    paper controller's segment force task, or the QP's ``contact_force`` task.
    """
    section = scenario.metrics
    qp = scenario.controller.qp
    if controller == "qp" and qp is not None:
        schedules = [
            ForceSchedule.from_pairs(task.schedule)
            for task in qp.tasks
            if isinstance(task, ContactForceTaskSection) and task.link == section.force_link
        ]
    else:
        schedules = [
            segment.force.schedule
            for segment in scenario.controller.segments
            if segment.force is not None and segment.force.sensor_link == section.force_link
        ]
    duration = scenario.simulation.duration
    phases = [
        ForcePhase(float(t0), float(t1), float(value))
        for schedule in schedules
        for t0, t1, value in schedule.phases(duration)
    ]
    return MetricsSpec(
        impedance_links=tuple(section.impedance_links),
        force_link=section.force_link,
        force_phases=tuple(phases),
        tracking_interval=pair(section.tracking_interval) if section.tracking_interval else None,
        tracking_joints=tuple(section.tracking_joints) if section.tracking_joints else None,
        carrying_interval=pair(section.carrying_interval) if section.carrying_interval else None,
        grip_start=section.grip_start,
        obstacles=tuple(section.obstacles),
    )


def build_claims(scenario: ScenarioFile) -> tuple[Claim, ...]:
    """The claims of ``[[claims]]``, in the file's order (validated with the file)."""
    return tuple(section.claim() for section in scenario.claims)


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
    context = BuildContext(source)
    robot = _arm(context, scenario)
    world = _world(context, scenario, robot)
    cylinders = {c.name: c for c in world.obstacles}
    if world.free_object is not None:
        cylinders[world.free_object.cylinder.name] = world.free_object.cylinder
    context = replace(
        context,
        cylinders=cylinders,
        object_name=None if scenario.object is None else scenario.object.name,
    )
    angles = _initial_angles(context, scenario, robot.n_links)
    with context.key("initial"):
        q_arm = robot.configuration(angles, scenario.initial.base_quaternion)
    q0 = world.initial_configuration(q_arm)
    _check_links(context, scenario, robot.n_links)
    config = _simulation(context, scenario, seed)
    reference = build_joint_motion(context, scenario.reference, angles)

    kind = scenario.controller.kind if controller is None else controller
    built, use_impedance = _controller(
        context, scenario, kind, impedance, world, reference, angles.copy()
    )
    metrics = build_metrics_spec(scenario, kind)
    run_duration = scenario.simulation.duration if duration is None else float(duration)
    if run_duration <= 0.0 or not math.isfinite(run_duration):
        raise context.error("simulation.duration", f"{run_duration} is not a time > 0")
    return ScenarioSetup(
        scenario=scenario,
        source=source,
        world=world,
        controller=built,
        config=config,
        contact_model=ContactModel(world, narrow_phase=scenario.simulation.narrow_phase),
        q0=q0,
        metrics=metrics,
        impedance=use_impedance,
        duration=run_duration,
        controller_kind=kind,
    )
