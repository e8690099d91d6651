"""Array forms of the QP tasks' compiled kinematics and their one-pass residuals.

Through the state's per-joint Jacobians and motions (``ControlState.point_jacobian``,
``joint_jacobian``, ``joint_motion``): the references of
:func:`~hrsm.control.qp.point_kernel.contact_kinematics_kernel`,
:func:`~hrsm.control.qp.point_kernel.projected_point_kinematics_kernel` and
:func:`~hrsm.control.qp.point_kernel.mean_point_kinematics_kernel` inside the tasks, and the
:class:`~hrsm.control.qp.tasks.Task` assembly of their residuals.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hrsm.control.qp import ContactForceTask, ControlState, ObjectTrajectoryTask
from hrsm.control.qp.tasks import Residual, Task
from hrsm.geometry import closest_points_of_segment_pair, cross_rows, skew


def force_contact_reference(
    task: ContactForceTask, state: ControlState
) -> tuple[int, np.ndarray, np.ndarray]:
    """``ContactForceTask.contact`` in array form (on the target's axis: the history)."""
    starts, ends = state.link_axes()
    k = task.sensor_link - 1
    axis_start, axis_end = state.target_axis(task.target, task.follow_object)
    p_link, p_axis = closest_points_of_segment_pair(starts[k], ends[k], axis_start, axis_end)
    offset = p_axis - p_link
    distance = float(np.sqrt(offset @ offset))
    if distance > 1e-9:
        direction = offset / distance
    elif task.normal @ task.normal > 0.25:
        direction = task.normal
    else:
        axis = axis_end - axis_start
        direction = np.cross(axis, [1.0, 0.0, 0.0])
        if np.linalg.norm(direction) < 1e-9 * np.linalg.norm(axis):
            direction = np.cross(axis, [0.0, 1.0, 0.0])
        direction = direction / np.linalg.norm(direction)
    return int(state.link_joints[k]), p_link + task._radius * direction, direction


def _relative_normal(
    task: ContactForceTask, state: ControlState, quantity: Callable[[int, np.ndarray], np.ndarray]
) -> np.ndarray:
    """n̂ᵀ (quantity at p_c − mean quantity at the reference points), e.g. a Jacobian."""
    joint, point, direction = task.contact(state)
    value = quantity(joint, point)
    reference = task._reference_points(state)
    if reference:
        value = value - sum(quantity(j, p) for j, p in reference) / len(reference)
    return direction @ value


def force_kinematics_reference(
    task: ContactForceTask, state: ControlState
) -> tuple[np.ndarray, float, float]:
    """``ContactForceTask._normal_kinematics`` through the per-joint Jacobians and motions."""
    return (
        _relative_normal(task, state, state.point_jacobian),
        float(_relative_normal(task, state, state.point_velocity)),
        float(_relative_normal(task, state, state.point_drift)),
    )


def force_residual_reference(task: ContactForceTask, state: ControlState) -> Residual:
    """``ContactForceTask.compute_residual`` as the Task assembly (fresh arrays)."""
    task._advance(state)
    if not task.active:
        return Residual(np.zeros((1, task._nx)), np.zeros(1))
    return Task.compute_residual(task, state)


def object_kinematics_reference(
    task: ObjectTrajectoryTask, state: ControlState
) -> tuple[np.ndarray, np.ndarray]:
    """(J_c (3, nv), J̇_c v (3,)) of the object task through the per-joint Jacobians."""
    joints, points = task._points(state)
    joint_list = [int(j) for j in joints]
    J = np.array([state.joint_jacobian(j) for j in joint_list])  # (k, 6, nv)
    moment = np.einsum("kij,kjn->in", np.array([skew(p) for p in points]), J[:, 3:])
    mean = (J[:, :3].sum(axis=0) - moment) / len(joint_list)
    motion = np.array([state.joint_motion(j) for j in joint_list])  # (k, 4, 3)
    v_o, omega, a_o, alpha = (motion[:, i] for i in range(4))
    velocity = v_o + cross_rows(omega, points)
    drift = a_o + cross_rows(alpha, points) + cross_rows(omega, velocity)
    return mean, drift.sum(axis=0) / len(joint_list)


def object_residual_reference(task: ObjectTrajectoryTask, state: ControlState) -> Residual:
    """``ObjectTrajectoryTask.compute_residual`` as the Task assembly (fresh arrays)."""
    if state.time < task.start_time:
        return Residual(np.zeros((task.n_rows, task._nx)), np.zeros(task.n_rows))
    task._start(state)
    return Task.compute_residual(task, state)
