"""Build the paper's controller (eq. 64) of a scenario from its ``[controller]`` section.

One function per table: ``[[controller.segments]]`` (with its ``force`` and ``impedance``),
``[controller.transport]``, ``[controller.avoidance]``, ``[controller.self_collision]``,
``[controller.attitude]``.
"""

from __future__ import annotations

from hrsm.control import (
    AttitudeConfig,
    AttitudeGains,
    AvoidanceConfig,
    AvoidanceGains,
    ForceGains,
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
)
from hrsm.model import Robot
from hrsm.model.world import FreeObject
from hrsm.scenarios.context import BuildContext, quaternion, vector3
from hrsm.scenarios.references import force_schedule
from hrsm.scenarios.schema import (
    AttitudeSection,
    AvoidanceSection,
    ControllerSection,
    ForceSection,
    ImpedanceSection,
    SegmentSection,
    SelfCollisionSection,
    TransportSection,
)

__all__ = ["build_paper_controller"]


def _gain(value: float | list[float]) -> float | tuple[float, ...]:
    return tuple(value) if isinstance(value, list) else value


def _force_task(context: BuildContext, key: str, section: ForceSection) -> ForceTaskConfig:
    target = context.target(f"{key}.target", section.target)
    with context.key(key):
        return ForceTaskConfig(
            sensor_link=section.link,
            target=target,
            schedule=force_schedule(section),
            gains=ForceGains(
                section.kp, section.ki, tuple(section.damping), section.integral_limit
            ),
            follow_object=section.target == context.object_name,
            contact_threshold=section.contact_threshold,
            approach_speed=section.approach_speed,
            approach_start=section.approach_start,
        )


def _impedance(context: BuildContext, key: str, section: ImpedanceSection) -> ImpedanceGains:
    with context.key(key):
        return ImpedanceGains(tuple(section.joints), _gain(section.inertia), _gain(section.damping))


def _segment(context: BuildContext, key: str, section: SegmentSection) -> SegmentConfig:
    force = None if section.force is None else _force_task(context, f"{key}.force", section.force)
    impedance = (
        None
        if section.impedance is None
        else _impedance(context, f"{key}.impedance", section.impedance)
    )
    with context.key(key):
        return SegmentConfig(
            joints=tuple(section.joints),
            position=PositionGains(_gain(section.kp), _gain(section.kd)),
            force=force,
            impedance=impedance,
            name=section.name,
            impedance_sensing="force_link"
            if section.impedance is None
            else section.impedance.sensing,
        )


def _transport(
    context: BuildContext, section: TransportSection, free_object: FreeObject | None
) -> ObjectTransportConfig:
    key = "controller.transport"
    if free_object is None:
        raise context.error(key, "needs an [object] to carry")
    first, second, third = section.axis_subspaces
    with context.key(key):
        return ObjectTransportConfig(
            target=free_object.cylinder,
            goal=vector3(section.goal),
            t0=section.t0,
            t1=section.t1,
            candidate_links=tuple(section.candidate_links),
            contact_gap=section.contact_gap,
            gains=ObjectStabilisationGains(
                vector3(section.kp1), vector3(section.kp2), vector3(section.ks), vector3(section.cd)
            ),
            mass_weighted=section.mass_weighted,
            axis_subspaces=(first, second, third),
        )


def _avoidance(context: BuildContext, section: AvoidanceSection) -> AvoidanceConfig:
    key = "controller.avoidance"
    avoided = tuple(
        context.target(f"{key}.obstacles[{i}]", name) for i, name in enumerate(section.obstacles)
    )
    with context.key(key):
        return AvoidanceConfig(
            avoided,
            AvoidanceGains(section.kp1, section.kp2, section.safety_distance, section.margin),
            section.mass_weighted,
        )


def _self_collision(context: BuildContext, section: SelfCollisionSection) -> SelfCollisionConfig:
    with context.key("controller.self_collision"):
        return SelfCollisionConfig(
            tuple(section.group_a),
            tuple(section.group_b),
            SelfCollisionGains(section.k1, section.k2, section.safety_distance, section.margin),
            section.null_space,
        )


def _attitude(context: BuildContext, section: AttitudeSection) -> AttitudeConfig:
    with context.key("controller.attitude"):
        return AttitudeConfig(
            AttitudeGains(vector3(section.kp), vector3(section.kd)), quaternion(section.target)
        )


def build_paper_controller(
    context: BuildContext,
    section: ControllerSection,
    robot: Robot,
    reference: JointVelocityProfile,
    free_object: FreeObject | None,
    impedance: bool,
) -> PaperController:
    """The paper's controller (eq. 64) of ``[controller]``.

    Args:
        context: The file's name and its named cylinders.
        section: The validated ``[controller]``.
        robot: The arm.
        reference: The file's planned joint motion (``[reference]``).
        free_object: The free object (``[object]``), or None.
        impedance: Whether the impedance is on (the file's, or ``--no-impedance``).

    Raises:
        ScenarioError: a value the model rejects, naming the key.
    """
    if not section.segments:
        raise context.error(
            "controller.segments", "the paper controller needs [[controller.segments]]"
        )
    segments = tuple(
        _segment(context, f"controller.segments[{i}]", segment)
        for i, segment in enumerate(section.segments)
    )
    transport = (
        None if section.transport is None else _transport(context, section.transport, free_object)
    )
    avoidance = None if section.avoidance is None else _avoidance(context, section.avoidance)
    self_collision = (
        None if section.self_collision is None else _self_collision(context, section.self_collision)
    )
    attitude = None if section.attitude is None else _attitude(context, section.attitude)
    with context.key("controller"):
        config = PaperControllerConfig(
            reference=reference,
            segments=segments,
            impedance=impedance,
            object_transport=transport,
            avoidance=avoidance,
            self_collision=self_collision,
            attitude=attitude,
            bias_compensation=section.bias_compensation,
            corrected_position=section.corrected_position,
            force_before_contact=section.force_before_contact,
            force_control=section.force_control,
        )
        return PaperController(robot, config)
