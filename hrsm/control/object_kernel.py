"""τ_Hybrid of eqs. (36)-(55) in one compiled call per tick.

:func:`object_transport_kernel` does what :class:`hrsm.control.terms.ObjectTransportTerm`
does once the contact point is latched: C_j's point Jacobian J_p = J_lin + J_ang × p (from the
joints' WORLD Jacobians ``data.J`` on the degrees of freedom that move the link), ṗ = J_p v,
the per-axis stabilising forces of :func:`~hrsm.control.object_control.stabilising_force`,
τ_a = M J_aᵀ f_a (or J_aᵀ f_a) and :meth:`~hrsm.control.object_control.ObjectPositionControl.
compute`'s sum of P_a τ_a or (I − P_a) τ_a (eqs. 52-55). The array forms stay the
reference (a test holds them equal to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.control.projection_kernel import axis_projection_kernel
from hrsm.jit import njit

__all__ = ["object_transport_kernel"]


@njit(cache=True)
def object_transport_kernel(
    point: np.ndarray,
    jacobian: np.ndarray,
    dof_support: np.ndarray,
    v: np.ndarray,
    joint_v: np.ndarray,
    M: np.ndarray,
    L_inv: np.ndarray,
    desired_position: np.ndarray,
    desired_rate: np.ndarray,
    gains: np.ndarray,
    mass_weighted: bool,
    motion: np.ndarray,
    damping_threshold: float,
    J_linear: np.ndarray,
    torque: np.ndarray,
) -> bool:
    """τ_Hybrid [N m] into ``torque`` and C_j's J_lin into ``J_linear``; False if not finite.

    Args:
        point: C_j's contact point p (world) [m], (3,).
        jacobian: The joints' WORLD Jacobians ``data.J``, (6, nv).
        dof_support: 1 where a degree of freedom moves C_j, else 0, (nv,).
        v: The velocity, (nv,).
        joint_v: Index in v of each arm joint, (n,) int.
        M: The joints' mass matrix [kg m²], (n, n).
        L_inv: L⁻¹ of M = L Lᵀ, (n, n).
        desired_position: p_d(t) of the line [m], (3,).
        desired_rate: ṗ_d(t) [m/s], (3,).
        gains: Rows k_p1a, k_p2a [1/m], k_s, c_d [s] per axis, (4, 3).
        mass_weighted: τ_a = M J_aᵀ f_a (else J_aᵀ f_a).
        motion: 1 where axis a applies P_a, 0 where I − P_a, (3,) int.
        damping_threshold: Of the damped 1×1 inverses.
        J_linear: Output, J_lin of p on the arm's joints, (3, n).
        torque: Output, τ_Hybrid [N m], (n,).
    """
    n = joint_v.shape[0]
    px, py, pz = point[0], point[1], point[2]
    rate = np.zeros(3)
    for column in range(jacobian.shape[1]):
        if dof_support[column] == 0.0:
            continue
        wx, wy, wz = jacobian[3, column], jacobian[4, column], jacobian[5, column]
        rate[0] += (jacobian[0, column] + (wy * pz - wz * py)) * v[column]
        rate[1] += (jacobian[1, column] + (wz * px - wx * pz)) * v[column]
        rate[2] += (jacobian[2, column] + (wx * py - wy * px)) * v[column]
    for joint in range(n):
        column = joint_v[joint]
        if dof_support[column] != 0.0:
            wx, wy, wz = jacobian[3, column], jacobian[4, column], jacobian[5, column]
            J_linear[0, joint] = jacobian[0, column] + (wy * pz - wz * py)
            J_linear[1, joint] = jacobian[1, column] + (wz * px - wx * pz)
            J_linear[2, joint] = jacobian[2, column] + (wx * py - wy * px)
        else:
            J_linear[0, joint] = J_linear[1, joint] = J_linear[2, joint] = 0.0
    forces = np.zeros(3)
    for a in range(3):  # eqs. (40)-(48)
        e = desired_position[a] - point[a]
        de = desired_rate[a] - rate[a]
        distance = abs(e)
        magnitude = gains[0, a] * math.expm1(gains[1, a] * distance) + gains[2, a] * distance
        sign = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        forces[a] = sign * magnitude + gains[3, a] * de
    axis_torques = np.zeros((n, 3))
    for a in range(3):  # τ_a = J_aᵀ f_a, then M τ_a
        for i in range(n):
            axis_torques[i, a] = J_linear[a, i] * forces[a]
    if mass_weighted:
        weighted = np.zeros((n, 3))
        for i in range(n):
            for a in range(3):
                total = 0.0
                for k in range(n):
                    total += M[i, k] * axis_torques[k, a]
                weighted[i, a] = total
        axis_torques = weighted
    projected = np.zeros((n, 3))
    if not axis_projection_kernel(L_inv, J_linear, axis_torques, damping_threshold, projected):
        return False
    for i in range(n):
        total = 0.0
        for a in range(3):
            if motion[a]:
                total += projected[i, a]
            else:
                total += axis_torques[i, a] - projected[i, a]
        torque[i] = total
    return True
