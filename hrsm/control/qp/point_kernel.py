"""Point kinematics of body-fixed points from Pinocchio's joint Jacobians (numba).

For world points p_k fixed on the bodies of joints j_k (Pinocchio's WORLD convention, see
:mod:`hrsm.control.state`):

    J_p = J_j[:3] − [p]× J_j[3:],   ṗ = v_o + ω × p,   J̇_p v = a_o + α × p + ω × ṗ,

with [v_o; ω] = J_j v and, at v̇ = 0, [a_o; α] = J̇_j v. J_j and J̇_j are the columns of
Pinocchio's ``data.J`` and ``data.dJ`` (read, not re-derived:
``computeJointJacobiansTimeVariation``, one pass for every joint, :func:`jacobian_rates`) on
the joints that support j (:func:`~hrsm.control.state.joint_column_support`). Every kernel
takes that pass as one :class:`JointKinematics`; the column shift is
:func:`hrsm.primitives.shifted_point_column` and the closest points
:func:`hrsm.primitives.segment_closest_parameters`.

* :func:`body_motion`: [J_j v, J̇_j v] of a joint's body; :func:`point_motion`: ṗ, J̇_p v.
* :func:`projected_point_kinematics_kernel`: Σ_k w_k Dᵀ J_p, Dᵀ ṗ, Dᵀ J̇_p v (the force task).
* :func:`mean_point_kinematics_kernel`: the mean J_p and J̇_p v (the object task).
* :func:`contact_kinematics_kernel`: the force task's contact point and normal, then its
  projected kinematics (:class:`ContactParams`, :class:`ContactWork`).

The array forms are ``tests/reference/qp_tasks.py`` (through ``ControlState.joint_jacobian``
and ``joint_motion``), held equal at 1e-12 by ``tests/test_qp_kernels.py``.
"""

from __future__ import annotations

import math
import weakref
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from hrsm.control.state import ControlState, joint_column_support
from hrsm.jit import njit
from hrsm.primitives import segment_closest_parameters, shifted_point_column

__all__ = [
    "ContactParams",
    "ContactWork",
    "JointKinematics",
    "body_motion",
    "contact_kinematics_kernel",
    "jacobian_rates",
    "mean_point_kinematics_kernel",
    "point_motion",
    "projected_point_kinematics_kernel",
]


class JointKinematics(NamedTuple):
    """One state's joint Jacobians and their rates (read by every point kernel).

    Attributes:
        J: ``data.J``, every joint's column of the WORLD Jacobians, (6, nv).
        dJ: ``data.dJ`` of the same state, (6, nv).
        v: Generalised velocity [rad/s], (nv,).
        support: :func:`~hrsm.control.state.joint_column_support`, (njoints, nv).
    """

    J: np.ndarray
    dJ: np.ndarray
    v: np.ndarray
    support: np.ndarray


class _Rates:
    """One state's second ``pin.Data``, its kinematics and the stamp they were computed at."""

    def __init__(self, model: pin.Model) -> None:
        self.data = model.createData()
        self.support = joint_column_support(model)
        self.stamp = -1
        self.kinematics: JointKinematics | None = None


_RATES: weakref.WeakKeyDictionary[ControlState, _Rates] = weakref.WeakKeyDictionary()


def jacobian_rates(state: ControlState) -> JointKinematics:
    """The :class:`JointKinematics` of the state, one Pinocchio pass per update.

    One ``computeJointJacobiansTimeVariation`` pass per update of ``state``, on a
    ``pin.Data`` of its own (the state's data is never written), shared by every QP member
    that reads point kinematics (the force task, the object task, the barriers). J equals the
    state's ``data.J``. The arrays are refilled at the next update (copy to keep them).
    """
    entry = _RATES.get(state)
    if entry is None:
        entry = _RATES[state] = _Rates(state.model)
    if entry.stamp != state.stamp or entry.kinematics is None:
        pin.computeJointJacobiansTimeVariation(state.model, entry.data, state.q, state.v)
        entry.stamp = state.stamp
        entry.kinematics = JointKinematics(entry.data.J, entry.data.dJ, state.v, entry.support)
    return entry.kinematics


