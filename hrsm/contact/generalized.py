"""Generalised forces of the contact forces (paper eq. (4): the F_e terms), force sensors.

A contact's force F (world frame) acts on the link at the contact point p and −F acts on the
other body at the same point. In the world model, where the free object is a joint like the
others, the joint-space generalised force of all contacts is

    τ_c = Σ_c (J_link(p_c) − J_other(p_c))ᵀ F_c

with J(p) the 3×nv Jacobian of the point p fixed to a body, world-aligned (zero for a fixed
obstacle). :func:`hrsm.contact.kernel.contact_forces` reads the world-frame Jacobian
``data.J`` of every dof once: body j's Jacobian is J ∘ s_j (J with the columns of the dofs
that do not move body j zeroed), so J_link − J_other = J ∘ m with m = s_link − s_other, and
J(p)ᵀ F = J_bodyᵀ [F; p × F] without forming J(p):

    τ_c = Σ_c m_c ∘ (Jᵀ [F_c; p_c × F_c]).

The readable form, a loop with one ``pin.getJointJacobian`` per body, is
``tests/reference/contact.py``. :func:`link_normal_force` is what a force sensor reads.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.contact.geometry import Contact
from hrsm.errors import InvalidParameterError

__all__ = ["GeneralizedContactForce", "link_normal_force"]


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
