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

import numpy as np

from hrsm.jit import njit

__all__ = ["mean_point_kinematics_kernel"]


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
