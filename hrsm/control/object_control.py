"""Object position control through the virtual end-effector, eqs. (35)-(55): Params, Work, step.

The **virtual end-effector** is the set of candidate links in contact with the object
(surface gap ‖p_axis − p_link‖ − R_object − r_link below ``contact_gap``); C_j is the one
closest to it (§5). The object is carried by making a point p of C_j follow a straight line
p_d(t) = p_i + s(t) (p_f − p_i) (eq. 36) with a per-axis stabilising force:

    e_a = p_d,a − p_a,   ė_a = ṗ_d,a − ṗ_a                                 (a ∈ {x, y, z})
    h_a = k_p1a (e^{k_p2a d_a} − 1) + k_s d_a + c_d v_a,   d_a = |e_a|          (40)-(45)
    f_a = h_a · sign(e_a) e_a-axis                                              (46)-(48)
    τ_a = M J_aᵀ f_a      (J: linear Jacobian of p, joints 1..C_j)              (49)-(51)
    τ_Hybrid = P_x τ_x + P_y τ_y + (I − P_z) τ_z                                (55)

Sign reading (the scrape's "h / d (p_b − p_b,i)" loses the operators): the force points along
the position error, so d_a = |e_a| and the unit direction is sign(e_a); the velocity term is
taken along the same direction, v_a = sign(e_a) ė_a, so that

    f_a = sign(e_a) [k_p1a (e^{k_p2a |e_a|} − 1) + k_s |e_a|] + c_d ė_a,

which equals h_a sign(e_a) for e_a ≠ 0 and stays continuous (pure damping) at e_a = 0.

Mapping: the paper writes τ = M Jᵀ f (f acts as an acceleration-level command, q̈ ≈ Jᵀ f);
that is the default, ``mass_weighted=False`` gives the plain τ = Jᵀ f.

Per-axis projections (eqs. 52-54): A_a = e_aᵀ J, P_a = I − A_aᵀ (A_a M⁻¹ A_aᵀ)⁻¹ A_a M⁻¹.
Note that A_a M⁻¹ P_a = 0, so **P_a τ_a gives C_j no acceleration along a**: read literally,
eq. (55) cancels the x and y stabilisation at C_j itself (it survives only through the other
links) and keeps the z one. The default ``axis_subspaces=("motion", "motion", "constraint")``
is eq. (55) as printed; ``("constraint",) * 3`` applies (I − P_a) on every axis, which
delivers each force to C_j along its own axis only.

The estimate of the object's centre is p_O = T_Cj p_offset + d (eq. 35). J of p is the WORLD
Jacobian Pinocchio computed (``data.J``) shifted to p on the degrees of freedom that move C_j.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hrsm.control.gains import ObjectStabilisationGains
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.control.projection_kernel import axis_projection_kernel
from hrsm.errors import InvalidParameterError
from hrsm.jit import njit
from hrsm.primitives import shifted_point_column

__all__ = [
    "AXIS_SUBSPACES_PAPER",
    "ObjectParams",
    "ObjectWork",
    "object_contacts",
    "object_params",
    "object_queries",
    "object_step",
    "object_work",
]

#: Eq. (55) as printed: P_x, P_y on the x and y torques, I − P_z on the z torque.
AXIS_SUBSPACES_PAPER = ("motion", "motion", "constraint")


class ObjectParams(NamedTuple):
    """Eqs. (35)-(55), frozen.

    Attributes:
        candidates: 0-based links that may form the virtual end-effector, (m,) int.
        target_radius: R_object [m].
        link_radius: r_link [m].
        contact_gap: Surface gap [m] below which a candidate touches.
        gains: Rows k_p1a, k_p2a [1/m], k_s, c_d [s] per axis, (4, 3).
        mass_weighted: τ_a = M J_aᵀ f_a (else J_aᵀ f_a).
        motion: 1 where axis a applies P_a, 0 where I − P_a, (3,) int.
        damping_threshold: Of the damped 1×1 inverses.
        joint_v: Index in v of each arm joint, (n,) int.
    """

    candidates: np.ndarray
    target_radius: float
    link_radius: float
    contact_gap: float
    gains: np.ndarray
    mass_weighted: bool
    motion: np.ndarray
    damping_threshold: float
    joint_v: np.ndarray


class ObjectWork(NamedTuple):
    """What the transport latched at t0, its outputs and scratch.

    Attributes:
        gaps: The candidates' surface gaps [m], (m,).
        in_contact: gap < contact_gap per candidate, (m,) bool.
        mask: True on the links in contact, (n_links,) bool.
        offset_link: p_offset, the contact point in C_j's frame [m], (3,) (latched).
        offset_world: d, contact point to the object's centre (world) [m], (3,) (latched).
        line_start: p_i [m], (3,) (latched).
        line_delta: p_f − p_i [m], (3,) (latched).
        dof_support: 1 where a degree of freedom moves C_j, (nv,) (latched).
        point: p [m], (3,).
        desired_position: p_d(t) [m], (3,).
        desired_rate: ṗ_d(t) [m/s], (3,).
        estimate: p_O [m], (3,).
        rate: Scratch, ṗ [m/s], (3,).
        forces: f_a [N], (3,).
        J_linear: J_lin of p on the arm's joints, (3, n).
        axis_torques: Scratch, τ_a as columns, (n, 3).
        weighted: Scratch, M τ_a, (n, 3).
        projected: Scratch, P_a τ_a, (n, 3).
        torque: τ_Hybrid [N m], (n,).
    """

    gaps: np.ndarray
    in_contact: np.ndarray
    mask: np.ndarray
    offset_link: np.ndarray
    offset_world: np.ndarray
    line_start: np.ndarray
    line_delta: np.ndarray
    dof_support: np.ndarray
    point: np.ndarray
    desired_position: np.ndarray
    desired_rate: np.ndarray
    estimate: np.ndarray
    rate: np.ndarray
    forces: np.ndarray
    J_linear: np.ndarray
    axis_torques: np.ndarray
    weighted: np.ndarray
    projected: np.ndarray
    torque: np.ndarray


def object_params(
    gains: ObjectStabilisationGains | None = None,
    mass_weighted: bool = True,
    axis_subspaces: Sequence[str] = AXIS_SUBSPACES_PAPER,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
    *,
    candidates: Sequence[int] = (),
    joint_v: Sequence[int] = (),
    target_radius: float = 0.0,
    link_radius: float = 0.05,
    contact_gap: float = 0.01,
) -> ObjectParams:
    """The :class:`ObjectParams` of the gains, the axes' subspaces and the geometry.

    Args:
        gains: Stabilisation gains (eqs. 40-45).
        mass_weighted: τ_a = M Jᵀ f_a as the paper writes (True), or Jᵀ f_a.
        axis_subspaces: For each axis x, y, z: ``"motion"`` (apply P_a) or ``"constraint"``
            (apply I − P_a). Default: eq. (55) as printed.
        damping_threshold: Regularisation of the projectors.
        candidates: 0-based candidate links.
        joint_v: Index in v of each arm joint.
        target_radius: R_object [m].
        link_radius: r_link [m].
        contact_gap: Surface gap [m] below which a candidate touches.

    Raises:
        InvalidParameterError: Naming ``gains`` or ``axis_subspaces``.
    """
    gains = ObjectStabilisationGains() if gains is None else gains
    if not isinstance(gains, ObjectStabilisationGains):
        raise InvalidParameterError("gains", gains, "an ObjectStabilisationGains")
    subspaces = tuple(axis_subspaces)
    if len(subspaces) != 3 or any(s not in ("motion", "constraint") for s in subspaces):
        raise InvalidParameterError(
            "axis_subspaces", subspaces, "three of 'motion' or 'constraint' (x, y, z)"
        )
    return ObjectParams(
        np.array(candidates, dtype=np.int64),
        float(target_radius),
        float(link_radius),
        float(contact_gap),
        np.array([gains.kp1, gains.kp2, gains.ks, gains.cd], dtype=float),
        bool(mass_weighted),
        np.array([s == "motion" for s in subspaces], dtype=np.int64),
        float(damping_threshold),
        np.array(joint_v, dtype=np.int64),
    )


def object_work(params: ObjectParams, n_links: int, nv: int) -> ObjectWork:
    """Zeroed :class:`ObjectWork` (n_links joints, nv degrees of freedom)."""
    m, n = params.candidates.size, params.joint_v.size
    return ObjectWork(
        np.zeros(m),
        np.zeros(m, dtype=bool),
        np.zeros(n_links, dtype=bool),
        *(np.zeros(3) for _ in range(4)),
        np.zeros(nv),
        *(np.zeros(3) for _ in range(6)),
        np.zeros((3, n)),
        *(np.zeros((n, 3)) for _ in range(3)),
        np.zeros(n),
    )


@njit(cache=True)
def object_queries(params: ObjectParams, starts, ends, axis_start, axis_end, out) -> None:
    """The candidate links' axes against the object's axis: [a0, a1, b0, b1] rows, into out.

    Args:
        params: The candidates.
        starts: Link axis starts [m], (n_links, 3).
        ends: Link axis ends [m], (n_links, 3).
        axis_start: Start of the object's axis [m], (3,).
        axis_end: End of the object's axis [m], (3,).
        out: Output, (4, m, 3).
    """
    for k in range(params.candidates.shape[0]):
        link = params.candidates[k]
        for axis in range(3):
            out[0, k, axis] = starts[link, axis]
            out[1, k, axis] = ends[link, axis]
            out[2, k, axis] = axis_start[axis]
            out[3, k, axis] = axis_end[axis]


@njit(cache=True)
def object_contacts(params: ObjectParams, work: ObjectWork, closest) -> None:
    """The candidates' gaps, which touch, and the virtual end-effector's mask (§5).

    Args:
        params: The candidates and radii.
        work: Writes ``gaps``, ``in_contact`` and ``mask``.
        closest: The closest points of :func:`object_queries`' rows [m], (2, m, 3): on the
            candidate's axis, on the object's.
    """
    p_link, p_axis = closest[0], closest[1]
    work.mask[:] = False
    for k in range(params.candidates.shape[0]):
        sx = p_axis[k, 0] - p_link[k, 0]
        sy = p_axis[k, 1] - p_link[k, 1]
        sz = p_axis[k, 2] - p_link[k, 2]
        gap = math.sqrt(sx * sx + sy * sy + sz * sz) - params.target_radius - params.link_radius
        work.gaps[k] = gap
        touching = gap < params.contact_gap
        work.in_contact[k] = touching
        if touching:
            work.mask[params.candidates[k]] = True


@njit(cache=True)
def object_step(
    params: ObjectParams, work: ObjectWork, placement, scaling, jacobian, v, M, L_inv
) -> bool:
    """One transporting tick, eqs. (35)-(55), into ``work``; False if the projections met NaN.

    p = T_Cj p_offset, p_d = p_i + s (p_f − p_i), ṗ_d = ṡ (p_f − p_i) (eq. 36), p_O = p + d
    (eq. 35), J_p = J_lin + J_ang × p on the latched degrees of freedom, ṗ = J_p v, f_a
    (eqs. 40-48), τ_a = M J_aᵀ f_a (or J_aᵀ f_a) and Σ_a P_a τ_a or (I − P_a) τ_a (52-55).

    Args:
        params: Gains, subspaces, damping.
        work: The latched transport (``offset_*``, ``line_*``, ``dof_support``); outputs.
        placement: T_Cj, C_j's world placement (homogeneous), (4, 4).
        scaling: (s(t), ṡ(t) [1/s]) of the quintic.
        jacobian: The degrees of freedom's WORLD Jacobians ``data.J``, (6, nv).
        v: The velocity, (nv,).
        M: The joints' mass matrix [kg m²], (n, n).
        L_inv: L⁻¹ of M = L Lᵀ, (n, n).
    """
    s, ds = scaling
    point, offset = work.point, work.offset_link
    for a in range(3):
        rotated = placement[a, 0] * offset[0] + placement[a, 1] * offset[1]
        rotated += placement[a, 2] * offset[2]
        point[a] = rotated + placement[a, 3]
        work.estimate[a] = rotated + placement[a, 3] + work.offset_world[a]
        work.desired_position[a] = work.line_start[a] + s * work.line_delta[a]
        work.desired_rate[a] = ds * work.line_delta[a]
    p = (point[0], point[1], point[2])
    rate, J_linear = work.rate, work.J_linear
    rate[:] = 0.0
    for column in range(jacobian.shape[1]):
        if work.dof_support[column] != 0.0:
            vx, vy, vz, _, _, _ = shifted_point_column(jacobian, column, p)
            rate[0] += vx * v[column]
            rate[1] += vy * v[column]
            rate[2] += vz * v[column]
    n = params.joint_v.shape[0]
    for joint in range(n):
        column = params.joint_v[joint]
        if work.dof_support[column] != 0.0:
            vx, vy, vz, _, _, _ = shifted_point_column(jacobian, column, p)
            J_linear[0, joint], J_linear[1, joint], J_linear[2, joint] = vx, vy, vz
        else:
            J_linear[0, joint] = J_linear[1, joint] = J_linear[2, joint] = 0.0
    gains, forces = params.gains, work.forces
    for a in range(3):  # eqs. (40)-(48)
        e = work.desired_position[a] - point[a]
        de = work.desired_rate[a] - rate[a]
        distance = abs(e)
        magnitude = gains[0, a] * math.expm1(gains[1, a] * distance) + gains[2, a] * distance
        sign = 1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0)
        forces[a] = sign * magnitude + gains[3, a] * de
    tau = work.axis_torques
    for a in range(3):  # τ_a = J_aᵀ f_a, then M τ_a
        for i in range(n):
            tau[i, a] = J_linear[a, i] * forces[a]
    if params.mass_weighted:
        weighted = work.weighted
        for i in range(n):
            for a in range(3):
                total = 0.0
                for k in range(n):
                    total += M[i, k] * tau[k, a]
                weighted[i, a] = total
        tau = weighted
    projected = work.projected
    if not axis_projection_kernel(L_inv, J_linear, tau, params.damping_threshold, projected):
        return False
    for i in range(n):
        total = 0.0
        for a in range(3):
            if params.motion[a]:
                total += projected[i, a]
            else:
                total += tau[i, a] - projected[i, a]
        work.torque[i] = total
    return True
