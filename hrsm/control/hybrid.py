"""Segmented hybrid motion/force control of one segment, eqs. (22)-(34): the compiled law.

For a segment of n joints (indices ``at`` in the arm) with mass matrix M̂ = M[at, at], a
contact on its sensor link with unit push direction n̂ (world, from the link towards the
target's axis), contact Jacobian J (6×n, world-aligned, at the contact point p_c) and
Pfaffian constraint A = n̂ᵀ J_lin:

    q̈_cmd      = q̈_ref + K_p1 (q_ref − q) + K_d1 (q̇_ref − q̇)                       (31)
    x = M̂⁻¹ Aᵀ (M̂ = L Lᵀ),   s = (A x)⁺ (damped 1×1 inverse),   P = I − Aᵀ s xᵀ   (22), (32)
    τ_force    = Jᵀ (F_d + K_fp F_e + K_fi ∫F_e dt − K_damp ν),   F_e = F_d − F_ext    (28)-(30)
    M_H,d Δq̈ + B_H,d Δq̇ = (I − P) τ_d − τ_ext,   τ_d = f_d Aᵀ                       (23)
    Γ_sec      = P (M̂ q̈_cmd [+ h] + M_so q̈_cmd,o) + (I − P) τ_force                  (33), (34)

Forces are scalars along n̂ (F = [f n̂; 0]); the PI integral is a scalar along n̂, clamped to
±``ForceGains.integral_limit``. Before the segment's first contact (``latched``) the
reference is the planned (q_d, q̇_d, q̈_d) (eq. 33); from it on the impedance-corrected
q̇_d + Δq̇, q̈_d + Δq̈ (eq. 34), and q_d + Δq in the stiffness term with ``corrected_position``
(eq. 14). ``bias_compensation`` adds h = C(q, q̇) q̇ to the motion torque (eq. 32's P (M q̈ + η)).
The M_so q̈_cmd,o coupling of the other segments' commands keeps the arm's M whole.

Options beyond the paper (off by default; docs/gentle-contact.md): the force law
``FORCE_LAW_TARGET_IMPEDANCE``, (I − P) τ_force = Aᵀ φ with

    φ = f_ext + (Λ / M_d)(f_d − f_ext − B_d ν_n) + K_fi ∫F_e,   ν_n = n̂ · ν,   Λ = s

(s the projector's damped (A M̂⁻¹ Aᵀ)⁻¹, M_d = Λ and B_d = ζ Λ unless given); skin damping
τ_skin = − Σ_k σ(g_k) B_k A_kᵀ ν_n,k on the damped links, added outside P
(:func:`skin_damping_step`); and ``full_mass``: x = M⁻¹ A_pad over the whole arm (A padded with
zeros), Λ = (A_pad x)⁻¹, Γ = P (M q̈_cmd [+ h]) + (I − P) τ_force on every joint. With
``decoupling``, ρ = Λ_block A_pad M⁻¹ A_padᵀ is computed each tick (1 with ``full_mass``'s Λ).

Contact geometry: the closest points of the sensor link's axis and the target's axis give n̂
and p_c = (link-axis point) + r_link n̂; J_p = [J_lin + J_ang × p_c; J_ang] from the columns
of Pinocchio's joint Jacobians ``data.J`` (WORLD) that move the link, shifted to p_c.

A law is a :class:`SegmentParams` (frozen, from :func:`segment_law`) and a
:class:`SegmentWork` (buffers and run-time state); the compiled steps take their
:func:`~hrsm.jit.as_struct` forms. Their numpy references are in ``tests/reference/hybrid.py``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from hrsm.control.gains import gain_matrix, gain_vector
from hrsm.jit import njit
from hrsm.primitives import (
    cholesky_lower_of_block,
    cholesky_solve_vector,
    damped_inverse_scalar,
    segment_closest_parameters,
    shifted_point_column,
)

if TYPE_CHECKING:
    from hrsm.control.paper_config import PaperControllerConfig, SegmentConfig

__all__ = [
    "ACTIVE",
    "BOUNDED",
    "EXTERNAL",
    "FORCE_LAW_PI",
    "FORCE_LAW_TARGET_IMPEDANCE",
    "LATCHED",
    "STEP_NON_FINITE",
    "STEP_NON_FINITE_FORCE",
    "STEP_NOT_SPD",
    "STEP_OK",
    "SegmentParams",
    "SegmentWork",
    "contact_geometry_step",
    "segment_command_step",
    "segment_law",
    "segment_step",
    "skin_damping_step",
    "skin_torque_step",
]

#: Status of :func:`segment_step`: done, the states advanced.
STEP_OK = 0
#: M̂ is not numerically SPD: nothing was changed.
STEP_NOT_SPD = 1
#: A M̂⁻¹ Aᵀ (so n̂ or J) is not finite: nothing was changed.
STEP_NON_FINITE = 2
#: f_d − f_ext, dt or the approach bound is not finite: nothing was changed.
STEP_NON_FINITE_FORCE = 3

#: :attr:`SegmentParams.force_law`: eq. (30)'s PI law.
FORCE_LAW_PI = 0
#: :attr:`SegmentParams.force_law`: the force-subspace target impedance
#: (:attr:`~hrsm.control.paper_config.ForceTaskConfig.law`).
FORCE_LAW_TARGET_IMPEDANCE = 1

#: Positions in :attr:`SegmentWork.flags`: first contact declared (eq. 33 → 34, latched).
LATCHED = 0
#: A force task this tick (else P = I, no force law, no impedance step).
ACTIVE = 1
#: The PI output is bounded by ``force_input[3]`` (the approach before contact).
BOUNDED = 2
#: τ_ext of eq. (23) is ``external_torque`` (the skin links) rather than f_ext Aᵀ.
EXTERNAL = 3


class SegmentParams(NamedTuple):
    """One segment's frozen law (eqs. 23, 30, 31, 33): n joints, k impedance, m skin links."""

    at: np.ndarray  #: The segment's joints (0-based, in the arm), (n,) int64.
    others: np.ndarray  #: The other arm joints, (o,) int64.
    kp: np.ndarray  #: K_p1 [1/s²], (n,).
    kd: np.ndarray  #: K_d1 [1/s], (n,).
    bias_compensation: bool  #: Add h to the motion torque.
    corrected_position: bool  #: q_d + Δq in the stiffness term once latched (eq. 14).
    damping_threshold: float  #: Relative threshold of the damped inverse of A M̂⁻¹ Aᵀ.
    force_gains: np.ndarray  #: [K_fp, K_fi [1/s], ∫F_e bound [N s]], (3,).
    force_damping: np.ndarray  #: Diagonal of K_damp [N s/m, N m s/rad], (6,).
    impedance: bool  #: The segment has an impedance (eq. 23).
    impedance_at: np.ndarray  #: The impedance joints' positions in the segment, (k,) int64.
    impedance_inertia: np.ndarray  #: Diagonal of M_H,d [kg m²], (k,).
    impedance_damping: np.ndarray  #: B_H,d [N m s/rad], (k, k).
    link_radius: float  #: Capsule radius of the links [m] (p_c = axis point + r n̂).
    joint_v: np.ndarray  #: Index in v of each arm joint, (n_links,) int64.
    dof_support: np.ndarray  #: 1.0 where a v entry moves the sensor link, (nv,).
    skin_links: np.ndarray  #: Links (0-based) whose readings make τ_ext, (m,) int64.
    skin_support: np.ndarray  #: ``dof_support`` of each skin link, (m, nv).
    force_law: int  #: :data:`FORCE_LAW_PI` or :data:`FORCE_LAW_TARGET_IMPEDANCE`.
    target_inertia: float  #: M_d [kg] of the target impedance; 0: M_d = Λ.
    target_damping: float  #: B_d [N s/m]; 0: B_d = ``target_damping_rate`` Λ.
    target_damping_rate: float  #: ζ = B_d / Λ [1/s] when ``target_damping`` is 0.
    damped_links: np.ndarray  #: Links (0-based) with skin damping, (s,) int64.
    damped_support: np.ndarray  #: ``dof_support`` of each damped link, (s, nv).
    skin_damping: float  #: B_k [N s/m] of every damped link.
    skin_window: float  #: g_a [m]: σ(g) = clip(1 − g / g_a, 0, 1).
    target_radius: float  #: Radius of the force task's target [m] (the gaps g_k).
    full_mass: bool  #: P and Λ from the whole arm's M, applied to every joint's motion.
    decoupling: bool  #: Compute Λ_full and ρ every tick (``full_mass`` or logged).
    arm: np.ndarray  #: 0..n_links − 1, the whole arm's joints, (n_links,) int64.


