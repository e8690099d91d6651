"""Generalised forces of the contact forces (paper eq. (4): the F_e terms).

A contact's force F (world frame) acts on the link at the contact point p and −F acts on the
other body at the same point. In the world model, where the free object is a joint like the
others, the joint-space generalised force of all contacts is

    τ_c = Σ_c (J_link(p_c) − J_other(p_c))ᵀ F_c

with J(p) the 3×nv Jacobian of the point p fixed to a body, world-aligned (zero for a fixed
obstacle). It is computed as J_bodyᵀ [F; p × F] with J_body the body's 6×nv spatial Jacobian
in the world frame, which equals J(p)ᵀ F without forming J(p). The object's share is also
returned as a world wrench about its centre.

:func:`generalized_contact_force` is a loop over the contacts with one
``pin.getJointJacobian`` per body: the readable reference. The hot path
(:func:`hrsm.contact.kernel.contact_forces`) reads the world-frame Jacobian ``data.J`` of
every dof once: body j's Jacobian is J ∘ s_j (J with the columns of the dofs that do not move
body j zeroed), so J_link − J_other = J ∘ m with m = s_link − s_other, and

    τ_c = Σ_c m_c ∘ (Jᵀ [F_c; p_c × F_c]).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.contact.geometry import Contact
from hrsm.errors import InvalidParameterError
from hrsm.geometry import cross, skew

__all__ = [
    "GeneralizedContactForce",
    "generalized_contact_force",
    "link_normal_force",
    "point_jacobian_world",
]


class GeneralizedContactForce(NamedTuple):
    """The contact forces seen by the world model.

    Attributes:
        generalized_force: τ_c in joint space [N m or N], shape (nv,) of the world model
            (arm entries first, then the object's six in its free-flyer convention).
        object_force_world: Total force on the free object in [N], world frame, (3,).
        object_moment_world: Total moment on the object about its centre in [N m], world
            frame, (3,). Zero without an object.
    """

    generalized_force: np.ndarray
    object_force_world: np.ndarray
    object_moment_world: np.ndarray


def point_jacobian_world(
    model: pin.Model, data: pin.Data, joint_id: int, point_world: npt.ArrayLike
) -> np.ndarray:
    """Jacobian of the point of joint ``joint_id``'s body at ``point_world``, world-aligned.

    v_p = J_p v with J_p = J_lin − [p]× J_ang, from the joint's Jacobian in the WORLD frame
    (linear part at the world origin). Assumes ``pin.computeJointJacobians`` was called.

    Args:
        model: The Pinocchio model.
        data: Its data, with fresh joint Jacobians.
        joint_id: The body's joint; 0 (the universe) gives zeros.
        point_world: The point in [m], world frame, (3,).

    Returns:
        J_p in [m/s per unit of v], shape (3, nv).
    """
    if joint_id == 0:
        return np.zeros((3, model.nv))
    J = pin.getJointJacobian(model, data, joint_id, pin.ReferenceFrame.WORLD)
    return J[:3] - skew(point_world) @ J[3:]


def generalized_contact_force(
    model: pin.Model,
    data: pin.Data,
    contacts: Sequence[Contact],
    forces_world: npt.ArrayLike,
    object_joint_id: int | None = None,
) -> GeneralizedContactForce:
    """Joint-space generalised force τ_c = Σ (J_link − J_other)ᵀ F of all contacts.

    Runs ``pin.computeJointJacobians(model, data)`` once (forward kinematics must be fresh in
    ``data``), then a small loop over the contacts.

    Args:
        model: The world model.
        data: Its data, with fresh forward kinematics at the contacts' state.
        contacts: The contacts, n of them.
        forces_world: Force on the link of each contact in [N], world frame, shape (n, 3);
            the other body receives the opposite force at the same point.
        object_joint_id: Joint id of the free object (``world.object_joint_id``), for the
            object's wrench; None without an object.

    Returns:
        τ_c (nv,), and the object's force and moment about its centre (world frame).

    Raises:
        InvalidParameterError: ``forces_world`` has the wrong shape or is not finite.
    """
    forces = np.asarray(forces_world, dtype=float).reshape(-1, 3)
    if forces.shape[0] != len(contacts) or not np.isfinite(forces).all():
        raise InvalidParameterError(
            "forces_world", forces.shape, f"finite, shape ({len(contacts)}, 3)"
        )
    tau = np.zeros(model.nv)
    object_force = np.zeros(3)
    object_moment = np.zeros(3)
    if not contacts:
        return GeneralizedContactForce(tau, object_force, object_moment)
    pin.computeJointJacobians(model, data)
    centre = data.oMi[object_joint_id].translation.copy() if object_joint_id is not None else None
    world = pin.ReferenceFrame.WORLD
    for contact, force in zip(contacts, forces, strict=True):
        pair = contact.pair
        point = contact.point_world
        # J_pᵀ F = J_worldᵀ [F; p × F]: the force as a wrench about the world origin
        wrench = np.concatenate((force, cross(point, force)))
        tau += pin.getJointJacobian(model, data, pair.link_joint_id, world).T @ wrench
        if pair.other_joint_id != 0:
            tau -= pin.getJointJacobian(model, data, pair.other_joint_id, world).T @ wrench
        if centre is not None and pair.other_joint_id == object_joint_id:
            object_force -= force
            object_moment -= cross(point - centre, force)
    return GeneralizedContactForce(tau, object_force, object_moment)


def link_normal_force(
    contacts: Sequence[Contact], normal_forces: npt.ArrayLike, link: int
) -> float:
    """What a force sensor on ``link`` reads: the sum of the normal-force magnitudes on it.

    Counts the contacts where the link is either body (a link-link contact loads both).

    Args:
        contacts: The contacts, n of them.
        normal_forces: f_n of each contact in [N], shape (n,).
        link: The link (1-based).

    Returns:
        Σ f_n over the link's contacts in [N].
    """
    f_n = np.asarray(normal_forces, dtype=float).reshape(-1)
    if f_n.shape[0] != len(contacts):
        raise InvalidParameterError("normal_forces", f_n.shape, f"shape ({len(contacts)},)")
    total = 0.0
    for contact, value in zip(contacts, f_n, strict=True):
        if link in (contact.pair.link, contact.pair.other_link):
            total += float(abs(value))
    return total
