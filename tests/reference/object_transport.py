"""Object position control, eqs. (35)-(55), in numpy: the compiled steps' reference.

:class:`ObjectPositionControl`, :func:`stabilising_force`, :func:`estimate_object_position`,
:func:`virtual_end_effector` and :func:`joint_rates_from_twist` are the readable laws (see
:mod:`hrsm.control.object_control` for the math); :func:`object_queries`,
:func:`object_contacts` and :func:`object_step` have the signatures of its compiled
functions (same Params and Work) and compute the same in array form.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.control.gains import ObjectStabilisationGains
from hrsm.control.mass import MassSolver
from hrsm.control.object_control import AXIS_SUBSPACES_PAPER, ObjectParams, ObjectWork
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.errors import InvalidParameterError
from hrsm.geometry import skew
from tests.reference.projection import apply_axis_projectors, dynamically_consistent_pinv

__all__ = [
    "AXIS_SUBSPACES_PAPER",
    "ObjectControlOutput",
    "ObjectPositionControl",
    "VirtualEndEffector",
    "estimate_object_position",
    "joint_rates_from_twist",
    "stabilising_force",
    "virtual_end_effector",
]


class VirtualEndEffector(NamedTuple):
    """The links in contact with the object and the closest one.

    Attributes:
        links: Links in contact (1-based), ascending.
        closest_link: C_j, the contact link nearest the object (1-based).
    """

    links: tuple[int, ...]
    closest_link: int


def virtual_end_effector(
    in_contact: npt.ArrayLike, distances: npt.ArrayLike
) -> VirtualEndEffector | None:
    """The virtual end-effector from a contact mask, and C_j the closest of its links.

    Args:
        in_contact: Whether link k touches the object, shape (n_links,) of bool (link k at
            index k − 1).
        distances: Distance of each link to the object [m] (signed gap or axis distance; only
            the order matters), shape (n_links,).

    Returns:
        The contact links and C_j, or None when no link is in contact.
    """
    mask = np.asarray(in_contact, dtype=bool)
    gaps = np.asarray(distances, dtype=float)
    if mask.ndim != 1 or gaps.shape != mask.shape:
        raise InvalidParameterError(
            "in_contact, distances", (mask.shape, gaps.shape), "two arrays of shape (n_links,)"
        )
    links = np.flatnonzero(mask)
    if links.size == 0:
        return None
    closest = int(links[np.argmin(gaps[links])])
    return VirtualEndEffector(tuple(int(k) + 1 for k in links), closest + 1)


def estimate_object_position(
    transform_link_to_world: pin.SE3 | npt.ArrayLike,
    offset_link: npt.ArrayLike,
    offset_world: npt.ArrayLike,
) -> np.ndarray:
    """p_O = T_Cj p_offset + d, eq. (35).

    Args:
        transform_link_to_world: T_Cj, C_j's placement (pin.SE3 or a 4×4 homogeneous matrix).
        offset_link: p_offset, the contact point in C_j's frame [m], shape (3,).
        offset_world: d, the fixed offset from the contact point to the object's centre, in
            world coordinates [m], shape (3,).

    Returns:
        The object's centre in the world [m], shape (3,).
    """
    if isinstance(transform_link_to_world, pin.SE3):
        rotation = transform_link_to_world.rotation
        translation = transform_link_to_world.translation
    else:
        T = np.asarray(transform_link_to_world, dtype=float)
        if T.shape != (4, 4):
            raise InvalidParameterError("transform_link_to_world", T.shape, "a pin.SE3 or 4x4")
        rotation, translation = T[:3, :3], T[:3, 3]
    p = np.asarray(offset_link, dtype=float)
    d = np.asarray(offset_world, dtype=float)
    if p.shape != (3,) or d.shape != (3,):
        raise InvalidParameterError("offsets", (p.shape, d.shape), "two vectors of shape (3,)")
    return rotation @ p + translation + d


def joint_rates_from_twist(
    M: npt.ArrayLike,
    J: npt.ArrayLike,
    twist: npt.ArrayLike,
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> np.ndarray:
    """q̇ = J^# [ṗ_d; ω_d], J^# = M⁻¹ Jᵀ (J M⁻¹ Jᵀ)⁻¹, eq. (37).

    Args:
        M: Mass matrix [kg m²], shape (n, n).
        J: Jacobian of C_j (world-aligned), shape (m, n) with m = len(twist) (6 or 3).
        twist: Desired twist [m/s, rad/s], shape (m,).
        damping_threshold: See :mod:`hrsm.control.projection`.

    Returns:
        Joint rates [rad/s], shape (n,): the minimum-kinetic-energy rates realising the twist.
    """
    J = np.atleast_2d(np.asarray(J, dtype=float))
    twist = np.asarray(twist, dtype=float)
    if twist.shape != (J.shape[0],):
        raise InvalidParameterError("twist", twist.shape, f"shape ({J.shape[0]},) to match J")
    return dynamically_consistent_pinv(M, J, damping_threshold) @ twist


def stabilising_force(
    error: npt.ArrayLike, error_rate: npt.ArrayLike, gains: ObjectStabilisationGains
) -> np.ndarray:
    """Per-axis stabilising forces f_a along the world axes, eqs. (40)-(48).

    Args:
        error: e = p_d − p [m], shape (3,).
        error_rate: ė = ṗ_d − ṗ [m/s], shape (3,).
        gains: k_p1a, k_p2a, k_s, c_d per axis.

    Returns:
        (f_x, f_y, f_z), shape (3,): f_a acts along world axis a (module docstring).
    """
    e = np.asarray(error, dtype=float)
    de = np.asarray(error_rate, dtype=float)
    if e.shape != (3,) or de.shape != (3,):
        raise InvalidParameterError("error, error_rate", (e.shape, de.shape), "shapes (3,)")
    distance = np.abs(e)
    kp1, kp2 = np.asarray(gains.kp1), np.asarray(gains.kp2)
    ks, cd = np.asarray(gains.ks), np.asarray(gains.cd)
    magnitude = kp1 * np.expm1(kp2 * distance) + ks * distance
    return np.sign(e) * magnitude + cd * de


class ObjectControlOutput(NamedTuple):
    """What :meth:`ObjectPositionControl.compute` produced.

    Attributes:
        torque: τ_Hybrid [N m], shape (n,) (eq. 55).
        axis_torques: τ_x, τ_y, τ_z before projection, shape (3, n) (eqs. 49-51).
        forces: (f_x, f_y, f_z), shape (3,).
    """

    torque: np.ndarray
    axis_torques: np.ndarray
    forces: np.ndarray


class ObjectPositionControl:
    """τ_Hybrid of eq. (55) from the C_j tracking error.

    Args:
        gains: Stabilisation gains (eqs. 40-45).
        mass_weighted: τ_a = M Jᵀ f_a as the paper writes (True), or Jᵀ f_a.
        axis_subspaces: For each axis x, y, z: ``"motion"`` (apply P_a) or ``"constraint"``
            (apply I − P_a). Default: eq. (55) as printed.
        damping_threshold: Regularisation of the projectors.
    """

    def __init__(
        self,
        gains: ObjectStabilisationGains | None = None,
        mass_weighted: bool = True,
        axis_subspaces: Sequence[str] = AXIS_SUBSPACES_PAPER,
        damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
    ) -> None:
        self.gains = ObjectStabilisationGains() if gains is None else gains
        if not isinstance(self.gains, ObjectStabilisationGains):
            raise InvalidParameterError("gains", self.gains, "an ObjectStabilisationGains")
        subspaces = tuple(axis_subspaces)
        if len(subspaces) != 3 or any(s not in ("motion", "constraint") for s in subspaces):
            raise InvalidParameterError(
                "axis_subspaces", subspaces, "three of 'motion' or 'constraint' (x, y, z)"
            )
        self.axis_subspaces = subspaces
        self.mass_weighted = bool(mass_weighted)
        self.damping_threshold = damping_threshold

    def compute(
        self,
        M: npt.ArrayLike | MassSolver,
        J_linear: npt.ArrayLike,
        error: npt.ArrayLike,
        error_rate: npt.ArrayLike,
    ) -> ObjectControlOutput:
        """τ_Hybrid = Σ_a (P_a or I − P_a) τ_a, eqs. (46)-(55).

        Args:
            M: Mass matrix of the joints [kg m²], shape (n, n), or its
                :class:`~hrsm.control.projection.MassSolver` (shared with other projectors).
            J_linear: World linear Jacobian of the C_j point, shape (3, n).
            error: p_d − p of the C_j point [m], shape (3,).
            error_rate: ṗ_d − ṗ [m/s], shape (3,).
        """
        solver = M if isinstance(M, MassSolver) else MassSolver(M)
        M = solver.matrix
        J = np.asarray(J_linear, dtype=float)
        n = M.shape[0]
        if M.shape != (n, n) or J.shape != (3, n):
            raise InvalidParameterError("M, J_linear", (M.shape, J.shape), "(n, n) and (3, n)")
        forces = stabilising_force(error, error_rate, self.gains)
        axis_torques = J.T * forces  # column a = J_aᵀ f_a
        if self.mass_weighted:
            axis_torques = M @ axis_torques
        projected = apply_axis_projectors(solver, J, axis_torques, self.damping_threshold)
        # "motion": P_a τ_a; "constraint": (I − P_a) τ_a = τ_a − P_a τ_a
        torque = np.zeros(n)
        for axis, subspace in enumerate(self.axis_subspaces):
            tau = axis_torques[:, axis]
            torque += projected[:, axis] if subspace == "motion" else tau - projected[:, axis]
        return ObjectControlOutput(torque, axis_torques.T.copy(), forces)


# --------------------------------------------------------------------------------------------
# The compiled functions of hrsm.control.object_control, in array form (same signatures)
# --------------------------------------------------------------------------------------------
def object_queries(params: ObjectParams, starts, ends, axis_start, axis_end, out) -> None:
    """:func:`hrsm.control.object_control.object_queries`: candidates against the object."""
    candidates = params.candidates
    out[0], out[1] = starts[candidates], ends[candidates]
    out[2], out[3] = axis_start, axis_end


def object_contacts(params: ObjectParams, work: ObjectWork, closest) -> None:
    """:func:`hrsm.control.object_control.object_contacts`: gaps and the contact mask."""
    separation = closest[1] - closest[0]
    work.gaps[:] = (
        np.sqrt(np.sum(separation * separation, axis=1)) - params.target_radius - params.link_radius
    )
    work.in_contact[:] = work.gaps < params.contact_gap
    work.mask[:] = False
    work.mask[params.candidates[work.in_contact]] = True


def object_step(
    params: ObjectParams, work: ObjectWork, placement, scaling, jacobian, v, M, L_inv
) -> bool:
    """:func:`hrsm.control.object_control.object_step`, eqs. (35)-(55), in array form."""
    s, ds = scaling
    R, t = placement[:3, :3], placement[:3, 3]
    work.point[:] = R @ work.offset_link + t
    work.estimate[:] = estimate_object_position(placement, work.offset_link, work.offset_world)
    work.desired_position[:] = work.line_start + s * work.line_delta
    work.desired_rate[:] = ds * work.line_delta
    J_point = (jacobian[:3] - skew(work.point) @ jacobian[3:]) * (work.dof_support != 0.0)
    rate = J_point @ v
    work.J_linear[:] = J_point[:, params.joint_v]
    gains = ObjectStabilisationGains(*(tuple(row) for row in params.gains))
    subspaces = tuple("motion" if m else "constraint" for m in params.motion)
    control = ObjectPositionControl(
        gains, params.mass_weighted, subspaces, params.damping_threshold
    )
    output = control.compute(
        M,
        work.J_linear,
        work.desired_position - work.point,
        work.desired_rate - rate,
    )
    work.forces[:] = output.forces
    work.torque[:] = output.torque
    return bool(np.all(np.isfinite(output.torque)))
