"""Per-link view of a contact evaluation: what sensors read and what the log records."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hrsm.jit import njit

__all__ = ["LinkContactSummary", "is_contact_free", "summarise_links"]


@dataclass(frozen=True)
class LinkContactSummary:
    """Contact state of every link at one state.

    Attributes:
        in_contact: Whether link j touches anything, (n_links,) bool.
        object_contact: Whether link j touches the free object, (n_links,) bool.
        normal_force: Σ f_n on link j [N], (n_links,): what a force sensor on it reads.
        penetration: Deepest penetration on link j [m], (n_links,).
        contact_point: Normal-force-weighted mean contact point on link j [m], world frame,
            (n_links, 3); zero where the link is free.
        contact_force: Total contact force on link j [N], world frame, (n_links, 3).
        max_penetration: Deepest penetration over all contacts [m].
        object_wrench: [force; moment about its centre] on the free object, world frame,
            [N, N m], (6,).
    """

    in_contact: np.ndarray
    object_contact: np.ndarray
    normal_force: np.ndarray
    penetration: np.ndarray
    contact_point: np.ndarray
    contact_force: np.ndarray
    max_penetration: float
    object_wrench: np.ndarray

    @property
    def link_in_contact(self) -> np.ndarray:
        """Alias of ``in_contact`` under its log-channel name (what viewers read)."""
        return self.in_contact

    @property
    def link_contact_point(self) -> np.ndarray:
        """Alias of ``contact_point`` under its log-channel name."""
        return self.contact_point

    @property
    def link_contact_force(self) -> np.ndarray:
        """Alias of ``contact_force`` under its log-channel name."""
        return self.contact_force


def summarise_links(evaluation: object, n_links: int) -> LinkContactSummary:
    """Aggregate a :class:`hrsm.contact.ContactEvaluation` per link.

    A link-link contact counts on both links, with opposite forces. Without contacts the
    summary's per-link arrays are shared read-only zeros (the usual case, built once per size);
    with contacts one compiled pass (:func:`_summary_kernel`) makes the sums, in the order of
    a loop over the contacts (``tests/test_sim_contact.py`` holds it to that loop exactly).
    """
    force_world = evaluation.object_force_world  # type: ignore[attr-defined]
    moment_world = evaluation.object_moment_world  # type: ignore[attr-defined]
    if not len(evaluation.normal_forces):  # type: ignore[attr-defined]
        # no contact (one normal force per contact): without assembling the contacts, and
        # with no wrench on the object either (the usual case) one summary shared by all
        if not (force_world.any() or moment_world.any()):
            return _free_summary(n_links, None)
        return _free_summary(n_links, np.concatenate([force_world, moment_world]))
    contacts = evaluation.contacts  # type: ignore[attr-defined]
    pairs = [contact.pair for contact in contacts]
    # every argument a fresh C-ordered array of one dtype: one compiled signature (the
    # evaluation's force arrays are read-only views of its table, a signature of their own)
    in_contact, object_contact, normal, depth, point, force = _summary_kernel(
        np.array([pair.link - 1 for pair in pairs], dtype=np.int64),
        np.array(
            [-1 if pair.other_link is None else pair.other_link - 1 for pair in pairs],
            dtype=np.int64,
        ),
        np.array([pair.kind == "link_object" for pair in pairs], dtype=np.bool_),
        np.array(evaluation.normal_forces, dtype=float),  # type: ignore[attr-defined]
        np.array([contact.depth for contact in contacts], dtype=float),
        np.array([contact.point_world for contact in contacts], dtype=float),
        np.array(evaluation.forces_world, dtype=float),  # type: ignore[attr-defined]
        n_links,
    )
    wrench = np.concatenate([force_world, moment_world])
    return LinkContactSummary(
        in_contact=in_contact,
        object_contact=object_contact,
        normal_force=normal,
        penetration=depth,
        contact_point=point,
        contact_force=force,
        max_penetration=float(depth.max()) if n_links else 0.0,
        object_wrench=wrench,
    )


@njit(cache=True)
def _summary_kernel(
    links: np.ndarray,
    other_links: np.ndarray,
    on_object: np.ndarray,
    normal_forces: np.ndarray,
    depths: np.ndarray,
    points: np.ndarray,
    forces: np.ndarray,
    n_links: int,
) -> tuple[np.ndarray, ...]:
    """The per-link sums of :func:`summarise_links` in one pass over the contacts.

    Args:
        links: Each contact's link, 0-based, (k,) int.
        other_links: The other link of a link-link contact, 0-based, else -1, (k,) int.
        on_object: Whether the contact is with the free object, (k,) bool.
        normal_forces: f_n [N], (k,).
        depths: Penetration δ [m], (k,).
        points: Contact points [m], world frame, (k, 3).
        forces: Force on the link [N], world frame, (k, 3); the other link gets the opposite.
        n_links: Number of links.

    Returns:
        in_contact, object_contact (n_links,) bool; Σ f_n (n_links,); the deepest δ
        (n_links,); the f_n-weighted mean point (n_links, 3); Σ force (n_links, 3). Each sum
        adds its terms in contact order, the second link of a pair right after the first.
    """
    in_contact = np.zeros(n_links, dtype=np.bool_)
    object_contact = np.zeros(n_links, dtype=np.bool_)
    normal = np.zeros(n_links)
    depth = np.zeros(n_links)
    weighted = np.zeros((n_links, 3))
    force = np.zeros((n_links, 3))
    for k in range(links.shape[0]):
        if on_object[k]:
            object_contact[links[k]] = True
        for side in range(2):
            index, sign = links[k], 1.0
            if side == 1:
                index, sign = other_links[k], -1.0
                if index < 0:
                    break
            in_contact[index] = True
            normal[index] += normal_forces[k]
            depth[index] = max(depth[index], depths[k])
            for axis in range(3):
                weighted[index, axis] += normal_forces[k] * points[k, axis]
                force[index, axis] += sign * forces[k, axis]
    point = np.zeros((n_links, 3))
    for index in range(n_links):
        if normal[index] > 0.0:
            for axis in range(3):
                point[index, axis] = weighted[index, axis] / normal[index]
    return in_contact, object_contact, normal, depth, point, force


_FREE: dict[int, tuple[np.ndarray, ...]] = {}
#: The summary of a state with no contact and no wrench on the object, per number of links.
_AT_REST: dict[int, LinkContactSummary] = {}


def is_contact_free(summary: LinkContactSummary) -> bool:
    """Whether ``summary`` is a contact-free state's (its per-link arrays are all zeros)."""
    arrays = _FREE.get(len(summary.in_contact))
    return arrays is not None and summary.in_contact is arrays[0]