class SegmentWork(NamedTuple):
    """One segment's run-time state and buffers (n joints, k impedance joints)."""

    flags: np.ndarray  #: [latched, active, bounded, external] (:data:`LATCHED`, ...), (4,).
    force_input: np.ndarray  #: [f_d [N], f_ext [N], dt [s], PI bound [N]] of the tick, (4,).
    integral: np.ndarray  #: ∫F_e dt [N s], (1,).
    dq: np.ndarray  #: Δq [rad], (k,).
    dq_rate: np.ndarray  #: Δq̇ [rad/s], (k,).
    dq_acceleration: np.ndarray  #: Δq̈ [rad/s²], (k,).
    rhs: np.ndarray  #: (I − P) τ_d − τ_ext on the impedance joints [N m], (k,).
    external_torque: np.ndarray  #: τ_ext from the skin links [N m], (n,).
    normal: np.ndarray  #: n̂, the last push direction (zeros: none yet), (3,).
    jacobian: np.ndarray  #: J_p at p_c on the segment's joints, (6, n).
    velocity: np.ndarray  #: ν = J_p v [m/s, rad/s], (6,).
    row: np.ndarray  #: A = n̂ᵀ J_p,lin on the arm's joints (the primary row), (n_links,).
    scratch: np.ndarray  #: The Cholesky factor, then P, and vectors, (n + 6, n).
    decoupling: np.ndarray  #: [Λ used by the projector [kg], ρ] of the tick, (2,).
    skin_gaps: np.ndarray  #: g_k of each damped link [m], (s,).
    skin_torque: np.ndarray  #: τ_skin on the segment's joints [N m], (n,).
    full_scratch: np.ndarray  #: The whole arm's factor and vectors, (n_links + 4, n_links)
    #: with ``decoupling``, else (0, n_links).


