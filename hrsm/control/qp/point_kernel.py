"""The mean point Jacobian and drift of many body-fixed points in one compiled call (numba).

For world points p_k fixed on the bodies of joints j_k (Pinocchio's WORLD convention, see
:mod:`hrsm.control.state`):

    J_p = J_j[:3] − [p]× J_j[3:],   ṗ = v_o + ω × p,   J̇_p v = a_o + α × p + ω × ṗ,

with [v_o; ω] = J_j v and, at v̇ = 0, [a_o; α] = J̇_j v. J_j and J̇_j are the columns of
Pinocchio's ``data.J`` and ``data.dJ`` (``computeJointJacobiansTimeVariation``, one pass for
every joint) on the joints that support j (:func:`~hrsm.control.qp.barrier_kernel
.joint_column_support`). :func:`mean_point_kinematics_kernel` averages J_p and J̇_p v over the
points (the object task's virtual end-effector). ``tests/test_qp_kernels.py`` holds it
equal to the array form through :meth:`~hrsm.control.state.ControlState.joint_jacobian` and
:meth:`~hrsm.control.state.ControlState.joint_motion` to 1e-12.
"""

from __future__ import annotations

import weakref

import numpy as np
import pinocchio as pin

from hrsm.control.qp.barrier_kernel import joint_column_support
from hrsm.control.state import ControlState
from hrsm.jit import njit

__all__ = [
    "contact_kinematics_kernel",
    "jacobian_rates",
    "joint_motions_kernel",
    "mean_point_kinematics_kernel",
    "projected_point_kinematics_kernel",
]


class _Rates:
    """One state's second ``pin.Data`` and the stamp its J, J̇ were computed at."""

    def __init__(self, model: pin.Model) -> None:
        self.data = model.createData()
        self.support = joint_column_support(model)
        self.stamp = -1


_RATES: weakref.WeakKeyDictionary[ControlState, _Rates] = weakref.WeakKeyDictionary()