@njit(cache=True)
def body_motion(kinematics: JointKinematics, joint: int, motion: np.ndarray) -> None:
    """[J_j v, J̇_j v] = [[v_o; ω], [a_o; α]] of joint j's body into ``motion`` (6, 2).

    Zero for the world (joint 0): no column supports it.
    """
    J, dJ, v, support = kinematics.J, kinematics.dJ, kinematics.v, kinematics.support
    motion[:, :] = 0.0
    for c in range(J.shape[1]):
        if support[joint, c] != 0.0:
            for i in range(6):
                motion[i, 0] += J[i, c] * v[c]
                motion[i, 1] += dJ[i, c] * v[c]


@njit(cache=True)
def point_motion(
    motion: np.ndarray, point: tuple[float, float, float]
) -> tuple[float, float, float, float, float, float]:
    """(ṗ, J̇_p v) of a body point p from its body's motion [J_j v, J̇_j v] (6, 2).

    ṗ = v_o + ω × p and J̇_p v = a_o + α × p + ω × ṗ (module docstring).
    """
    vx, vy, vz, wx, wy, wz = shifted_point_column(motion, 0, point)
    ax, ay, az, _, _, _ = shifted_point_column(motion, 1, point)
    return (
        vx,
        vy,
        vz,
        ax + (wy * vz - wz * vy),
        ay + (wz * vx - wx * vz),
        az + (wx * vy - wy * vx),
    )


@njit(cache=True)
def projected_point_kinematics_kernel(
    kinematics: JointKinematics,
    joints: np.ndarray,
    points: np.ndarray,
    weights: np.ndarray,
    directions: np.ndarray,
    rows: np.ndarray,
    rates: np.ndarray,
    drifts: np.ndarray,
) -> None:
    """Σ_k w_k Dᵀ J_p,k, Σ_k w_k Dᵀ ṗ_k and Σ_k w_k Dᵀ J̇_p,k v of K body-fixed points.

    E.g. the force task's n̂ᵀ (J_p − J_c): the contact point with weight 1 and the wrap's
    midpoints with −1/K each (module docstring for J_p, ṗ, J̇_p v).

    Args:
        kinematics: The state's :class:`JointKinematics`.
        joints: Joint id carrying each point (0: the world), (K,) int.
        points: World points [m], (K, 3).
        weights: w_k, (K,).
        directions: The r directions D, one per row, (r, 3).
        rows: Output, (r, nv).
        rates: Output [m/s], (r,).
        drifts: Output [m/s²], (r,).
    """
    J, support = kinematics.J, kinematics.support
    rows[:, :] = 0.0
    rates[:] = 0.0
    drifts[:] = 0.0
    motion = np.zeros((6, 2))
    for k in range(joints.shape[0]):
        joint, w = joints[k], weights[k]
        p = (points[k, 0], points[k, 1], points[k, 2])
        body_motion(kinematics, joint, motion)
        for c in range(J.shape[1]):
            if support[joint, c] != 0.0:
                jx, jy, jz, _, _, _ = shifted_point_column(J, c, p)
                for d in range(directions.shape[0]):
                    rows[d, c] += w * (
                        directions[d, 0] * jx + directions[d, 1] * jy + directions[d, 2] * jz
                    )
        vx, vy, vz, ax, ay, az = point_motion(motion, p)
        for d in range(directions.shape[0]):
            rates[d] += w * (directions[d, 0] * vx + directions[d, 1] * vy + directions[d, 2] * vz)
            drifts[d] += w * (directions[d, 0] * ax + directions[d, 1] * ay + directions[d, 2] * az)


@njit(cache=True)
def mean_point_kinematics_kernel(
    kinematics: JointKinematics,
    joints: np.ndarray,
    points: np.ndarray,
    mean_jacobian: np.ndarray,
    mean_drift: np.ndarray,
) -> None:
    """(1/K) Σ_k J_p,k and (1/K) Σ_k J̇_p,k v of K body-fixed points.

    Args:
        kinematics: The state's :class:`JointKinematics`.
        joints: Joint id carrying each point (>= 1), (K,) int.
        points: World points [m], (K, 3).
        mean_jacobian: Output, (3, nv).
        mean_drift: Output [m/s²], (3,).
    """
    J, support = kinematics.J, kinematics.support
    count = joints.shape[0]
    mean_jacobian[:, :] = 0.0
    mean_drift[:] = 0.0
    motion = np.zeros((6, 2))
    for k in range(count):
        joint = joints[k]
        p = (points[k, 0], points[k, 1], points[k, 2])
        body_motion(kinematics, joint, motion)
        for c in range(J.shape[1]):
            if support[joint, c] != 0.0:
                jx, jy, jz, _, _, _ = shifted_point_column(J, c, p)
                mean_jacobian[0, c] += jx
                mean_jacobian[1, c] += jy
                mean_jacobian[2, c] += jz
        _, _, _, ax, ay, az = point_motion(motion, p)
        mean_drift[0] += ax
        mean_drift[1] += ay
        mean_drift[2] += az
    mean_jacobian /= count
    mean_drift /= count