def _indices(values: object) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(values, dtype=np.int64).reshape(-1))


def segment_law(
    segment: SegmentConfig,
    config: PaperControllerConfig,
    support: tuple[np.ndarray, np.ndarray],
    link_radius: float,
) -> tuple[SegmentParams, SegmentWork]:
    """A segment's (params, work) from its configuration and the controller's options.

    The force law runs with ``config.force_control`` and a force task; the impedance with
    ``config.impedance`` and the force law; the skin links with ``impedance_sensing =
    "segment"`` (link k is moved by joint k). M_H,d is diagonal (``ImpedanceGains`` holds one
    value per joint), B_H,d is kept as a (k, k) matrix.

    Args:
        segment: The segment (joints, gains, force task, impedance).
        config: The controller's options (bias compensation, corrected position, damping).
        support: (index in v of each arm joint (n_links,), 1.0 where a degree of freedom
            moves link k (n_links, nv)) of the arm.
        link_radius: Capsule radius of the links [m].
    """
    at = _indices(np.asarray(segment.joints) - 1)
    joint_v, dof_support = support
    n_links, n = joint_v.shape[0], at.size
    kp, kd = segment.position.vectors(n)
    task = segment.force if config.force_control else None
    impedance = segment.impedance if (config.impedance and task is not None) else None
    impedance_at, inertia, damping = _indices(()), np.zeros(0), np.zeros((0, 0))
    skin: tuple[int, ...] = ()
    if impedance is not None:
        impedance_at = _indices([segment.joints.index(j) for j in impedance.joints])
        k = impedance_at.size
        inertia = gain_vector("impedance.inertia", impedance.inertia, k)  # M_H,d is diagonal
        damping = np.ascontiguousarray(gain_matrix("impedance.damping", impedance.damping, k))
        skin = impedance.joints if segment.impedance_sensing == "segment" else ()
    k = impedance_at.size
    skin_links = _indices([link - 1 for link in skin])
    damped = _indices([link - 1 for link in segment.skin.links] if segment.skin else [])
    target_law = task is not None and task.law == "target_impedance"
    full_mass = task is not None and config.projector_mass == "full"
    decoupling = task is not None and (full_mass or config.log_decoupling)
    sensor = segment.force.sensor_link - 1 if segment.force is not None else -1
    gains = task.gains if task is not None else None
    params = SegmentParams(
        at=at,
        others=_indices(np.setdiff1d(np.arange(n_links), at)),
        kp=np.ascontiguousarray(kp, dtype=float),
        kd=np.ascontiguousarray(kd, dtype=float),
        bias_compensation=bool(config.bias_compensation),
        corrected_position=bool(config.corrected_position),
        damping_threshold=float(config.damping_threshold),
        force_gains=np.zeros(3)
        if gains is None
        else np.array([gains.kp, gains.ki, gains.integral_limit], dtype=float),
        force_damping=np.zeros(6) if gains is None else np.array(gains.damping, dtype=float),
        impedance=impedance is not None,
        impedance_at=impedance_at,
        impedance_inertia=inertia,
        impedance_damping=damping,
        link_radius=float(link_radius),
        joint_v=_indices(joint_v),
        dof_support=np.array(dof_support[sensor])
        if sensor >= 0
        else np.zeros(dof_support.shape[1]),
        skin_links=skin_links,
        skin_support=np.ascontiguousarray(dof_support[skin_links], dtype=float),
        force_law=FORCE_LAW_TARGET_IMPEDANCE if target_law else FORCE_LAW_PI,
        target_inertia=float(task.target_inertia or 0.0) if target_law else 0.0,
        target_damping=float(task.target_damping or 0.0) if target_law else 0.0,
        target_damping_rate=float(task.target_damping_rate) if target_law else 0.0,
        damped_links=damped,
        damped_support=np.ascontiguousarray(dof_support[damped], dtype=float),
        skin_damping=float(segment.skin.damping) if segment.skin else 0.0,
        skin_window=float(segment.skin.window) if segment.skin else 1.0,
        target_radius=float(segment.force.target.radius) if segment.skin else 0.0,
        full_mass=full_mass,
        decoupling=decoupling,
        arm=_indices(np.arange(n_links)),
    )
    zeros = np.zeros
    work = SegmentWork(
        flags=zeros(4, dtype=np.bool_),
        force_input=zeros(4),
        integral=zeros(1),
        dq=zeros(k),
        dq_rate=zeros(k),
        dq_acceleration=zeros(k),
        rhs=zeros(k),
        external_torque=zeros(n),
        normal=zeros(3),
        jacobian=zeros((6, n)),
        velocity=zeros(6),
        row=zeros(n_links),
        scratch=zeros((n + 6, n)),
        decoupling=zeros(2),
        skin_gaps=zeros(damped.size),
        skin_torque=zeros(n),
        full_scratch=zeros((n_links + 4 if decoupling else 0, n_links)),
    )
    return params, work


