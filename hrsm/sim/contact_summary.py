"""Per-link view of a contact evaluation: what sensors read and what the log records."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["LinkContactSummary", "summarise_links"]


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
    summary's per-link arrays are shared read-only zeros (the usual case, built once per size).
    """
    contacts = evaluation.contacts  # type: ignore[attr-defined]
    if not contacts:
        wrench = np.concatenate(
            [evaluation.object_force_world, evaluation.object_moment_world]  # type: ignore[attr-defined]
        )
        return _free_summary(n_links, wrench)
    in_contact = np.zeros(n_links, dtype=bool)
    object_contact = np.zeros(n_links, dtype=bool)
    normal = np.zeros(n_links)
    depth = np.zeros(n_links)
    weighted_point = np.zeros((n_links, 3))
    force = np.zeros((n_links, 3))
    normal_forces = evaluation.normal_forces  # type: ignore[attr-defined]
    forces_world = evaluation.forces_world  # type: ignore[attr-defined]
    for k, contact in enumerate(contacts):
        if contact.pair.kind == "link_object":
            object_contact[contact.pair.link - 1] = True
        sides = [(contact.pair.link - 1, 1.0)]
        if contact.pair.other_link is not None:
            sides.append((contact.pair.other_link - 1, -1.0))
        for index, sign in sides:
            in_contact[index] = True
            normal[index] += normal_forces[k]
            depth[index] = max(depth[index], contact.depth)
            weighted_point[index] += normal_forces[k] * contact.point_world
            force[index] += sign * forces_world[k]
    point = np.zeros((n_links, 3))
    loaded = normal > 0.0
    point[loaded] = weighted_point[loaded] / normal[loaded, np.newaxis]
    wrench = np.concatenate(
        [evaluation.object_force_world, evaluation.object_moment_world]  # type: ignore[attr-defined]
    )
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


_FREE: dict[int, tuple[np.ndarray, ...]] = {}


def _free_summary(n_links: int, wrench: np.ndarray) -> LinkContactSummary:
    """The summary of a state with no contact: read-only zeros, shared between calls."""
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