class ContactParams(NamedTuple):
    """The force task's contact geometry, fixed when the task is built.

    Attributes:
        link: The sensor link's index (0-based).
        radius: The link's capsule radius [m].
        relative: Indices of the reference links (0-based), (K,) int (K = 0: none).
    """

    link: int
    radius: float
    relative: np.ndarray


class ContactWork(NamedTuple):
    """The contact kernel's outputs (one tick's).

    Attributes:
        point: p_c [m], (3,).
        direction: n̂, (3,).
        rows: n̂ᵀ (J_p − J_c), (1, nv).
        rates: ẋ_n [m/s], (1,).
        drifts: n̂ᵀ (J̇_p v − J̇_c v) [m/s²], (1,).
    """

    point: np.ndarray
    direction: np.ndarray
    rows: np.ndarray
    rates: np.ndarray
    drifts: np.ndarray


@njit(cache=True)
def contact_kinematics_kernel(
    params: ContactParams,
    work: ContactWork,
    kinematics: JointKinematics,
    starts: np.ndarray,
    ends: np.ndarray,
    link_joints: np.ndarray,
    axis_start: np.ndarray,
    axis_end: np.ndarray,
) -> float:
    """The force task's contact geometry and its normal kinematics in one call.

    The closest points of the sensor link's axis and the target's axis (eq. (8)), n̂ = their
    offset over its length, p_c = p_link + r n̂, then :func:`projected_point_kinematics_kernel`
    of p_c (weight 1) and the midpoints of the ``relative`` links (−1/K each) along n̂. When
    the returned distance is at most 1e-9 (on the target's axis) n̂ is not defined here and
    ``work`` is not written: the caller takes its history or another normal.

    Args:
        params: The :class:`ContactParams` (or their struct).
        work: The :class:`ContactWork` (the outputs).
        kinematics: The state's :class:`JointKinematics`.
        starts: World start of every link's axis [m], (N, 3).
        ends: World end of every link's axis [m], (N, 3).
        link_joints: Pinocchio joint id of every link, (N,) int.
        axis_start: The target's axis start [m], (3,).
        axis_end: The target's axis end [m], (3,).

    Returns:
        The distance between the two axes [m].
    """
    link = params.link
    a0, a1 = starts[link], ends[link]
    d1 = (a1[0] - a0[0], a1[1] - a0[1], a1[2] - a0[2])
    d2 = (axis_end[0] - axis_start[0], axis_end[1] - axis_start[1], axis_end[2] - axis_start[2])
    r = (a0[0] - axis_start[0], a0[1] - axis_start[1], a0[2] - axis_start[2])
    s, t = segment_closest_parameters(d1, d2, r)
    plx, ply, plz = a0[0] + s * d1[0], a0[1] + s * d1[1], a0[2] + s * d1[2]
    ox = (axis_start[0] + t * d2[0]) - plx
    oy = (axis_start[1] + t * d2[1]) - ply
    oz = (axis_start[2] + t * d2[2]) - plz
    distance = math.sqrt(ox * ox + oy * oy + oz * oz)
    if not distance > 1e-9:
        return distance
    direction, point = work.direction, work.point
    direction[0], direction[1], direction[2] = ox / distance, oy / distance, oz / distance
    point[0] = plx + params.radius * direction[0]
    point[1] = ply + params.radius * direction[1]
    point[2] = plz + params.radius * direction[2]
    relative = params.relative
    K = relative.shape[0]
    joints = np.empty(K + 1, dtype=np.int64)
    points = np.empty((K + 1, 3))
    weights = np.empty(K + 1)
    joints[0] = link_joints[link]
    points[0, :] = point
    weights[0] = 1.0
    for i in range(K):
        joints[1 + i] = link_joints[relative[i]]
        for d in range(3):
            points[1 + i, d] = 0.5 * (starts[relative[i], d] + ends[relative[i], d])
        weights[1 + i] = -1.0 / K
    projected_point_kinematics_kernel(
        kinematics,
        joints,
        points,
        weights,
        direction.reshape(1, 3),
        work.rows,
        work.rates,
        work.drifts,
    )
    return distance
