"""The stateful contact model: geometry, Flores normal force, Stribeck friction, τ_c.

:class:`ContactModel` evaluates every contact of a world at a state (q, v) and returns a
:class:`ContactEvaluation`: the contacts, their forces, the joint-space generalised force and
the object's wrench. The only state it keeps between evaluations is a :class:`ContactMemory`:
per touching pair, the impact speed δ̇⁽⁻⁾ recorded at first touch (eq. (10)) and the last
normal (for the degenerate-normal fallback).

Evaluating never changes the memory. Each evaluation returns the memory *it would leave*
(new pairs added with their first-touch speed, separated pairs cleared); the simulator
decides when that becomes the committed memory::

    contact = ContactModel(world)
    # one RK4 step from the accepted state (q, v):
    e1 = contact.evaluate(q, v)        # first touches at (q, v) recorded in e1.memory
    contact.commit(e1.memory)          # (q, v) is an accepted state: commit its memory
    e2 = contact.evaluate(q2, v2)      # intermediate stages read the committed memory
    e3 = contact.evaluate(q3, v3)      # and never commit theirs
    e4 = contact.evaluate(q4, v4)
    # to reject a step (adaptive dt): snapshot = contact.memory before it, then
    # contact.commit(snapshot) to roll back.

A pair that first touches at an intermediate stage uses that stage's δ̇ as its impact speed
within the step; its memory is recorded at the first accepted state where it touches.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from hrsm.contact.friction import FRICTION_REGULARISATION_VELOCITY, _stribeck_friction_force
from hrsm.contact.generalized import generalized_contact_force, link_normal_force
from hrsm.contact.geometry import (
    CONTACT_MARGIN,
    Contact,
    ContactGeometry,
    ContactKind,
    PairDistance,
    detect_contacts,
)
from hrsm.contact.normal_force import IMPACT_SPEED_FLOOR, _flores_normal_force
from hrsm.contact.stiffness import hertz_stiffness, self_contact_material
from hrsm.errors import InvalidParameterError
from hrsm.model.world import World
from hrsm.params import TABLE3_MATERIAL, ContactMaterial
from hrsm.validation import positive

__all__ = ["ContactEvaluation", "ContactMemory", "ContactModel"]


def _readonly(mapping: Mapping) -> Mapping:
    return MappingProxyType(dict(mapping))


@dataclass(frozen=True, eq=False)
class ContactMemory:
    """What the contact model remembers of touching pairs, by pair index. Immutable.

    Attributes:
        impact_speeds: δ̇⁽⁻⁾ in [m/s] of each touching pair, recorded when it first touched
            (already floored). Paper eq. (10).
        normals: Last unit normal of each touching pair (from the other body into the link).
    """

    impact_speeds: Mapping[int, float] = field(default_factory=dict)
    normals: Mapping[int, tuple[float, float, float]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "impact_speeds", _readonly(self.impact_speeds))
        object.__setattr__(self, "normals", _readonly(self.normals))

    @property
    def pairs(self) -> frozenset[int]:
        """Indices of the pairs in contact."""
        return frozenset(self.impact_speeds)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ContactMemory):
            return NotImplemented
        return dict(self.impact_speeds) == dict(other.impact_speeds) and dict(self.normals) == dict(
            other.normals
        )


@dataclass(frozen=True, eq=False)
class ContactEvaluation:
    """All contact quantities of a world at one state.

    Attributes:
        contacts: The touching pairs, n of them.
        nearby: Every pair within the contact margin (touching or not), with its distance.
        stiffness: Hertz stiffness K of each contact in [N/m^1.5], (n,).
        impact_speeds: δ̇⁽⁻⁾ used for each contact in [m/s], (n,).
        normal_forces: f_n of each contact in [N], ≥ 0, (n,). Eqs. (9)-(10).
        friction_forces: Friction on the link in [N], world frame, (n, 3).
        forces_world: Total force on the link f_n n + f_t in [N], world frame, (n, 3); the
            other body receives the opposite at ``contact.point_world``.
        generalized_force: τ_c in the world model's joint space, (nv,).
        object_force_world: Total contact force on the free object in [N], (3,).
        object_moment_world: Moment on the object about its centre in [N m], (3,).
        memory: The memory this state leaves (commit it only for an accepted state).
    """

    contacts: tuple[Contact, ...]
    nearby: tuple[PairDistance, ...]
    stiffness: np.ndarray
    impact_speeds: np.ndarray
    normal_forces: np.ndarray
    friction_forces: np.ndarray
    forces_world: np.ndarray
    generalized_force: np.ndarray
    object_force_world: np.ndarray
    object_moment_world: np.ndarray
    memory: ContactMemory

    def link_normal_force(self, link: int) -> float:
        """Force-sensor reading of ``link`` (1-based): Σ f_n on it in [N]."""
        return link_normal_force(self.contacts, self.normal_forces, link)

    def links_in_contact(self) -> tuple[int, ...]:
        """The links touching anything, sorted, each once (both links of a link-link pair)."""
        links: set[int] = set()
        for contact in self.contacts:
            links.add(contact.pair.link)
            if contact.pair.other_link is not None:
                links.add(contact.pair.other_link)
        return tuple(sorted(links))


class ContactModel:
    """Evaluates the multi-point contact forces of a world (paper §3.2).

    Args:
        world: The arm, obstacles and optional free object.
        material: Robot-against-target materials (Table 3), for link-obstacle and link-object
            contacts.
        self_material: Materials of link-link contacts; defaults to the robot's surface on
            both sides (:func:`hrsm.contact.stiffness.self_contact_material`).
        margin: Contact margin of the distance queries in [m], > 0.
        impact_speed_floor: Floor on δ̇⁽⁻⁾ in [m/s], > 0.
        friction_regularisation_velocity: v_ε of the friction law in [m/s], > 0; also the
            sticking threshold.

    Attributes:
        geometry: The distance queries (owns its Pinocchio data).
        material, self_material, impact_speed_floor, friction_regularisation_velocity: As
            given.
    """

    def __init__(
        self,
        world: World,
        material: ContactMaterial = TABLE3_MATERIAL,
        *,
        self_material: ContactMaterial | None = None,
        margin: float = CONTACT_MARGIN,
        impact_speed_floor: float = IMPACT_SPEED_FLOOR,
        friction_regularisation_velocity: float = FRICTION_REGULARISATION_VELOCITY,
    ) -> None:
        if not isinstance(material, ContactMaterial):
            raise InvalidParameterError("material", material, "a ContactMaterial")
        if self_material is None:
            self_material = self_contact_material(material)
        if not isinstance(self_material, ContactMaterial):
            raise InvalidParameterError("self_material", self_material, "a ContactMaterial")
        self.material = material
        self.self_material = self_material
        self.impact_speed_floor = positive("impact_speed_floor", impact_speed_floor)
        self.friction_regularisation_velocity = positive(
            "friction_regularisation_velocity", friction_regularisation_velocity
        )
        self.geometry = ContactGeometry(world, margin)
        self.world = world
        # Hertz stiffness of each pair: lateral (curved) and end-face (flat) contact
        self._stiffness_curved = np.empty(len(self.geometry.pairs))
        self._stiffness_flat = np.empty(len(self.geometry.pairs))
        for pair in self.geometry.pairs:
            pair_material = self_material if pair.kind is ContactKind.LINK_LINK else material
            self._stiffness_curved[pair.index] = hertz_stiffness(
                pair_material, pair.link_radius, pair.other_radius
            )
            self._stiffness_flat[pair.index] = hertz_stiffness(
                pair_material, pair.link_radius, math.inf
            )
        self._memory = ContactMemory()

    # ---------------------------------------------------------------- memory
    @property
    def memory(self) -> ContactMemory:
        """The committed memory (immutable: keep it as a snapshot)."""
        return self._memory

    def commit(self, memory: ContactMemory) -> None:
        """Make ``memory`` (from an evaluation at an accepted state, or a snapshot) current."""
        if not isinstance(memory, ContactMemory):
            raise InvalidParameterError("memory", type(memory).__name__, "a ContactMemory")
        self._memory = memory

    def reset(self) -> None:
        """Forget every contact (as at the start of a simulation)."""
        self._memory = ContactMemory()

    # ---------------------------------------------------------------- evaluation
    def evaluate(
        self, q: npt.ArrayLike, v: npt.ArrayLike, memory: ContactMemory | None = None
    ) -> ContactEvaluation:
        """All contacts, forces and the generalised force at the state (q, v).

        Args:
            q: World configuration, shape (world.nq,).
            v: World velocity, shape (world.nv,).
            memory: The memory to read; defaults to the committed one. Not modified.

        Returns:
            The evaluation, whose ``memory`` is what this state would leave.

        Raises:
            GeometryError: q is not finite or malformed.
            InvalidStateError: v is not finite or malformed.
        """
        memory = self._memory if memory is None else memory
        geometry = self.geometry
        geometry.update(q, v)
        nearby = geometry.nearby_pairs()
        contacts = detect_contacts(
            geometry, nearby, memory.normals, self.friction_regularisation_velocity
        )
        n = len(contacts)
        if n == 0:
            zero3 = np.zeros(3)
            return ContactEvaluation(
                contacts=(),
                nearby=nearby,
                stiffness=np.zeros(0),
                impact_speeds=np.zeros(0),
                normal_forces=np.zeros(0),
                friction_forces=np.zeros((0, 3)),
                forces_world=np.zeros((0, 3)),
                generalized_force=np.zeros(self.world.nv),
                object_force_world=zero3,
                object_moment_world=zero3.copy(),
                memory=ContactMemory(),
            )
        impact_speeds: dict[int, float] = {}
        normals: dict[int, tuple[float, float, float]] = {}
        scalars = []  # K, δ̇⁽⁻⁾, δ, δ̇ of each contact
        self_contact = []
        for contact in contacts:
            pair = contact.pair
            index = pair.index
            flat = geometry.cylinder_face_contact(pair, contact.point_other_world)
            speed = memory.impact_speeds.get(index)
            if speed is None:
                speed = max(contact.depth_rate, self.impact_speed_floor)
            impact_speeds[index] = speed
            normal = contact.normal_world
            normals[index] = (float(normal[0]), float(normal[1]), float(normal[2]))
            stiffness = (self._stiffness_flat if flat else self._stiffness_curved)[index]
            scalars.append((stiffness, speed, contact.depth, contact.depth_rate))
            self_contact.append(pair.kind is ContactKind.LINK_LINK)
        stiffness, impact, depth, rate = np.array(scalars).T
        slip = np.array([c.tangential_velocity_world for c in contacts])
        normal_dirs = np.array([c.normal_world for c in contacts])
        groups: list[tuple[ContactMaterial, slice | np.ndarray]]
        if not any(self_contact):
            groups = [(self.material, slice(None))]
        elif all(self_contact):
            groups = [(self.self_material, slice(None))]
        else:
            is_self = np.array(self_contact)
            groups = [(self.material, ~is_self), (self.self_material, is_self)]
        normal_forces = np.empty(n)
        friction = np.empty((n, 3))
        for pair_material, chosen in groups:
            normal_forces[chosen] = _flores_normal_force(
                stiffness[chosen],
                depth[chosen],
                rate[chosen],
                impact[chosen],
                pair_material.restitution,
                pair_material.force_exponent,
                self.impact_speed_floor,
            )
            friction[chosen] = _stribeck_friction_force(
                slip[chosen],
                normal_forces[chosen],
                pair_material,
                self.friction_regularisation_velocity,
            )
        forces = normal_forces[:, np.newaxis] * normal_dirs + friction
        generalized = generalized_contact_force(
            geometry.model, geometry.data, contacts, forces, self.world.object_joint_id
        )
        return ContactEvaluation(
            contacts=contacts,
            nearby=nearby,
            stiffness=stiffness,
            impact_speeds=impact,
            normal_forces=normal_forces,
            friction_forces=friction,
            forces_world=forces,
            generalized_force=generalized.generalized_force,
            object_force_world=generalized.object_force_world,
            object_moment_world=generalized.object_moment_world,
            memory=ContactMemory(impact_speeds, normals),
        )
