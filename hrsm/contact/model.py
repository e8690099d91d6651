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
from functools import cached_property
from types import MappingProxyType

import numpy as np
import numpy.typing as npt

from hrsm.contact.friction import FRICTION_REGULARISATION_VELOCITY, _stribeck_friction_scale
from hrsm.contact.generalized import _generalized_force_rows, link_normal_force
from hrsm.contact.geometry import (
    CONTACT_MARGIN,
    Contact,
    ContactGeometry,
    ContactKind,
    ContactPair,
    PairDistance,
    _contacts,
    _Near,
    _pair_distances,
    _record,
    _Touching,
    _touching,
)
from hrsm.contact.normal_force import IMPACT_SPEED_FLOOR, _flores_normal_force_scalar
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
    """All contact quantities of a world at one state. Immutable.

    The forces are computed when the evaluation is; :attr:`contacts`, :attr:`nearby` and
    :attr:`memory` are assembled on first access from data the evaluation owns (the
    simulator's intermediate RK4 stages read only the forces), with the same values as if
    built eagerly. The force arrays share buffers (e.g. ``forces_world`` and
    ``friction_forces`` are columns of one table) but are distinct arrays.

    Attributes:
        contacts: The touching pairs, n of them, in pair order.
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

    stiffness: np.ndarray
    impact_speeds: np.ndarray
    normal_forces: np.ndarray
    friction_forces: np.ndarray
    forces_world: np.ndarray
    generalized_force: np.ndarray
    object_force_world: np.ndarray
    object_moment_world: np.ndarray
    # what the lazy attributes are built from: the pairs of the world, the pairs within the
    # margin and the touching ones, and the impact speed of each contact
    _pairs: tuple[ContactPair, ...] = field(repr=False)
    _near: _Near | None = field(repr=False)
    _touching: _Touching | None = field(repr=False)
    _impact_speeds: list[float] = field(repr=False)

    @cached_property
    def contacts(self) -> tuple[Contact, ...]:
        """The touching pairs, n of them, in pair order."""
        return _contacts(self._touching)

    @cached_property
    def nearby(self) -> tuple[PairDistance, ...]:
        """Every pair within the contact margin (touching or not), with its distance."""
        return _pair_distances(self._pairs, self._near)

    @cached_property
    def memory(self) -> ContactMemory:
        """The memory this state leaves (commit it only for an accepted state)."""
        touching = self._touching
        if touching is None:
            return ContactMemory()
        indices = touching.indices
        return _record(
            ContactMemory,
            impact_speeds=MappingProxyType(dict(zip(indices, self._impact_speeds, strict=True))),
            # the normal is entry 5 of a contact's row (see _Touching)
            normals=MappingProxyType(
                {index: row[5] for index, row in zip(indices, touching.rows, strict=True)}
            ),
        )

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
        # per pair: Hertz stiffness of a lateral (curved) and of an end-face (flat) contact,
        # the materials, and whether the other body is the free object
        object_joint = world.object_joint_id
        self._pair_laws: list[tuple[float, float, ContactMaterial, bool]] = []
        for pair in self.geometry.pairs:
            pair_material = self_material if pair.kind is ContactKind.LINK_LINK else material
            self._pair_laws.append(
                (
                    hertz_stiffness(pair_material, pair.link_radius, pair.other_radius),
                    hertz_stiffness(pair_material, pair.link_radius, math.inf),
                    pair_material,
                    object_joint is not None and pair.other_joint_id == object_joint,
                )
            )
        self._nv = world.nv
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

        The simulator's hot path (four calls per RK4 step). The C++ work (kinematics with the
        joint Jacobians, broad phase, one exact distance per candidate) is ~10 µs; per
        touching contact, a loop on Python floats runs the detection, the force laws
        (eqs. (9)-(10), Stribeck friction) and the wrench, and two small matrix products
        give the relative velocities and τ_c of all the contacts at once
        (``benchmarks/bench_contact.py``).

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
        near = geometry._near()
        touching = _touching(geometry, near, memory.normals, self.friction_regularisation_velocity)
        if touching is None:
            return _record(
                ContactEvaluation,
                stiffness=np.zeros(0),
                impact_speeds=np.zeros(0),
                normal_forces=np.zeros(0),
                friction_forces=np.zeros((0, 3)),
                forces_world=np.zeros((0, 3)),
                generalized_force=np.zeros(self._nv),
                object_force_world=np.zeros(3),
                object_moment_world=np.zeros(3),
                _pairs=geometry.pairs,
                _near=near,
                _touching=None,
                _impact_speeds=[],
            )
        stored = memory.impact_speeds
        floor = self.impact_speed_floor
        v_eps = self.friction_regularisation_velocity
        laws = self._pair_laws
        others = touching.near.points_other  # witness points on the other bodies
        cylinder = geometry._cylinder_frames  # None for a capsule
        moving: dict[int, tuple] = {}  # frames of the moving cylinders at this state
        touches_object = any(laws[index][3] for index in touching.indices)
        if touches_object:
            cx, cy, cz = geometry.data.oMi[self.world.object_joint_id].translation.tolist()
        object_force = [0.0, 0.0, 0.0]
        object_moment = [0.0, 0.0, 0.0]
        stiffness, speeds, normal_forces, rows = [], [], [], []
        total = 0.0  # finite only if every force is
        for row, pair, depth, rate, point, normal, slip, slip_speed, _ in touching.rows:
            index = pair.index
            px, py, pz = point
            nx, ny, nz = normal
            tx, ty, tz = slip
            curved, flat, material, on_object = laws[index]
            # Hertz stiffness of a lateral or end-face contact; δ̇⁽⁻⁾ remembered from the
            # first touch, else this state's δ̇ (eq. (10))
            on_face = cylinder[index] is not None and geometry._face_contact(
                pair, others[row], moving
            )
            K = flat if on_face else curved
            speed = stored.get(index)
            if speed is None:
                speed = max(rate, floor)
            f_n = _flores_normal_force_scalar(
                K, depth, rate, speed, material.restitution, material.force_exponent, floor
            )
            scale = _stribeck_friction_scale(slip_speed, f_n, material, v_eps)
            ftx, fty, ftz = scale * tx, scale * ty, scale * tz
            fx, fy, fz = f_n * nx + ftx, f_n * ny + fty, f_n * nz + ftz
            total += fx + fy + fz
            # [F; p × F], the force on the link as a wrench about the world origin, then f_t
            rows.append(
                (fx, fy, fz, py * fz - pz * fy, pz * fx - px * fz, px * fy - py * fx, ftx, fty, ftz)
            )
            stiffness.append(K)
            speeds.append(speed)
            normal_forces.append(f_n)
            if on_object:  # −F on the object at p, moment about its centre
                rx, ry, rz = px - cx, py - cy, pz - cz
                object_force[0] -= fx
                object_force[1] -= fy
                object_force[2] -= fz
                object_moment[0] -= ry * fz - rz * fy
                object_moment[1] -= rz * fx - rx * fz
                object_moment[2] -= rx * fy - ry * fx
        table = np.array(rows)
        forces = table[:, :3]
        if not math.isfinite(total) and not np.isfinite(forces).all():
            raise InvalidParameterError(
                "forces_world", forces.shape, f"finite, shape ({len(rows)}, 3)"
            )
        scalars = np.array([stiffness, speeds, normal_forces])
        wrench = (
            np.array([object_force, object_moment])
            if touches_object
            else (np.zeros(3), np.zeros(3))
        )
        return _record(
            ContactEvaluation,
            stiffness=scalars[0],
            impact_speeds=scalars[1],
            normal_forces=scalars[2],
            friction_forces=table[:, 6:],
            forces_world=forces,
            generalized_force=_generalized_force_rows(
                geometry._jacobian, touching.relative_support, table[:, :6]
            ),
            object_force_world=wrench[0],
            object_moment_world=wrench[1],
            _pairs=geometry.pairs,
            _near=near,
            _touching=touching,
            _impact_speeds=speeds,
        )