@njit(cache=True)
def _commanded(params, work, joints: np.ndarray, i: int, corrected: bool) -> float:
    """q̈_cmd of the segment's joint i (eq. 31), the reference corrected when ``corrected``."""
    joint, impedance_at = params.at[i], params.impedance_at
    p, r, a = joints[0, joint], joints[1, joint], joints[2, joint]
    if corrected:
        for m in range(impedance_at.shape[0]):
            if impedance_at[m] == i:
                r = r + work.dq_rate[m]
                a = a + work.dq_acceleration[m]
                if params.corrected_position:
                    p = p + work.dq[m]
    return (a + params.kp[i] * (p - joints[3, joint])) + params.kd[i] * (r - joints[4, joint])


@njit(cache=True)
def segment_command_step(params, work, joints: np.ndarray, command: np.ndarray) -> None:
    """q̈_cmd of eq. (31) on the segment's joints, into ``command`` at ``at``.

    With the impedance-corrected reference once ``latched`` (eq. 34, Δq of the last tick).

    Args:
        params: The segment's :class:`SegmentParams` (struct).
        work: Its :class:`SegmentWork` (struct).
        joints: Rows q_d [rad], q̇_d [rad/s], q̈_d [rad/s²], q [rad], q̇ [rad/s] of the arm,
            (5, n_links).
        command: q̈_cmd of every arm joint [rad/s²], (n_links,), written at ``at``.
    """
    corrected = work.flags[LATCHED] and params.impedance
    for i in range(params.at.shape[0]):
        command[params.at[i]] = _commanded(params, work, joints, i, corrected)


@njit(cache=True)
def _push_direction(link_start, link_end, axis_start, axis_end, fallback, radius):
    """(n̂, p_c = point on the link's axis + radius n̂, axis distance [m]) towards a target.

    ``fallback`` (if a direction) when the axes meet, else a direction normal to the axis.
    """
    d1 = (link_end[0] - link_start[0], link_end[1] - link_start[1], link_end[2] - link_start[2])
    d2 = (axis_end[0] - axis_start[0], axis_end[1] - axis_start[1], axis_end[2] - axis_start[2])
    r = (
        link_start[0] - axis_start[0],
        link_start[1] - axis_start[1],
        link_start[2] - axis_start[2],
    )
    s, t = segment_closest_parameters(d1, d2, r)
    px = link_start[0] + s * d1[0]
    py = link_start[1] + s * d1[1]
    pz = link_start[2] + s * d1[2]
    ox = (axis_start[0] + t * d2[0]) - px
    oy = (axis_start[1] + t * d2[1]) - py
    oz = (axis_start[2] + t * d2[2]) - pz
    distance = math.sqrt(ox * ox + oy * oy + oz * oz)
    if distance > 1e-9:
        nx, ny, nz = ox / distance, oy / distance, oz / distance
    elif math.sqrt(fallback[0] ** 2 + fallback[1] ** 2 + fallback[2] ** 2) > 0.5:
        nx, ny, nz = fallback[0], fallback[1], fallback[2]
    else:  # on the axis, no history: any direction normal to the axis
        e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
        nx, ny, nz = 0.0, d2[2], -d2[1]  # axis × x̂
        if math.sqrt(ny * ny + nz * nz) < 1e-9 * math.sqrt(e):
            nx, ny, nz = -d2[2], 0.0, d2[0]  # axis × ŷ
        norm = math.sqrt(nx * nx + ny * ny + nz * nz)
        nx, ny, nz = nx / norm, ny / norm, nz / norm
    point = (px + radius * nx, py + radius * ny, pz + radius * nz)
    return (nx, ny, nz), point, distance


