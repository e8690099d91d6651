"""Build the task-priority QP controller of a scenario from its ``[controller.qp]`` section.

The tasks and their priorities are data (see ``hrsm/scenarios/scenario2.toml``); this module
only maps each ``[[controller.qp.tasks]]`` entry to its :mod:`hrsm.control.qp` task and each
``[[controller.qp.barriers]]`` entry to a :class:`~hrsm.control.qp.DistanceBarrier` fed by
:class:`~hrsm.control.qp.CapsulePairs` (hard, or soft in a level with ``soft_level``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from hrsm.control import ForceGains, JointVelocityProfile
from hrsm.control.qp import (
    AccelerationLimit,
    BaseAttitudeTask,
    CapsulePairs,
    ContactForceTask,
    DistanceBarrier,
    JointTrajectoryTask,
    ObjectTrajectoryTask,
    PostureTask,
    QPController,
    SoftConstraint,
    SolverSettings,
    Task,
)
from hrsm.errors import ScenarioError
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder
from hrsm.scenarios.schema import QPSection, QPTaskSection

__all__ = ["build_qp_controller"]


def _gain(value: float | list[float] | None) -> float | tuple[float, ...]:
    return value if not isinstance(value, list) else tuple(value)  # type: ignore[return-value]


def build_qp_controller(
    section: QPSection,
    robot: Robot,
    reference: JointVelocityProfile,
    cylinders: Mapping[str, Cylinder],
    object_name: str | None,
    initial_angles: np.ndarray,
    *,
    torque_limit: float,
    base_torque_limit: float,
    schedule_of: Callable[[list[list[float]]], Any],
    build: Callable[[str, Callable[[], Any]], Any],
    source: str,
) -> QPController:
    """The :class:`~hrsm.control.qp.QPController` the section describes.

    Args:
        section: The validated ``[controller.qp]``.
        robot: The arm.
        reference: The file's planned joint motion (``[reference]``).
        cylinders: Obstacles and the object by name.
        object_name: The free object's name, or None.
        initial_angles: θ(0) [rad], the posture task's target.
        torque_limit: |τ| bound [N m] (the simulator's saturation).
        base_torque_limit: |U_b| bound [N m].
        schedule_of: Turns a ``[[t, F_d], ...]`` list into a ForceSchedule.
        build: ``build(key, factory)`` runs a factory, naming ``key`` in a ScenarioError.
        source: The file, for messages.
    """
    prefix = "controller.qp"

    def target(key: str, name: str | None) -> Cylinder:
        if name not in cylinders:
            raise ScenarioError(source, key, f"no obstacle or object named {name!r}")
        return cylinders[name]

    def make_task(index: int, task: QPTaskSection) -> Task:
        key = f"{prefix}.tasks[{index}]"
        kind = task.kind
        if kind == "joint_trajectory":
            return build(
                key,
                lambda: JointTrajectoryTask(
                    robot, reference, task.joints, _gain(task.kp), _gain(task.kd), task.weight
                ),
            )
        if kind == "contact_force":
            cylinder = target(f"{key}.target", task.target)
            return build(
                key,
                lambda: ContactForceTask(
                    robot,
                    task.link,  # type: ignore[arg-type]
                    cylinder,
                    schedule_of(task.schedule),  # type: ignore[arg-type]
                    None if task.inertia == "natural" else task.inertia,  # type: ignore[arg-type]
                    task.damping,  # type: ignore[arg-type]
                    follow_object=task.target == object_name,
                    contact_threshold=task.contact_threshold,
                    force_gains=None
                    if task.force_kp is None
                    else ForceGains(
                        task.force_kp,
                        task.force_ki,  # type: ignore[arg-type]
                        (task.force_damping,) * 6,  # type: ignore[arg-type]
                        task.integral_limit,
                    ),
                    joints=task.joints,
                    relative_links=task.relative_links,
                    filter_time_constant=task.filter_time_constant,
                    weight=task.weight,
                ),
            )
        if kind == "object_trajectory":
            if object_name is None:
                raise ScenarioError(source, key, "an object_trajectory task needs an [object]")
            return build(
                key,
                lambda: ObjectTrajectoryTask(
                    robot,
                    task.links,  # type: ignore[arg-type]
                    task.goal,  # type: ignore[arg-type]
                    task.t0,  # type: ignore[arg-type]
                    task.t1,  # type: ignore[arg-type]
                    start_time=task.start_time,
                    kp=_gain(task.kp),
                    kd=_gain(task.kd),
                    weight=task.weight,
                    axes=task.axes,
                ),
            )
        if kind == "base_attitude":
            if robot.base_v_slice.stop == 0:
                raise ScenarioError(
                    source, key, "a base_attitude task needs model.base = 'attitude'"
                )
            return build(
                key,
                lambda: BaseAttitudeTask(
                    robot, task.quaternion, _gain(task.kp), _gain(task.kd), task.weight
                ),
            )
        return build(
            key,
            lambda: PostureTask(
                robot, initial_angles, _gain(task.kp), _gain(task.kd), task.weight, task.joints
            ),
        )

    tasks: dict[str, Task] = {}
    for index, task_section in enumerate(section.tasks):
        task = make_task(index, task_section)
        task.name = task_section.name
        tasks[task_section.name] = task
    levels: list[list[Any]] = [[tasks[name] for name in level] for level in section.levels]

    constraints: list[Any] = []
    if section.acceleration_limit is not None:
        constraints.append(
            build(
                f"{prefix}.acceleration_limit",
                lambda: AccelerationLimit(
                    robot, section.acceleration_limit, section.base_acceleration_limit
                ),
            )
        )
    for index, barrier in enumerate(section.barriers):
        key = f"{prefix}.barriers[{index}]"
        obstacles = [
            target(f"{key}.obstacles[{i}]", name) for i, name in enumerate(barrier.obstacles)
        ]
        if object_name is not None and object_name in barrier.obstacles:
            raise ScenarioError(
                source,
                f"{key}.obstacles",
                f"{object_name!r} is the free object, not a fixed obstacle",
            )
        pairs = build(
            key,
            lambda b=barrier, o=obstacles: CapsulePairs(
                robot,
                b.influence,
                obstacle_links=b.links or (),
                obstacles=o,
                group_a=b.group_a or (),
                group_b=b.group_b or (),
            ),
        )
        limit = build(
            key,
            lambda b=barrier, p=pairs: DistanceBarrier(
                b.max_pairs, b.k1, b.k2, b.safety_distance, pairs=p
            ),
        )
        limit.name = barrier.name
        if barrier.soft_level is None:
            constraints.append(limit)
        else:
            levels[barrier.soft_level].append(SoftConstraint(limit))
    given = {
        key: getattr(section, key)
        for key in ("eps_abs", "eps_rel", "max_iter", "reset_penalties")
        if getattr(section, key) is not None
    }
    settings = build(prefix, lambda: SolverSettings(**given))
    return build(
        prefix,
        lambda: QPController(
            robot,
            levels,
            constraints,
            torque_limit,
            base_torque_limit,
            mode=section.mode,
            epsilon=section.epsilon,
            settings=settings,
        ),
    )