def _free_summary(n_links: int, wrench: np.ndarray | None) -> LinkContactSummary:
    """The summary of a state with no contact: read-only zeros, shared between calls.

    ``wrench`` None: no wrench on the object either, and the whole summary is shared (its
    wrench read-only zeros too).
    """
    arrays = _FREE.get(n_links)
    if arrays is None:
        arrays = (
            np.zeros(n_links, dtype=bool),
            np.zeros(n_links),
            np.zeros((n_links, 3)),
        )
        for array in arrays:
            array.flags.writeable = False
        _FREE[n_links] = arrays
    if wrench is None:
        at_rest = _AT_REST.get(n_links)
        if at_rest is None:
            zeros = np.zeros(6)
            zeros.flags.writeable = False
            at_rest = _AT_REST[n_links] = _free_summary(n_links, zeros)
        return at_rest
    flags, values, vectors = arrays
    # the frozen dataclass's __init__ sets each field through object.__setattr__: filling
    # the instance's dict at once costs a fraction (a summary per control and log tick)
    summary = object.__new__(LinkContactSummary)
    summary.__dict__.update(
        in_contact=flags,
        object_contact=flags,
        normal_force=values,
        penetration=values,
        contact_point=vectors,
        contact_force=vectors,
        max_penetration=0.0,
        object_wrench=wrench,
    )
    return summary