@njit(cache=True)
def contact_geometry_step(
    params,
    work,
    link_start: np.ndarray,
    link_end: np.ndarray,
    axis_start: np.ndarray,
    axis_end: np.ndarray,
    jacobian: np.ndarray,
    v: np.ndarray,
) -> None:
    """The force task's n̂, p_c, J_p, ν and constraint row A, into ``work``.

    Args:
        params: The segment's :class:`SegmentParams` (struct).
        work: Its :class:`SegmentWork` (struct): ``normal`` (also the fallback),
            ``jacobian``, ``velocity``, ``row`` written.
        link_start: Start (joint) of the sensor link's axis [m], (3,).
        link_end: End of the link's axis [m], (3,).
        axis_start: Start of the target's axis [m], (3,).
        axis_end: End of the target's axis [m], (3,).
        jacobian: The joints' WORLD Jacobians ``data.J``, (6, nv).
        v: The velocity [rad/s, ...], (nv,).
    """
    (nx, ny, nz), point, _ = _push_direction(
        link_start, link_end, axis_start, axis_end, work.normal, params.link_radius
    )
    work.normal[0], work.normal[1], work.normal[2] = nx, ny, nz
    support, velocity, row = params.dof_support, work.velocity, work.row
    for k in range(6):
        velocity[k] = 0.0
    for column in range(jacobian.shape[1]):
        if support[column] == 0.0:
            continue
        lx, ly, lz, wx, wy, wz = shifted_point_column(jacobian, column, point)
        rate = v[column]
        velocity[0] += lx * rate
        velocity[1] += ly * rate
        velocity[2] += lz * rate
        velocity[3] += wx * rate
        velocity[4] += wy * rate
        velocity[5] += wz * rate
    joint_v = params.joint_v
    for joint in range(joint_v.shape[0]):
        column = joint_v[joint]
        row[joint] = 0.0
        if support[column] != 0.0:
            lx, ly, lz, _, _, _ = shifted_point_column(jacobian, column, point)
            row[joint] = nx * lx + ny * ly + nz * lz
    J, at = work.jacobian, params.at
    for i in range(at.shape[0]):
        column = joint_v[at[i]]
        if support[column] != 0.0:
            J[0, i], J[1, i], J[2, i], J[3, i], J[4, i], J[5, i] = shifted_point_column(
                jacobian, column, point
            )
        else:
            for k in range(6):
                J[k, i] = 0.0


@njit(cache=True)
def _add_normal_force(params, jacobian, support, normal, point, force, torque) -> None:
    """Torque += force n̂ᵀ J_lin(point) on the segment's joints that move the link (support)."""
    at, joint_v = params.at, params.joint_v
    nx, ny, nz = normal
    for i in range(at.shape[0]):
        column = joint_v[at[i]]
        if support[column] != 0.0:
            lx, ly, lz, _, _, _ = shifted_point_column(jacobian, column, point)
            torque[i] += force * (nx * lx + ny * ly + nz * lz)


@njit(cache=True)
def skin_torque_step(
    params,
    work,
    starts: np.ndarray,
    ends: np.ndarray,
    axis_start: np.ndarray,
    axis_end: np.ndarray,
    jacobian: np.ndarray,
    readings: np.ndarray,
) -> None:
    """τ_ext = Σ_k f_k n̂_kᵀ J_lin,k(p_c,k) over the skin links, into ``work.external_torque``.

    Each link's n̂_k and p_c,k are estimated as the force link's (no fallback direction); a
    link reading exactly 0 N adds nothing.

    Args:
        params: The segment's :class:`SegmentParams` (struct).
        work: Its :class:`SegmentWork` (struct).
        starts: Start of every link's axis [m], (n_links, 3).
        ends: End of every link's axis [m], (n_links, 3).
        axis_start: Start of the target's axis [m], (3,).
        axis_end: End of the target's axis [m], (3,).
        jacobian: The joints' WORLD Jacobians ``data.J``, (6, nv).
        readings: f_k [N] of each skin link, (m,).
    """
    torque, at = work.external_torque, params.at
    no_history = (0.0, 0.0, 0.0)
    for i in range(at.shape[0]):
        torque[i] = 0.0
    for m in range(params.skin_links.shape[0]):
        reading = readings[m]
        if reading == 0.0:
            continue
        link = params.skin_links[m]
        (nx, ny, nz), point, _ = _push_direction(
            starts[link], ends[link], axis_start, axis_end, no_history, params.link_radius
        )
        _add_normal_force(
            params, jacobian, params.skin_support[m], (nx, ny, nz), point, reading, torque
        )