def jacobian_rates(state: ControlState) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(J (6, nv), J̇ (6, nv), support (njoints, nv)) of every joint at the state, per update.

    One ``computeJointJacobiansTimeVariation`` pass per update of ``state``, on a
    ``pin.Data`` of its own (the state's data is never written), shared by every QP member
    that reads point kinematics (the force task, the object task, the barriers): it stands
    for ``ControlState.joint_motion``'s ``forwardKinematics`` pass and per-joint Python
    conversions. J equals the state's ``data.J``. The arrays are refilled at the next
    update (copy to keep them).
    """
    entry = _RATES.get(state)
    if entry is None:
        entry = _RATES[state] = _Rates(state.model)
    if entry.stamp != state.stamp:
        pin.computeJointJacobiansTimeVariation(state.model, entry.data, state.q, state.v)
        entry.stamp = state.stamp
    return entry.data.J, entry.data.dJ, entry.support


@njit(cache=True)
def joint_motions_kernel(
    jacobian: np.ndarray,
    jacobian_rate: np.ndarray,
    v: np.ndarray,
    support: np.ndarray,
    joints: np.ndarray,
    motions: np.ndarray,
) -> None:
    """[v_o, ω, a_o, α] = [J_j v; J̇_j v] of each joint's body (world, at the origin, v̇ = 0).

    What :meth:`~hrsm.control.state.ControlState.joint_motion` gives (zeros for joint 0).

    Args:
        jacobian: ``data.J``, (6, nv).
        jacobian_rate: ``data.dJ``, (6, nv).
        v: Generalised velocity, (nv,).
        support: :func:`~hrsm.control.qp.barrier_kernel.joint_column_support`, (njoints, nv).
        joints: Joint ids, (m,) int.
        motions: Output, (m, 4, 3).
    """
    for k in range(joints.shape[0]):
        joint = joints[k]
        motions[k, :, :] = 0.0
        for c in range(jacobian.shape[1]):
            if support[joint, c] != 0.0:
                for i in range(3):
                    motions[k, 0, i] += jacobian[i, c] * v[c]
                    motions[k, 1, i] += jacobian[3 + i, c] * v[c]
                    motions[k, 2, i] += jacobian_rate[i, c] * v[c]
                    motions[k, 3, i] += jacobian_rate[3 + i, c] * v[c]


@njit(cache=True)
def projected_point_kinematics_kernel(
    jacobian: np.ndarray,
    jacobian_rate: np.ndarray,
    v: np.ndarray,
    support: np.ndarray,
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
        jacobian: ``data.J``, (6, nv).
        jacobian_rate: ``data.dJ``, (6, nv).
        v: Generalised velocity, (nv,).
        support: :func:`~hrsm.control.qp.barrier_kernel.joint_column_support`, (njoints, nv).
        joints: Joint id carrying each point (0: the world), (K,) int.
        points: World points [m], (K, 3).
        weights: w_k, (K,).
        directions: The r directions D, one per row, (r, 3).
        rows: Output, (r, nv).
        rates: Output [m/s], (r,).
        drifts: Output [m/s²], (r,).
    """
    nv = jacobian.shape[1]
    r = directions.shape[0]
    rows[:, :] = 0.0
    rates[:] = 0.0
    drifts[:] = 0.0
    motion = np.zeros(12)
    point_jacobian = np.zeros(3)
    for k in range(joints.shape[0]):
        joint = joints[k]
        w = weights[k]
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        motion[:] = 0.0
        for c in range(nv):
            if support[joint, c] != 0.0:
                for i in range(6):
                    motion[i] += jacobian[i, c] * v[c]
                    motion[6 + i] += jacobian_rate[i, c] * v[c]
                jx, jy, jz = jacobian[3, c], jacobian[4, c], jacobian[5, c]
                point_jacobian[0] = jacobian[0, c] - (py * jz - pz * jy)
                point_jacobian[1] = jacobian[1, c] - (pz * jx - px * jz)
                point_jacobian[2] = jacobian[2, c] - (px * jy - py * jx)
                for d in range(r):
                    rows[d, c] += w * (
                        directions[d, 0] * point_jacobian[0]
                        + directions[d, 1] * point_jacobian[1]
                        + directions[d, 2] * point_jacobian[2]
                    )
        wx, wy, wz = motion[3], motion[4], motion[5]
        vx = motion[0] + (wy * pz - wz * py)
        vy = motion[1] + (wz * px - wx * pz)
        vz = motion[2] + (wx * py - wy * px)
        ex, ey, ez = motion[9], motion[10], motion[11]
        ax = motion[6] + (ey * pz - ez * py) + (wy * vz - wz * vy)
        ay = motion[7] + (ez * px - ex * pz) + (wz * vx - wx * vz)
        az = motion[8] + (ex * py - ey * px) + (wx * vy - wy * vx)
        for d in range(r):
            rates[d] += w * (directions[d, 0] * vx + directions[d, 1] * vy + directions[d, 2] * vz)
            drifts[d] += w * (directions[d, 0] * ax + directions[d, 1] * ay + directions[d, 2] * az)


@njit(cache=True)
def mean_point_kinematics_kernel(
    jacobian: np.ndarray,
    jacobian_rate: np.ndarray,
    v: np.ndarray,
    support: np.ndarray,
    joints: np.ndarray,
    points: np.ndarray,
    mean_jacobian: np.ndarray,
    mean_drift: np.ndarray,
) -> None:
    """(1/K) Σ_k J_p,k and (1/K) Σ_k J̇_p,k v of K body-fixed points.

    Args:
        jacobian: ``data.J``, (6, nv).
        jacobian_rate: ``data.dJ`` of the same state, (6, nv).
        v: Generalised velocity, (nv,).
        support: support[j, c] = 1 when column c moves joint j's body, (njoints, nv).
        joints: Joint id carrying each point (>= 1), (K,) int.
        points: World points [m], (K, 3).
        mean_jacobian: Output, (3, nv).
        mean_drift: Output [m/s²], (3,).
    """
    nv = jacobian.shape[1]
    count = joints.shape[0]
    mean_jacobian[:, :] = 0.0
    mean_drift[:] = 0.0
    motion = np.zeros(12)  # v_o, ω, a_o, α of the current joint
    for k in range(count):
        joint = joints[k]
        px, py, pz = points[k, 0], points[k, 1], points[k, 2]
        motion[:] = 0.0
        for c in range(nv):
            if support[joint, c] != 0.0:
                for i in range(6):
                    motion[i] += jacobian[i, c] * v[c]
                    motion[6 + i] += jacobian_rate[i, c] * v[c]
                # J_lin − p × J_ang
                jx, jy, jz = jacobian[3, c], jacobian[4, c], jacobian[5, c]
                mean_jacobian[0, c] += jacobian[0, c] - (py * jz - pz * jy)
                mean_jacobian[1, c] += jacobian[1, c] - (pz * jx - px * jz)
                mean_jacobian[2, c] += jacobian[2, c] - (px * jy - py * jx)
        wx, wy, wz = motion[3], motion[4], motion[5]
        vx = motion[0] + (wy * pz - wz * py)
        vy = motion[1] + (wz * px - wx * pz)
        vz = motion[2] + (wx * py - wy * px)
        ex, ey, ez = motion[9], motion[10], motion[11]
        mean_drift[0] += motion[6] + (ey * pz - ez * py) + (wy * vz - wz * vy)
        mean_drift[1] += motion[7] + (ez * px - ex * pz) + (wz * vx - wx * vz)
        mean_drift[2] += motion[8] + (ex * py - ey * px) + (wx * vy - wy * vx)
    for c in range(nv):
        for i in range(3):
            mean_jacobian[i, c] /= count
    for i in range(3):
        mean_drift[i] /= count


@njit(cache=True)
def contact_kinematics_kernel(
    starts: np.ndarray,
    ends: np.ndarray,
    link: int,
    axis_start: np.ndarray,
    axis_end: np.ndarray,
    radius: float,
    link_joints: np.ndarray,
    relative: np.ndarray,
    jacobian: np.ndarray,
    jacobian_rate: np.ndarray,
    v: np.ndarray,
    support: np.ndarray,
    parallel_tolerance: float,
    tiny: float,
    point: np.ndarray,
    direction: np.ndarray,
    rows: np.ndarray,
    rates: np.ndarray,
    drifts: np.ndarray,
) -> float:
    """The force task's contact geometry and its normal kinematics in one call.

    The closest points of the sensor link's axis and the target's axis (the steps of
    :func:`hrsm.geometry.closest_points_of_segment_pair`), n̂ = their offset over its length,
    p_c = p_link + r n̂, then :func:`projected_point_kinematics_kernel` of p_c (weight 1) and
    the midpoints of the ``relative`` links (−1/K each) along n̂: what
    :meth:`~hrsm.control.qp.ContactForceTask.contact` and its array kinematics compute.
    When the returned distance is at most 1e-9 (on the target's axis) n̂ is not defined
    here and the outputs are not written: the caller takes its history or fallback.

    Args:
        starts: World start of every link's axis [m], (N, 3).
        ends: World end of every link's axis [m], (N, 3).
        link: The sensor link's index (0-based).
        axis_start: The target's axis start [m], (3,).
        axis_end: The target's axis end [m], (3,).
        radius: The link's capsule radius [m].
        link_joints: Pinocchio joint id of every link, (N,) int.
        relative: Indices of the reference links (0-based), (K,) int (K = 0: none).
        jacobian: ``data.J``, (6, nv).
        jacobian_rate: ``data.dJ``, (6, nv).
        v: Generalised velocity, (nv,).
        support: :func:`~hrsm.control.qp.barrier_kernel.joint_column_support`, (njoints, nv).
        parallel_tolerance: :data:`hrsm.geometry.PARALLEL_TOLERANCE`.
        tiny: The smallest normal float (the geometry's guard of a zero-length segment).
        point: Output, p_c [m], (3,).
        direction: Output, n̂, (3,).
        rows: Output, n̂ᵀ (J_p − J_c), (1, nv).
        rates: Output, ẋ_n [m/s], (1,).
        drifts: Output, n̂ᵀ (J̇_p v − J̇_c v) [m/s²], (1,).

    Returns:
        The distance between the two axes [m].
    """
    a0x, a0y, a0z = starts[link, 0], starts[link, 1], starts[link, 2]
    a1x, a1y, a1z = ends[link, 0], ends[link, 1], ends[link, 2]
    b0x, b0y, b0z = axis_start[0], axis_start[1], axis_start[2]
    b1x, b1y, b1z = axis_end[0], axis_end[1], axis_end[2]
    d1x, d1y, d1z = a1x - a0x, a1y - a0y, a1z - a0z
    d2x, d2y, d2z = b1x - b0x, b1y - b0y, b1z - b0z
    rx, ry, rz = a0x - b0x, a0y - b0y, a0z - b0z
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denominator = a * e - b * b
    s = (
        min(max((b * f - c * e) / denominator, 0.0), 1.0)
        if denominator > parallel_tolerance * a * e
        else 0.0
    )
    t = (b * s + f) / max(e, tiny)
    if t < 0.0:
        s = min(max(-c / max(a, tiny), 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / max(a, tiny), 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    plx, ply, plz = a0x + s * d1x, a0y + s * d1y, a0z + s * d1z
    ox = (b0x + t * d2x) - plx
    oy = (b0y + t * d2y) - ply
    oz = (b0z + t * d2z) - plz
    distance = np.sqrt(ox * ox + oy * oy + oz * oz)
    if not distance > 1e-9:
        return distance
    direction[0], direction[1], direction[2] = ox / distance, oy / distance, oz / distance
    point[0] = plx + radius * direction[0]
    point[1] = ply + radius * direction[1]
    point[2] = plz + radius * direction[2]
    K = relative.shape[0]
    joints = np.empty(K + 1, dtype=np.int64)
    points = np.empty((K + 1, 3))
    weights = np.empty(K + 1)
    joints[0] = link_joints[link]
    points[0, :] = point
    weights[0] = 1.0
    for i in range(K):
        r = relative[i]
        joints[1 + i] = link_joints[r]
        for d in range(3):
            points[1 + i, d] = 0.5 * (starts[r, d] + ends[r, d])
        weights[1 + i] = -1.0 / K
    projected_point_kinematics_kernel(
        jacobian,
        jacobian_rate,
        v,
        support,
        joints,
        points,
        weights,
        direction.reshape(1, 3),
        rows,
        rates,
        drifts,
    )
    return distance
