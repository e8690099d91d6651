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

__all__ = ["contact_gap_kernel", "object_tick_kernel", "object_transport_kernel"]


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


@njit(cache=True)
def contact_gap_kernel(
    p_link: np.ndarray,
    p_axis: np.ndarray,
    candidates: np.ndarray,
    target_radius: float,
    link_radius: float,
    contact_gap: float,
    gaps: np.ndarray,
    in_contact: np.ndarray,
    mask: np.ndarray,
) -> None:
    """The candidates' surface gaps to the object and the virtual end-effector (§5).

    gap = ‖p_axis − p_link‖ − R_object − r_link; a candidate is in contact when its gap is
    below ``contact_gap``.

    Args:
        p_link: Closest point on each candidate's axis [m], (m, 3).
        p_axis: Closest point on the object's axis [m], (m, 3).
        candidates: 0-based candidate links, (m,) int.
        target_radius: R_object [m].
        link_radius: r_link [m].
        contact_gap: The gap below which a candidate touches [m].
        gaps: Output, the gaps [m], (m,).
        in_contact: Output, gap < contact_gap per candidate, (m,) bool.
        mask: Output, True on the links in contact (others left as given), (n_links,) bool.
    """
    for k in range(candidates.shape[0]):
        sx = p_axis[k, 0] - p_link[k, 0]
        sy = p_axis[k, 1] - p_link[k, 1]
        sz = p_axis[k, 2] - p_link[k, 2]
        gap = math.sqrt(sx * sx + sy * sy + sz * sz) - target_radius - link_radius
        gaps[k] = gap
        touching = gap < contact_gap
        in_contact[k] = touching
        if touching:
            mask[candidates[k]] = True


@njit(cache=True)
def object_tick_kernel(
    rotation: np.ndarray,
    translation: np.ndarray,
    offset_link: np.ndarray,
    offset_world: np.ndarray,
    line_start: np.ndarray,
    line_delta: np.ndarray,
    s: float,
    ds: float,
    jacobian: np.ndarray,
    dof_support: np.ndarray,
    v: np.ndarray,
    joint_v: np.ndarray,
    M: np.ndarray,
    L_inv: np.ndarray,
    gains: np.ndarray,
    mass_weighted: bool,
    motion: np.ndarray,
    damping_threshold: float,
    point: np.ndarray,
    desired_position: np.ndarray,
    desired_rate: np.ndarray,
    estimate: np.ndarray,
    J_linear: np.ndarray,
    torque: np.ndarray,
) -> bool:
    """One transporting tick, eqs. (35)-(55): p, p_d(t), ṗ_d(t), p_O and τ_Hybrid.

    p = T_Cj p_offset (C_j's placement R, t), p_d = p_i + s (p_f − p_i), ṗ_d = ṡ (p_f − p_i)
    (eq. 36), the estimate p_O = R p_offset + t + d (eq. 35), then
    :func:`object_transport_kernel`.

    Args:
        rotation: C_j's world rotation R, (3, 3).
        translation: C_j's world origin t [m], (3,).
        offset_link: p_offset in C_j's frame [m], (3,).
        offset_world: d, contact point to the object's centre (world) [m], (3,).
        line_start: p_i [m], (3,).
        line_delta: p_f − p_i [m], (3,).
        s: The quintic s(t).
        ds: ṡ(t) [1/s].
        jacobian: The joints' WORLD Jacobians ``data.J``, (6, nv).
        dof_support: 1 where a degree of freedom moves C_j, else 0, (nv,).
        v: The velocity, (nv,).
        joint_v: Index in v of each arm joint, (n,) int.
        M: The joints' mass matrix [kg m²], (n, n).
        L_inv: L⁻¹ of M = L Lᵀ, (n, n).
        gains: Rows k_p1a, k_p2a [1/m], k_s, c_d [s] per axis, (4, 3).
        mass_weighted: τ_a = M J_aᵀ f_a (else J_aᵀ f_a).
        motion: 1 where axis a applies P_a, 0 where I − P_a, (3,) int.
        damping_threshold: Of the damped 1×1 inverses.
        point: Output, p [m], (3,).
        desired_position: Output, p_d(t) [m], (3,).
        desired_rate: Output, ṗ_d(t) [m/s], (3,).
        estimate: Output, p_O [m], (3,).
        J_linear: Output, J_lin of p on the arm's joints, (3, n).
        torque: Output, τ_Hybrid [N m], (n,).

    Returns:
        False when the projections met non-finite values (the array forms then run).
    """
    px, py, pz = offset_link[0], offset_link[1], offset_link[2]
    for a in range(3):
        rotated = rotation[a, 0] * px + rotation[a, 1] * py + rotation[a, 2] * pz
        point[a] = rotated + translation[a]
        estimate[a] = rotated + translation[a] + offset_world[a]
        desired_position[a] = line_start[a] + s * line_delta[a]
        desired_rate[a] = ds * line_delta[a]
    return object_transport_kernel(
        point,
        jacobian,
        dof_support,
        v,
        joint_v,
        M,
        L_inv,
        desired_position,
        desired_rate,
        gains,
        mass_weighted,
        motion,
        damping_threshold,
        J_linear,
        torque,
    )