@njit(cache=True)
def skin_damping_step(
    params,
    work,
    starts: np.ndarray,
    ends: np.ndarray,
    target: np.ndarray,
    jacobian: np.ndarray,
    v: np.ndarray,
) -> None:
    """τ_skin = − Σ_k σ(g_k) B_k A_kᵀ (n̂_k · (v_k − v_t)) into ``work.skin_torque``.

    (:class:`~hrsm.control.paper_config.SkinDampingConfig`.) g_k = axis distance − r_link −
    r_target, σ(g) = clip(1 − g / g_a, 0, 1); n̂_k and p_c,k as the force link's (no fallback
    direction); v_k = J_lin,k(p_c,k) v over the degrees of freedom that move link k, v_t =
    v_o + ω × (p_c,k − o) the target's surface velocity.

    Args:
        params: The segment's :class:`SegmentParams` (struct).
        work: Its :class:`SegmentWork` (struct): ``skin_gaps``, ``skin_torque`` written.
        starts: Start of every link's axis [m], (n_links, 3).
        ends: End of every link's axis [m], (n_links, 3).
        target: Rows: the start and end of the target's axis, its origin o [m], v_o [m/s]
            and ω [rad/s] (world), (5, 3).
        jacobian: The joints' WORLD Jacobians ``data.J``, (6, nv).
        v: The velocity [rad/s, ...], (nv,).
    """
    torque, at = work.skin_torque, params.at
    axis_start, axis_end, origin, speed, spin = (
        target[0],
        target[1],
        target[2],
        target[3],
        target[4],
    )
    no_history = (0.0, 0.0, 0.0)
    for i in range(at.shape[0]):
        torque[i] = 0.0
    for m in range(params.damped_links.shape[0]):
        link = params.damped_links[m]
        (nx, ny, nz), point, distance = _push_direction(
            starts[link], ends[link], axis_start, axis_end, no_history, params.link_radius
        )
        gap = distance - params.link_radius - params.target_radius
        work.skin_gaps[m] = gap
        weight = min(max(1.0 - gap / params.skin_window, 0.0), 1.0)
        if weight == 0.0:
            continue
        rate = 0.0
        for column in range(jacobian.shape[1]):
            if params.damped_support[m, column] != 0.0:
                lx, ly, lz, _, _, _ = shifted_point_column(jacobian, column, point)
                rate += (nx * lx + ny * ly + nz * lz) * v[column]
        rx, ry, rz = point[0] - origin[0], point[1] - origin[1], point[2] - origin[2]
        wx, wy, wz = spin[0], spin[1], spin[2]
        rate -= nx * (speed[0] + wy * rz - wz * ry)
        rate -= ny * (speed[1] + wz * rx - wx * rz)
        rate -= nz * (speed[2] + wx * ry - wy * rx)
        force = -weight * params.skin_damping * rate
        _add_normal_force(
            params, jacobian, params.damped_support[m], (nx, ny, nz), point, force, torque
        )


@njit(cache=True)
def _row_solve(M, joints, L, row, scratch, x) -> tuple[int, float]:
    """(status, S): x = M[joints, joints]⁻¹ row (L its Cholesky factor), S = row · x."""
    if not cholesky_lower_of_block(M, joints, L):
        return STEP_NOT_SPD, 0.0
    cholesky_solve_vector(L, row, scratch, x)
    S = 0.0
    for i in range(x.shape[0]):
        S += row[i] * x[i]
    if not math.isfinite(S):
        return STEP_NON_FINITE, S
    return STEP_OK, S


@njit(cache=True)
def _projector(params, work, M: np.ndarray, A: np.ndarray) -> int:
    """P = I − Aᵀ s xᵀ into ``scratch[:n]`` (eqs. 22, 32), x = M̂⁻¹ Aᵀ; a status."""
    at, scratch = params.at, work.scratch
    n = at.shape[0]
    L = scratch[:n]
    x = scratch[n]
    status, S = _row_solve(M, at, L, A, scratch[n + 4], x)
    if status != STEP_OK:
        return status
    s = damped_inverse_scalar(S, params.damping_threshold)
    work.decoupling[0] = s
    for i in range(n):
        weight = A[i] * s
        for j in range(n):
            L[i, j] = (1.0 if i == j else 0.0) - weight * x[j]
    return STEP_OK


