"""Build the task-priority QP controller of a scenario from its ``[controller.qp]`` section.

The tasks and their priorities are data (see ``hrsm/scenarios/scenario2.toml``); this module
only maps each ``[[controller.qp.tasks]]`` entry to its :mod:`hrsm.control.qp` task and each
``[[controller.qp.barriers]]`` entry to a :class:`~hrsm.control.qp.DistanceBarrier` fed by
:class:`~hrsm.control.qp.CapsulePairs` (hard, or soft in a level with ``soft_level``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import assert_never

import numpy as np

from hrsm.control import ForceGains, ForceSchedule, JointVelocityProfile
from hrsm.control.qp import (
    AccelerationLimit,
    BaseAttitudeTask,
    CapsulePairs,
    ContactForceTask,
    DistanceBarrier,
    JointTrajectoryTask,
    Limit,
    ObjectTrajectoryTask,
    PostureTask,
    QPController,
    SoftConstraint,
    SolverSettings,
    Task,
)
from hrsm.model.robot import Robot
from hrsm.scenarios.context import BuildContext
from hrsm.scenarios.schema import (
    BaseAttitudeTaskSection,
    ContactForceTaskSection,
    JointTrajectoryTaskSection,
    ObjectTrajectoryTaskSection,
    PostureTaskSection,
    QPBarrierSection,
    QPSection,
    QPTaskSection,
)

__all__ = ["build_qp_controller"]

PREFIX = "controller.qp"


@dataclass(frozen=True)
class _Arm:
    """What the tasks are built on: the arm, its planned motion and initial angles [rad]."""

    robot: Robot
    reference: JointVelocityProfile
    initial_angles: np.ndarray


def _gain(value: float | list[float]) -> float | tuple[float, ...]:
    return tuple(value) if isinstance(value, list) else value


def _joint_trajectory(
    context: BuildContext, key: str, task: JointTrajectoryTaskSection, arm: _Arm
) -> Task:
    with context.key(key):
        return JointTrajectoryTask(
            arm.robot, arm.reference, task.joints, _gain(task.kp), _gain(task.kd), task.weight
        )


def _contact_force(
    context: BuildContext, key: str, task: ContactForceTaskSection, arm: _Arm
) -> Task:
    cylinder = context.target(f"{key}.target", task.target)
    force_gains = None
    if task.force_kp is not None and task.force_ki is not None and task.force_damping is not None:
        force_gains = ForceGains(
            task.force_kp, task.force_ki, (task.force_damping,) * 6, task.integral_limit
        )
    with context.key(key):
        return ContactForceTask(
            arm.robot,
            task.link,
            cylinder,
            ForceSchedule.from_pairs(task.schedule),
            None if isinstance(task.inertia, str) else task.inertia,  # "natural"
            task.damping,
            follow_object=task.target == context.object_name,
            contact_threshold=task.contact_threshold,
            force_gains=force_gains,
            joints=task.joints,
            relative_links=task.relative_links,
            filter_time_constant=task.filter_time_constant,
            weight=task.weight,
        )


def _object_trajectory(
    context: BuildContext, key: str, task: ObjectTrajectoryTaskSection, arm: _Arm
) -> Task:
    if context.object_name is None:
        raise context.error(key, "an object_trajectory task needs an [object]")
    with context.key(key):
        return ObjectTrajectoryTask(
            arm.robot,
            task.links,
            task.goal,
            task.t0,
            task.t1,
            start_time=task.start_time,
            kp=_gain(task.kp),
            kd=_gain(task.kd),
            weight=task.weight,
            axes=task.axes,
        )


def _base_attitude(
    context: BuildContext, key: str, task: BaseAttitudeTaskSection, arm: _Arm
) -> Task:
    if arm.robot.base_v_slice.stop == 0:
        raise context.error(key, "a base_attitude task needs model.base = 'attitude'")
    with context.key(key):
        return BaseAttitudeTask(
            arm.robot, task.quaternion, _gain(task.kp), _gain(task.kd), task.weight
        )


def _posture(context: BuildContext, key: str, task: PostureTaskSection, arm: _Arm) -> Task:
    with context.key(key):
        return PostureTask(
            arm.robot, arm.initial_angles, _gain(task.kp), _gain(task.kd), task.weight, task.joints
        )


def _task(context: BuildContext, key: str, section: QPTaskSection, arm: _Arm) -> Task:
    """The task of one ``[[controller.qp.tasks]]`` entry, named as in the file."""
    task: Task
    match section:
        case JointTrajectoryTaskSection():
            task = _joint_trajectory(context, key, section, arm)
        case ContactForceTaskSection():
            task = _contact_force(context, key, section, arm)
        case ObjectTrajectoryTaskSection():
            task = _object_trajectory(context, key, section, arm)
        case BaseAttitudeTaskSection():
            task = _base_attitude(context, key, section, arm)
        case PostureTaskSection():
            task = _posture(context, key, section, arm)
        case _:
            assert_never(section)
    task.name = section.name
    return task


def _barrier(
    context: BuildContext, key: str, barrier: QPBarrierSection, robot: Robot
) -> DistanceBarrier:
    """The barrier of one ``[[controller.qp.barriers]]`` entry (its name is for ``key`` only)."""
    obstacles = [
        context.target(f"{key}.obstacles[{i}]", name) for i, name in enumerate(barrier.obstacles)
    ]
    if context.object_name is not None and context.object_name in barrier.obstacles:
        raise context.error(
            f"{key}.obstacles", f"{context.object_name!r} is the free object, not a fixed obstacle"
        )
    with context.key(key):
        pairs = CapsulePairs(
            robot,
            barrier.influence,
            obstacle_links=barrier.links or (),
            obstacles=obstacles,
            group_a=barrier.group_a or (),
            group_b=barrier.group_b or (),
        )
        return DistanceBarrier(
            barrier.max_pairs, barrier.k1, barrier.k2, barrier.safety_distance, pairs=pairs
        )


def _settings(context: BuildContext, section: QPSection) -> SolverSettings:
    """The solver and its settings: those the section gives, the defaults otherwise."""
    given = {
        key: getattr(section, key)
        for key in ("eps_abs", "eps_rel", "max_iter", "reset_penalties")
        if getattr(section, key) is not None
    }
    with context.key(PREFIX):
        return SolverSettings(solver=section.solver, **given)


def build_qp_controller(
    context: BuildContext,
    section: QPSection,
    robot: Robot,
    reference: JointVelocityProfile,
    initial_angles: np.ndarray,
    *,
    torque_limit: float,
    base_torque_limit: float,
) -> QPController:
    """The :class:`~hrsm.control.qp.QPController` the section describes.

    Args:
        context: The file's name, its named cylinders and the free object's name.
        section: The validated ``[controller.qp]``.
        robot: The arm.
        reference: The file's planned joint motion (``[reference]``).
        initial_angles: θ(0) [rad], the posture task's target.
        torque_limit: |τ| bound [N m] (the simulator's saturation).
        base_torque_limit: |U_b| bound [N m].

    Raises:
        ScenarioError: a value the model rejects, naming the key.
    """
    arm = _Arm(robot, reference, initial_angles)
    tasks = {
        task.name: _task(context, f"{PREFIX}.tasks[{index}]", task, arm)
        for index, task in enumerate(section.tasks)
    }
    levels: list[list[Task | SoftConstraint]] = [
        [tasks[name] for name in level] for level in section.levels
    ]
    constraints: list[Limit] = []
    if section.acceleration_limit is not None:
        with context.key(f"{PREFIX}.acceleration_limit"):
            constraints.append(
                AccelerationLimit(
                    robot, section.acceleration_limit, section.base_acceleration_limit
                )
            )
    for index, barrier in enumerate(section.barriers):
        limit = _barrier(context, f"{PREFIX}.barriers[{index}]", barrier, robot)
        if barrier.soft_level is None:
            constraints.append(limit)
        else:
            levels[barrier.soft_level].append(SoftConstraint(limit))
    settings = _settings(context, section)
    with context.key(PREFIX):
        return QPController(
            robot,
            levels,
            constraints,
            torque_limit,
            base_torque_limit,
            mode=section.mode,
            epsilon=section.epsilon,
            settings=settings,
        )
