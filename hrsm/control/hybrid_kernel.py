"""One segment's hybrid law, eqs. (23)-(34), in one compiled call per tick.

:func:`segment_command_kernel` is :meth:`hrsm.control.hybrid.SegmentHybridLaw.
acceleration_command` and :func:`segment_hybrid_kernel` is :meth:`~hrsm.control.hybrid.
SegmentHybridLaw.compute` (with the force law of :class:`~hrsm.control.hybrid.ForceLaw` and
the impedance step of :class:`~hrsm.control.impedance.SegmentedImpedance`) on the whole arm's
joint arrays, the segment picked by index arrays, in explicit loops and with no allocation:

    x = M̂⁻¹ Aᵀ (Cholesky M̂ = L Lᵀ, two triangular solves),   S = A x,   s = S⁺ (damped),
    P = I − Aᵀ s xᵀ                                                    (32), (33)
    τ_force = Jᵀ (F_d + K_fp F_e + K_fi ∫F_e − K_damp ν)                 (30)
    M_H,d Δq̈ + B_H,d Δq̇ = (I − P) τ_d − τ_ext                         (23)
    Γ = P (M̂ q̈_cmd + h + M_so q̈_cmd,o) + (I − P) τ_force                (33), (34)

The array laws stay the reference (a test holds the kernels equal to them to 1e-12); the
kernel leaves every state untouched and reports a status instead when the reference would
take another path (M̂ not numerically SPD: its LU fallback; a non-finite A: its error).
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.jit import njit

__all__ = [
    "KERNEL_NON_FINITE",
    "KERNEL_NOT_SPD",
    "KERNEL_OK",
    "contact_task_kernel",
    "segment_command_kernel",
    "segment_hybrid_kernel",
]

#: Status of :func:`segment_hybrid_kernel`: done, the states advanced.
KERNEL_OK = 0
#: M̂ is not numerically SPD (the reference solves by LU): nothing was changed.
KERNEL_NOT_SPD = 1
#: A (so n̂ or J) is not finite (the reference raises): nothing was changed.
KERNEL_NON_FINITE = 2

_TINY = float(np.finfo(float).tiny)
_PARALLEL = 1e-12  # hrsm.geometry.PARALLEL_TOLERANCE


@njit(cache=True)
def segment_command_kernel(
    at: np.ndarray,
    position: np.ndarray,
    rate: np.ndarray,
    acceleration: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    corrected: bool,
    corrected_position: bool,
    impedance_at: np.ndarray,
    dq: np.ndarray,
    dq_rate: np.ndarray,
    dq_acceleration: np.ndarray,
    out: np.ndarray,
) -> None:
    """q̈_cmd = q̈_ref + K_p1 (q_ref − q) + K_d1 (q̇_ref − q̇) on the segment's joints.

    Args:
        at: The segment's joints (0-based, in the arm), (n,) int.
        position: q_d of the arm [rad], (n_links,).
        rate: q̇_d [rad/s], (n_links,).
        acceleration: q̈_d [rad/s²], (n_links,).
        q: Joint angles [rad], (n_links,).
        v: Joint rates [rad/s], (n_links,).
        kp: K_p1 of the segment [1/s²], (n,).
        kd: K_d1 [1/s], (n,).
        corrected: Use the impedance-corrected reference of eq. (25) (after first contact).
        corrected_position: Also q_d + Δq in the stiffness term (eq. 14).
        impedance_at: The impedance joints' positions in the segment, (k,) int.
        dq: Δq [rad], (k,).
        dq_rate: Δq̇ [rad/s], (k,).
        dq_acceleration: Δq̈ [rad/s²], (k,).
        out: Output, q̈_cmd written at ``at`` [rad/s²], (n_links,).
    """
    for i in range(at.shape[0]):
        joint = at[i]
        p = position[joint]
        r = rate[joint]
        a = acceleration[joint]
        if corrected:
            for m in range(impedance_at.shape[0]):
                if impedance_at[m] == i:
                    r = r + dq_rate[m]
                    a = a + dq_acceleration[m]
                    if corrected_position:
                        p = p + dq[m]
        out[joint] = (a + kp[i] * (p - q[joint])) + kd[i] * (r - v[joint])


@njit(cache=True)
def segment_hybrid_kernel(
    M: np.ndarray,
    at: np.ndarray,
    others: np.ndarray,
    command: np.ndarray,
    position: np.ndarray,
    rate: np.ndarray,
    acceleration: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    h: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    bias_compensation: bool,
    contact: bool,
    J: np.ndarray,
    direction: np.ndarray,
    desired: float,
    measured: float,
    velocity: np.ndarray,
    dt: float,
    bounded: bool,
    magnitude_limit: float,
    force_gains: np.ndarray,
    force_damping: np.ndarray,
    integral: np.ndarray,
    damping_threshold: float,
    impedance: bool,
    corrected: bool,
    corrected_position: bool,
    impedance_at: np.ndarray,
    impedance_inertia: np.ndarray,
    impedance_damping: np.ndarray,
    external: bool,
    external_torque: np.ndarray,
    dq: np.ndarray,
    dq_rate: np.ndarray,
    dq_acceleration: np.ndarray,
    rhs: np.ndarray,
    work: np.ndarray,
    out: np.ndarray,
) -> int:
    """Γ_sec of eqs. (33)/(34) for one segment, added into ``out`` at its joints.

    Args:
        M: The arm's joint mass matrix M_θθ [kg m²], (n_links, n_links).
        at: The segment's joints (0-based), (n,) int.
        others: The other joints, (o,) int.
        command: q̈_cmd of every joint before this tick's impedance step [rad/s²],
            (n_links,) (:func:`segment_command_kernel`): the coupling M_so q̈_cmd,o.
        position: The planned q_d of the arm [rad], (n_links,).
        rate: q̇_d [rad/s], (n_links,).
        acceleration: q̈_d [rad/s²], (n_links,).
        q: Joint angles [rad], (n_links,).
        v: Joint rates [rad/s], (n_links,).
        h: Bias forces on the joints [N m], (n_links,).
        kp: K_p1 of the segment [1/s²], (n,).
        kd: K_d1 [1/s], (n,).
        bias_compensation: Add h to τ_position.
        contact: A force task this tick (else P = I, no force law, no impedance step).
        J: Contact Jacobian restricted to the segment, world-aligned, (6, n).
        direction: n̂, (3,).
        desired: f_d [N].
        measured: f_ext [N].
        velocity: ν [m/s, rad/s], (6,).
        dt: Control period [s].
        bounded: Bound the PI output by ``magnitude_limit`` (the approach).
        magnitude_limit: The bound [N].
        force_gains: [K_fp, K_fi [1/s], integral bound [N s]], (3,).
        force_damping: Diagonal of K_damp, (6,).
        integral: ∫F_e dt [N s], (1,), advanced in place.
        damping_threshold: Of the damped 1×1 inverse of A M̂⁻¹ Aᵀ.
        impedance: The segment has an impedance (stepped while ``contact``).
        corrected: The law's first contact happened (the impedance integrates and corrects).
        corrected_position: q_d + Δq in the stiffness term.
        impedance_at: Impedance joints' positions in the segment, (k,) int.
        impedance_inertia: Diagonal of M_H,d [kg m²], (k,).
        impedance_damping: B_H,d [N m s/rad], (k, k).
        external: τ_ext is ``external_torque`` rather than f_ext Aᵀ.
        external_torque: τ_ext [N m], (n,).
        dq: Δq [rad], (k,), advanced in place.
        dq_rate: Δq̇ [rad/s], (k,), advanced in place.
        dq_acceleration: Δq̈ [rad/s²], (k,), advanced in place.
        rhs: Output, (I − P) τ_d − τ_ext on the impedance joints [N m], (k,).
        work: Scratch, (n + 6, n) at least.
        out: Γ_sec is added at ``at`` [N m], (n_links,).

    Returns:
        :data:`KERNEL_OK`, or :data:`KERNEL_NOT_SPD` / :data:`KERNEL_NON_FINITE` with
        nothing changed.
    """
    n = at.shape[0]
    L = work[:n]  # Cholesky factor of M̂ (lower), then P
    x = work[n]  # M̂⁻¹ Aᵀ
    A = work[n + 1]
    tau_force = work[n + 2]
    tau_position = work[n + 3]
    scratch = work[n + 4]
    s = 0.0
    if contact:
        for i in range(n):
            total = 0.0
            for k in range(3):
                total += direction[k] * J[k, i]
            A[i] = total
        for i in range(n):  # M̂ = L Lᵀ
            for j in range(i + 1):
                total = M[at[i], at[j]]
                for k in range(j):
                    total -= L[i, k] * L[j, k]
                if i == j:
                    if not total > 0.0 or not math.isfinite(total):
                        return KERNEL_NOT_SPD
                    L[i, i] = math.sqrt(total)
                else:
                    L[i, j] = total / L[j, j]
        for i in range(n):  # L y = Aᵀ
            total = A[i]
            for k in range(i):
                total -= L[i, k] * scratch[k]
            scratch[i] = total / L[i, i]
        for i in range(n - 1, -1, -1):  # Lᵀ x = y
            total = scratch[i]
            for k in range(i + 1, n):
                total -= L[k, i] * x[k]
            x[i] = total / L[i, i]
        S = 0.0
        for i in range(n):
            S += A[i] * x[i]
        if not math.isfinite(S):
            return KERNEL_NON_FINITE
        eigenvalue = max(0.5 * (S + S), 0.0)  # projection._damped_inverse_scalar
        if eigenvalue <= _TINY:
            s = 0.0
        else:
            s = 1.0 / eigenvalue
            epsilon = damping_threshold * eigenvalue
            if eigenvalue < epsilon:
                rho2 = epsilon**2 * (1.0 - (eigenvalue / epsilon) ** 2)
                if rho2 != 0.0:
                    s = eigenvalue / (eigenvalue**2 + rho2)
        P = L
        for i in range(n):
            weight = A[i] * s
            for j in range(n):
                P[i, j] = (1.0 if i == j else 0.0) - weight * x[j]
        # the force law, eq. (30)
        error = desired - measured
        limit = force_gains[2]
        candidate = min(max(integral[0] + error * dt, -limit), limit)
        magnitude = desired + force_gains[0] * error + force_gains[1] * candidate
        if bounded and magnitude >= magnitude_limit:
            magnitude = magnitude_limit  # saturated: hold the integral
        else:
            integral[0] = candidate
        for i in range(n):
            total = 0.0
            for k in range(6):
                wrench = -force_damping[k] * velocity[k]
                if k < 3:
                    wrench = magnitude * direction[k] - force_damping[k] * velocity[k]
                total += J[k, i] * wrench
            tau_force[i] = total
        if impedance:  # eq. (23): rhs = τ_d − P τ_d − τ_ext, τ_d = f_d Aᵀ
            for m in range(impedance_at.shape[0]):
                i = impedance_at[m]
                projected = 0.0
                for j in range(n):
                    projected += P[i, j] * (desired * A[j])
                tau_ext = external_torque[i] if external else measured * A[i]
                rhs[m] = desired * A[i] - projected - tau_ext
            if corrected:
                for m in range(impedance_at.shape[0]):
                    total = 0.0
                    for j in range(impedance_at.shape[0]):
                        total += impedance_damping[m, j] * dq_rate[j]
                    dq_acceleration[m] = (rhs[m] - total) / impedance_inertia[m]
                for m in range(impedance_at.shape[0]):
                    dq_rate[m] = dq_rate[m] + dt * dq_acceleration[m]
                    dq[m] = dq[m] + dt * dq_rate[m]
    # τ_position of eq. (31) with the reference used (corrected after the impedance step)
    for i in range(n):
        joint = at[i]
        p = position[joint]
        r = rate[joint]
        a = acceleration[joint]
        if corrected and impedance:
            for m in range(impedance_at.shape[0]):
                if impedance_at[m] == i:
                    r = r + dq_rate[m]
                    a = a + dq_acceleration[m]
                    if corrected_position:
                        p = p + dq[m]
        scratch[i] = (a + kp[i] * (p - q[joint])) + kd[i] * (r - v[joint])
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += M[at[i], at[j]] * scratch[j]
        if bias_compensation:
            total = total + h[at[i]]
        if others.shape[0]:
            coupling = 0.0
            for j in range(others.shape[0]):
                coupling += M[at[i], others[j]] * command[others[j]]
            total = total + coupling
        tau_position[i] = total
    if not contact:
        for i in range(n):
            out[at[i]] += tau_position[i]
        return KERNEL_OK
    P = L
    for i in range(n):
        total = 0.0
        complement = 0.0
        for j in range(n):
            total += P[i, j] * tau_position[j]
            complement += ((1.0 if i == j else 0.0) - P[i, j]) * tau_force[j]
        out[at[i]] += total + complement
    return KERNEL_OK


@njit(cache=True)
def contact_task_kernel(
    link_start: np.ndarray,
    link_end: np.ndarray,
    axis_start: np.ndarray,
    axis_end: np.ndarray,
    fallback: np.ndarray,
    link_radius: float,
    jacobian: np.ndarray,
    dof_support: np.ndarray,
    v: np.ndarray,
    joint_v: np.ndarray,
    at: np.ndarray,
    direction: np.ndarray,
    point: np.ndarray,
    J: np.ndarray,
    velocity: np.ndarray,
    row: np.ndarray,
) -> None:
    """A force task's push direction, contact point, Jacobian, velocity and constraint row.

    What :meth:`hrsm.control.terms.SegmentsTerm._contact_task` does with
    :func:`~hrsm.geometry.closest_points_of_segment_pair` and
    :func:`~hrsm.control.hybrid.contact_jacobian_world`: n̂ from the link's axis towards the
    target's (``fallback`` when they meet, if it is a direction, else normal to the axis),
    p_c = (link-axis point) + r n̂, and J_p = [J_lin + J_ang × p_c; J_ang] from the joints'
    WORLD Jacobians (``data.J``) on the degrees of freedom that move the link.

    Args:
        link_start: Start (joint) of the sensor link's axis [m], (3,).
        link_end: End of the link's axis [m], (3,).
        axis_start: Start of the target's axis [m], (3,).
        axis_end: End of the target's axis [m], (3,).
        fallback: The last push direction (zeros: none), (3,).
        link_radius: Capsule radius of the links [m].
        jacobian: The joints' WORLD Jacobians ``data.J``, (6, nv).
        dof_support: 1 where a degree of freedom moves the link, else 0, (nv,).
        v: The velocity [rad/s, ...], (nv,).
        joint_v: Index in v of each arm joint, (n_links,) int.
        at: The segment's joints (0-based, in the arm), (n,) int.
        direction: Output, n̂, (3,).
        point: Output, p_c [m], (3,).
        J: Output, J_p on the segment's joints, (6, n).
        velocity: Output, ν = J_p v [m/s, rad/s], (6,).
        row: Output, n̂ᵀ J_p,lin on the arm's joints (the constraint row A), (n_links,).
    """
    # closest points, as hrsm.geometry.closest_points_of_segment_pair
    d1x = link_end[0] - link_start[0]
    d1y = link_end[1] - link_start[1]
    d1z = link_end[2] - link_start[2]
    d2x = axis_end[0] - axis_start[0]
    d2y = axis_end[1] - axis_start[1]
    d2z = axis_end[2] - axis_start[2]
    rx = link_start[0] - axis_start[0]
    ry = link_start[1] - axis_start[1]
    rz = link_start[2] - axis_start[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denominator = a * e - b * b
    s = 0.0
    if denominator > _PARALLEL * a * e:
        s = min(max((b * f - c * e) / denominator, 0.0), 1.0)
    t = (b * s + f) / max(e, _TINY)
    if t < 0.0:
        s = min(max(-c / max(a, _TINY), 0.0), 1.0)
    elif t > 1.0:
        s = min(max((b - c) / max(a, _TINY), 0.0), 1.0)
    t = min(max(t, 0.0), 1.0)
    px = link_start[0] + s * d1x
    py = link_start[1] + s * d1y
    pz = link_start[2] + s * d1z
    ox = (axis_start[0] + t * d2x) - px
    oy = (axis_start[1] + t * d2y) - py
    oz = (axis_start[2] + t * d2z) - pz
    distance = math.sqrt(ox * ox + oy * oy + oz * oz)
    if distance > 1e-9:
        nx, ny, nz = ox / distance, oy / distance, oz / distance
    elif math.sqrt(fallback[0] ** 2 + fallback[1] ** 2 + fallback[2] ** 2) > 0.5:
        nx, ny, nz = fallback[0], fallback[1], fallback[2]
    else:  # on the axis, no history: any direction normal to the axis
        nx, ny, nz = 0.0, d2z, -d2y  # axis × x̂
        if math.sqrt(ny * ny + nz * nz) < 1e-9 * math.sqrt(e):
            nx, ny, nz = -d2z, 0.0, d2x  # axis × ŷ
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / norm, ny / norm, nz / norm
    direction[0], direction[1], direction[2] = nx, ny, nz
    cx = px + link_radius * nx
    cy = py + link_radius * ny
    cz = pz + link_radius * nz
    point[0], point[1], point[2] = cx, cy, cz
    for k in range(6):
        velocity[k] = 0.0
    for column in range(jacobian.shape[1]):
        if dof_support[column] == 0.0:
            continue
        wx, wy, wz = jacobian[3, column], jacobian[4, column], jacobian[5, column]
        lx = jacobian[0, column] + (wy * cz - wz * cy)
        ly = jacobian[1, column] + (wz * cx - wx * cz)
        lz = jacobian[2, column] + (wx * cy - wy * cx)
        rate = v[column]
        velocity[0] += lx * rate
        velocity[1] += ly * rate
        velocity[2] += lz * rate
        velocity[3] += wx * rate
        velocity[4] += wy * rate
        velocity[5] += wz * rate
    for joint in range(joint_v.shape[0]):
        column = joint_v[joint]
        row[joint] = 0.0
        if dof_support[column] != 0.0:
            wx, wy, wz = jacobian[3, column], jacobian[4, column], jacobian[5, column]
            lx = jacobian[0, column] + (wy * cz - wz * cy)
            ly = jacobian[1, column] + (wz * cx - wx * cz)
            lz = jacobian[2, column] + (wx * cy - wy * cx)
            row[joint] = nx * lx + ny * ly + nz * lz
    for i in range(at.shape[0]):
        column = joint_v[at[i]]
        if dof_support[column] != 0.0:
            wx, wy, wz = jacobian[3, column], jacobian[4, column], jacobian[5, column]
            J[0, i] = jacobian[0, column] + (wy * cz - wz * cy)
            J[1, i] = jacobian[1, column] + (wz * cx - wx * cz)
            J[2, i] = jacobian[2, column] + (wx * cy - wy * cx)
            J[3, i], J[4, i], J[5, i] = wx, wy, wz
        else:
            for k in range(6):
                J[k, i] = 0.0