@njit(cache=True)
def _full_solve(params, work, M: np.ndarray, A: np.ndarray) -> int:
    """The whole arm's x = M⁻¹ A_pad, ρ = Λ_block A_pad x, with ``full_mass`` Λ = 1/(A_pad x).

    A_pad is the segment's row A padded with zeros; ``full_scratch`` holds L, x, A_pad and a
    vector. Needs ``work.decoupling[0]`` = Λ_block (:func:`_projector`); a status.
    """
    F, at = work.full_scratch, params.at
    N = F.shape[1]
    L, x, padded = F[:N], F[N], F[N + 1]
    for i in range(N):
        padded[i] = 0.0
    for i in range(at.shape[0]):
        padded[at[i]] = A[i]
    status, S = _row_solve(M, params.arm, L, padded, F[N + 2], x)
    if status != STEP_OK:
        return status
    work.decoupling[1] = work.decoupling[0] * S
    if params.full_mass:
        work.decoupling[0] = damped_inverse_scalar(S, params.damping_threshold)
    return STEP_OK


@njit(cache=True)
def _force_magnitude(params, work, error: float, candidate: float) -> float:
    """φ along n̂ before the bound: eq. (30)'s PI, or the target impedance's (class notes)."""
    gains, force = params.force_gains, work.force_input
    if params.force_law == FORCE_LAW_PI:
        return force[0] + gains[0] * error + gains[1] * candidate
    effective_mass = work.decoupling[0]
    inertia = params.target_inertia if params.target_inertia > 0.0 else effective_mass
    damping = params.target_damping
    if damping == 0.0:
        damping = params.target_damping_rate * effective_mass
    direction, velocity = work.normal, work.velocity
    normal_rate = direction[0] * velocity[0] + direction[1] * velocity[1]
    normal_rate += direction[2] * velocity[2]
    measured = force[1]
    return (
        measured
        + (effective_mass / inertia) * (error - damping * normal_rate)
        + gains[1] * candidate
    )


@njit(cache=True)
def _force_and_impedance(params, work, P: np.ndarray, A: np.ndarray, tau_force: np.ndarray):
    """τ_force of eq. (30) and the impedance step of eq. (23); ∫F_e, Δq, Δq̇, Δq̈ advanced."""
    force, gains, damping = work.force_input, params.force_gains, params.force_damping
    desired, measured, dt, bound = force[0], force[1], force[2], force[3]
    direction, J = work.normal, work.jacobian
    n = params.at.shape[0]
    error = desired - measured
    limit = gains[2]
    integral = work.integral
    candidate = min(max(integral[0] + error * dt, -limit), limit)
    magnitude = _force_magnitude(params, work, error, candidate)
    if work.flags[BOUNDED] and magnitude >= bound:
        magnitude = bound  # saturated: hold the integral
    else:
        integral[0] = candidate
    if params.force_law == FORCE_LAW_TARGET_IMPEDANCE:
        for i in range(n):  # Aᵀ φ
            tau_force[i] = A[i] * magnitude
    else:
        for i in range(n):
            total = 0.0
            for k in range(6):
                wrench = -damping[k] * work.velocity[k]
                if k < 3:
                    wrench = magnitude * direction[k] - damping[k] * work.velocity[k]
                total += J[k, i] * wrench
            tau_force[i] = total
    if not params.impedance:
        return
    impedance_at, rhs = params.impedance_at, work.rhs
    dq, dq_rate, dq_acceleration = work.dq, work.dq_rate, work.dq_acceleration
    k = impedance_at.shape[0]
    for m in range(k):  # rhs = τ_d − P τ_d − τ_ext, τ_d = f_d Aᵀ
        i = impedance_at[m]
        projected = 0.0
        for j in range(n):
            projected += P[i, j] * (desired * A[j])
        tau_ext = work.external_torque[i] if work.flags[EXTERNAL] else measured * A[i]
        rhs[m] = desired * A[i] - projected - tau_ext
    if work.flags[LATCHED]:
        for m in range(k):
            total = 0.0
            for j in range(k):
                total += params.impedance_damping[m, j] * dq_rate[j]
            dq_acceleration[m] = (rhs[m] - total) / params.impedance_inertia[m]
        for m in range(k):
            dq_rate[m] = dq_rate[m] + dt * dq_acceleration[m]
            dq[m] = dq[m] + dt * dq_rate[m]


@njit(cache=True)
def segment_step(
    params, work, M: np.ndarray, h: np.ndarray, joints: np.ndarray, command: np.ndarray, out
) -> int:
    """Γ_sec of eqs. (33)/(34) for one segment, added into ``out`` at its joints.

    The force task (``work.normal``, ``jacobian``, ``velocity`` of
    :func:`contact_geometry_step`; ``force_input``; ``flags``) projects and drives it when
    ``flags[ACTIVE]``; else P = I.

    Args:
        params: The segment's :class:`SegmentParams` (struct).
        work: Its :class:`SegmentWork` (struct).
        M: The arm's joint mass matrix M_θθ [kg m²], (n_links, n_links).
        h: Bias forces on the joints [N m], (n_links,).
        joints: Rows q_d, q̇_d, q̈_d, q, q̇ of the arm, (5, n_links).
        command: q̈_cmd of every joint before this tick's impedance step [rad/s²],
            (n_links,) (:func:`segment_command_step`): the coupling M_so q̈_cmd,o.
        out: Γ_sec is added at ``at`` [N m], (n_links,).

    Returns:
        :data:`STEP_OK`, or :data:`STEP_NOT_SPD` / :data:`STEP_NON_FINITE` /
        :data:`STEP_NON_FINITE_FORCE` with nothing changed.
    """
    at, others, scratch = params.at, params.others, work.scratch
    n = at.shape[0]
    P = scratch[:n]
    A = scratch[n + 1]
    tau_force = scratch[n + 2]
    tau_position = scratch[n + 3]
    motion = scratch[n + 4]
    active = work.flags[ACTIVE]
    if active:
        force = work.force_input
        if not (
            math.isfinite(force[0] - force[1])
            and math.isfinite(force[2])
            and (not work.flags[BOUNDED] or math.isfinite(force[3]))
        ):
            return STEP_NON_FINITE_FORCE
        J, direction = work.jacobian, work.normal
        for i in range(n):
            total = 0.0
            for k in range(3):
                total += direction[k] * J[k, i]
            A[i] = total
        status = _projector(params, work, M, A)
        if status == STEP_OK and params.decoupling:
            status = _full_solve(params, work, M, A)
        if status != STEP_OK:
            return status
        _force_and_impedance(params, work, P, A, tau_force)
    corrected = work.flags[LATCHED] and params.impedance
    for i in range(n):  # τ_position of eq. (31), the reference corrected after the step
        motion[i] = _commanded(params, work, joints, i, corrected)
    for i in range(n):
        total = 0.0
        for j in range(n):
            total += M[at[i], at[j]] * motion[j]
        if params.bias_compensation:
            total = total + h[at[i]]
        if others.shape[0]:
            coupling = 0.0
            for j in range(others.shape[0]):
                coupling += M[at[i], others[j]] * command[others[j]]
            total = total + coupling
        tau_position[i] = total
    if params.damped_links.shape[0]:  # τ_skin, outside P
        for i in range(n):
            out[at[i]] += work.skin_torque[i]
    if not active:
        for i in range(n):
            out[at[i]] += tau_position[i]
        return STEP_OK
    if params.full_mass:
        _full_projection(params, work, M, h, command, motion, tau_force, out)
        return STEP_OK
    for i in range(n):
        total = 0.0
        complement = 0.0
        for j in range(n):
            total += P[i, j] * tau_position[j]
            complement += ((1.0 if i == j else 0.0) - P[i, j]) * tau_force[j]
        out[at[i]] += total + complement
    return STEP_OK


@njit(cache=True)
def _full_projection(params, work, M, h, command, motion, tau_force, out) -> None:
    """P τ_motion + (I − P) τ_force on the whole arm, P = I − A_padᵀ Λ xᵀ.

    x is :func:`_full_solve`'s, τ_motion = M q̈_cmd (+ h) with this segment's corrected q̈_cmd.
    """
    F, at = work.full_scratch, params.at
    N = F.shape[1]
    x, padded, accelerations = F[N], F[N + 1], F[N + 3]
    for i in range(N):
        accelerations[i] = command[i]
    for i in range(at.shape[0]):
        accelerations[at[i]] = motion[i]
    along_motion = 0.0
    along_force = 0.0
    for i in range(at.shape[0]):
        along_force += x[at[i]] * tau_force[i]
    for i in range(N):  # τ_motion into ``command``'s place in F[N + 2]
        total = 0.0
        for j in range(N):
            total += M[i, j] * accelerations[j]
        if params.bias_compensation:
            total = total + h[i]
        F[N + 2, i] = total
        along_motion += x[i] * total
    effective_mass = work.decoupling[0]
    for i in range(N):
        out[i] += F[N + 2, i] + padded[i] * effective_mass * (along_force - along_motion)
