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

from hrsm.contact.friction import FRICTION_REGULARISATION_VELOCITY
from hrsm.contact.generalized import link_normal_force
from hrsm.contact.geometry import (
    CONTACT_MARGIN,
    NARROW_PHASE,
    Contact,
    ContactGeometry,
    ContactKind,
    ContactPair,
    NearPairs,
    PairDistance,
    contact_normal,
)
from hrsm.contact.kernel import (
    JOINT_FREE_FLYER,
    JOINT_SPHERICAL,
    LAW_COLUMNS,
    ROW_COLUMNS,
    STAGE_HAND_BACK,
    ContactParams,
    contact_forces,
    contact_step,
    contact_work,
)
from hrsm.contact.normal_force import IMPACT_SPEED_FLOOR
from hrsm.contact.stiffness import hertz_stiffness, self_contact_material
from hrsm.errors import InvalidParameterError
from hrsm.jit import as_struct
from hrsm.model.world import World
from hrsm.params import TABLE3_MATERIAL, ContactMaterial
from hrsm.validation import positive

__all__ = ["ContactEvaluation", "ContactMemory", "ContactModel"]

_NO_SPEED = -1.0  # stored_speed of a pair without memory (speeds are >= the floor > 0)


def _readonly(mapping: Mapping) -> Mapping:
    return MappingProxyType(dict(mapping))


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


def _new(cls: type, **fields: object) -> object:
    """``cls(**fields)`` for a frozen dataclass, without its per-field ``__setattr__`` calls.

    For the records the simulator builds by the thousand (four evaluations per RK4 step).
    """
    record = object.__new__(cls)
    record.__dict__.update(fields)
    return record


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

    The forces are computed when the evaluation is (by :func:`hrsm.contact.kernel.
    contact_forces`); :attr:`contacts`, :attr:`nearby` and :attr:`memory` are assembled on
    first access from the arrays the evaluation owns (the simulator's intermediate RK4 stages
    read only the forces). The force arrays are read-only views of one table.

    Attributes:
        stiffness: Hertz stiffness K of each contact in [N/m^1.5], (n,).
        impact_speeds: δ̇⁽⁻⁾ used for each contact in [m/s], (n,).
        normal_forces: f_n of each contact in [N], ≥ 0, (n,). Eqs. (9)-(10).
        friction_forces: Friction on the link in [N], world frame, (n, 3).
        forces_world: Total force on the link f_n n + f_t in [N], world frame, (n, 3); the
            other body receives the opposite at ``contact.point_world``.
        generalized_force: τ_c in the world model's joint space, (nv,).
        object_force_world: Total contact force on the free object in [N], (3,).
        object_moment_world: Moment on the object about its centre in [N m], (3,).
        max_depth: The deepest penetration of any contact in [m], 0 with none: the largest
            ``contact.depth`` floored at 0, taken from the kernel's rows when the evaluation
            is built (the simulator's every-step stop rule reads it as a plain attribute,
            without assembling :attr:`contacts`).
    """

    stiffness: np.ndarray
    impact_speeds: np.ndarray
    normal_forces: np.ndarray
    friction_forces: np.ndarray
    forces_world: np.ndarray
    generalized_force: np.ndarray
    object_force_world: np.ndarray
    object_moment_world: np.ndarray
    max_depth: float
    # what the lazy attributes are built from: the pairs of the world, the pairs within the
    # margin, the kernel's contact rows (ROW_COLUMNS) and the near row of each contact
    _pairs: tuple[ContactPair, ...] = field(repr=False)
    _near: NearPairs | None = field(repr=False)
    _rows: np.ndarray = field(repr=False)
    _contact_rows: np.ndarray = field(repr=False)

    @cached_property
    def contacts(self) -> tuple[Contact, ...]:
        """The touching pairs, n of them, in pair order."""
        near = self._near
        if near is None or not len(self._contact_rows):
            return ()
        rows, which = self._rows, self._contact_rows
        links = _frozen(near.points_link[which])
        others = _frozen(near.points_other[which])
        points = _frozen(rows[:, 2:5].copy())
        normals = _frozen(rows[:, 5:8].copy())
        slips = _frozen(rows[:, 8:11].copy())
        pairs = self._pairs
        return tuple(
            _new(
                Contact,
                pair=pairs[index],
                point_link_world=links[k],
                point_other_world=others[k],
                point_world=points[k],
                normal_world=normals[k],
                depth=depth,
                depth_rate=rate,
                tangential_velocity_world=slips[k],
                sticking=stuck > 0.5,
            )
            for k, (index, depth, rate, stuck) in enumerate(
                zip(
                    near.indices[which].tolist(),
                    rows[:, 0].tolist(),
                    rows[:, 1].tolist(),
                    rows[:, 12].tolist(),
                    strict=True,
                )
            )
        )

    @cached_property
    def nearby(self) -> tuple[PairDistance, ...]:
        """Every pair within the contact margin (touching or not), with its distance."""
        return () if self._near is None else self._near.pair_distances(self._pairs)

    @cached_property
    def memory(self) -> ContactMemory:
        """The memory this state leaves (commit it only for an accepted state)."""
        if self._near is None or not len(self._contact_rows):
            return ContactMemory()
        indices = self._near.indices[self._contact_rows].tolist()
        return _new(
            ContactMemory,
            impact_speeds=MappingProxyType(
                dict(zip(indices, self._rows[:, 14].tolist(), strict=True))
            ),
            normals=MappingProxyType(
                dict(zip(indices, map(tuple, self._rows[:, 5:8].tolist()), strict=True))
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
        narrow_phase: How the pairs within the margin are found, one of
            :data:`hrsm.contact.geometry.NARROW_PHASES` (default
            :data:`hrsm.contact.geometry.NARROW_PHASE`).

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
        narrow_phase: str = NARROW_PHASE,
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
        self.geometry = ContactGeometry(world, margin, narrow_phase=narrow_phase)
        self.world = world
        self._nv = world.nv
        self._memory = ContactMemory()
        self._tabulate(world)

    def _tabulate(self, world: World) -> None:
        """The compiled evaluation's :class:`ContactParams` and :class:`ContactWork`.

        Built once from the geometry's tables (:class:`NarrowPhaseTables`, the same arrays),
        the materials (:data:`LAW_COLUMNS`) and the model's joint and quaternion indices.
        """
        geometry = self.geometry
        pairs = geometry.pairs
        objects = world.geometry_model.geometryObjects
        object_joint = world.object_joint_id
        model = world.model
        n_pairs = len(pairs)
        laws = np.zeros((n_pairs, len(LAW_COLUMNS)))
        on_object = np.zeros(n_pairs, dtype=bool)
        face_axis = np.zeros((n_pairs, 3))
        face_centre = np.zeros((n_pairs, 3))
        face_threshold = np.full(n_pairs, math.inf)
        for pair in pairs:
            index = pair.index
            m = self.self_material if pair.kind is ContactKind.LINK_LINK else self.material
            laws[index] = (
                hertz_stiffness(m, pair.link_radius, pair.other_radius),
                hertz_stiffness(m, pair.link_radius, math.inf),
                m.restitution,
                m.force_exponent,
                m.dynamic_friction,
                m.static_friction,
                m.stribeck_velocity,
                m.stribeck_exponent,
            )
            on_object[index] = object_joint is not None and pair.other_joint_id == object_joint
            if pair.other_is_cylinder:
                # a witness point this close to an end face's plane is on the face
                face_threshold[index] = pair.other_half_length - 1e-6
                placement = objects[pair.other_geometry_id].placement  # = its oMg if fixed
                face_axis[index] = placement.rotation[:, 2]
                face_centre[index] = placement.translation
        object_pairs = np.flatnonzero(on_object).astype(np.int64)
        self._object_geometry = (
            pairs[int(object_pairs[0])].other_geometry_id if len(object_pairs) else None
        )
        tables = geometry.closed_form
        quaternions = [
            int(model.joints[i].idx_q) + (3 if kind == JOINT_FREE_FLYER else 0)
            for i, kind in enumerate(tables.kinds.tolist())
            if i > 0 and kind in (JOINT_SPHERICAL, JOINT_FREE_FLYER)
        ]
        self.params = ContactParams(
            *tables,
            idx_v=np.array(
                [0] + [int(model.joints[i].idx_v) for i in range(1, model.njoints)],
                dtype=np.int64,
            ),
            quaternions=np.array(quaternions, dtype=np.int64),
            relative_support=np.ascontiguousarray(geometry.relative_support),
            link_radius=np.array([pair.link_radius for pair in pairs]).reshape(n_pairs),
            laws=laws,
            on_object=on_object,
            object_pairs=object_pairs,
            object_geometry=-1 if self._object_geometry is None else int(self._object_geometry),
            face_threshold=face_threshold,
            impact_speed_floor=float(self.impact_speed_floor),
            regularisation_velocity=float(self.friction_regularisation_velocity),
        )
        self.work = contact_work(model.njoints, n_pairs, model.nv, face_axis, face_centre)
        self._params_struct = as_struct(self.params)
        self._work_struct = as_struct(self.work)
        self._stored_for: ContactMemory | None = None
        self._object_force = self.work.wrench[:3]
        self._q_shape = (world.nq,)
        self._v_shape = (world.nv,)
        # the compiled step needs the closed-form narrow phase (coal's: evaluate)
        self._compiled_step = geometry.narrow_phase != "coal"
        self._stage_count = 0
        self._stage_evaluation: ContactEvaluation | None = None
        self._zeros = tuple(
            _frozen(array)
            for array in (
                np.zeros(0),
                np.zeros((0, 3)),
                np.zeros(self._nv),
                np.zeros(3),
                np.zeros((0, len(ROW_COLUMNS))),
                np.zeros(0, dtype=np.int64),
            )
        )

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

    def _stored_speeds(self, memory: ContactMemory) -> np.ndarray:
        """δ̇⁽⁻⁾ of every pair by index (``_NO_SPEED`` where none), cached per memory."""
        if memory is not self._stored_for:
            stored = self.work.stored_speed  # rewritten in place: read within a call
            stored.fill(_NO_SPEED)
            speeds = memory.impact_speeds
            if speeds:
                stored[list(speeds)] = list(speeds.values())
            self._stored_for = memory
        return self.work.stored_speed

    # ---------------------------------------------------------------- evaluation
    def stage_forces(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """τ_c and the object's contact force at (q, v), read from the committed memory.

        The forces :meth:`evaluate` would give (``generalized_force``,
        ``object_force_world``), without its record or Pinocchio's data: one call of
        :func:`hrsm.contact.kernel.contact_step` for the simulator's intermediate
        RK4 stages. The states the kernel hands back (a pair for coal, a possibly degenerate
        normal, an invalid pose) go through :meth:`evaluate`, which also raises its errors.
        Leaves the geometry's data as it was (the last :meth:`evaluate`'s state).

        Args:
            q: World configuration, shape (world.nq,), float.
            v: World velocity, shape (world.nv,), float.

        Returns:
            (τ_c (nv,), object force [N] (3,)): this model's work arrays, valid until its
            next call; do not modify them.

        Raises:
            GeometryError, InvalidStateError, InvalidParameterError: as :meth:`evaluate`.
        """
        n = self._stage(q, v)
        self._stage_count = n
        if n >= 0:
            return self.work.tau, self._object_force
        # handed back: the full path (which also raises the errors)
        evaluation = self.evaluate(q, v)
        self._stage_evaluation = evaluation
        return evaluation.generalized_force, evaluation.object_force_world

    @property
    def stage_normal_forces(self) -> np.ndarray:
        """f_n in [N] of every contact of the last :meth:`stage_forces` call, (n,).

        A view of this model's work arrays (valid until its next call), for meters such
        as ``benchmarks/bench_integrators.py``.
        """
        n = self._stage_count
        if n >= 0:
            return self.work.rows[:n, 15]
        return self._stage_evaluation.normal_forces

    def _stage(self, q: np.ndarray, v: np.ndarray) -> int:
        """One :func:`~hrsm.contact.kernel.contact_step` call: n ≥ 0, < 0 handed back."""
        if not self._compiled_step or q.shape != self._q_shape or v.shape != self._v_shape:
            return STAGE_HAND_BACK
        memory = self._memory
        if memory is not self._stored_for:
            self._stored_speeds(memory)
        return contact_step(self._params_struct, self._work_struct, q, v)

    def evaluate_lean(self, q: np.ndarray, v: np.ndarray) -> ContactEvaluation:
        """:meth:`evaluate` at (q, v) from the committed memory, leaving the geometry as it was.

        The same evaluation (to round-off: the kernel's own placements and Jacobian), from
        one :func:`~hrsm.contact.kernel.contact_step` call: the simulator's
        evaluation of each accepted state. The geometry's Pinocchio data is not refreshed
        (call :meth:`evaluate` to have ``geometry.data`` at q). States the kernel hands back
        go through :meth:`evaluate`, which also raises its errors.

        Args:
            q: World configuration, shape (world.nq,), float.
            v: World velocity, shape (world.nv,), float.
        """
        n = self._stage(q, v)
        if n < 0:
            return self.evaluate(q, v)
        work = self.work
        k = int(work.near_count[0])
        if k == 0:
            return self._empty(None)
        near = NearPairs(
            work.indices[:k].copy(),
            work.distances[:k].copy(),
            work.points_link[:k].copy(),
            work.points_other[:k].copy(),
            work.normals[:k].copy(),
        )
        if n == 0:
            return self._empty(near)
        return self._evaluation(near, work.rows[:n].copy(), work.contact_rows[:n].copy())

    def evaluate(
        self, q: npt.ArrayLike, v: npt.ArrayLike, memory: ContactMemory | None = None
    ) -> ContactEvaluation:
        """All contacts, forces and the generalised force at the state (q, v).

        The full path: the C++ kinematics with the joint Jacobians (``geometry.data`` is at
        q afterwards), the narrow phase (:meth:`ContactGeometry.near_pairs`, coal for the
        pairs it hands back), then the compiled :func:`hrsm.contact.kernel.contact_forces`
        (detection, eqs. (9)-(10), Stribeck friction, τ_c and the object's wrench). The
        simulator uses :meth:`evaluate_lean` and :meth:`stage_forces`, which come here only
        for the states their single compiled call does not cover.

        Args:
            q: World configuration, shape (world.nq,).
            v: World velocity, shape (world.nv,).
            memory: The memory to read; defaults to the committed one. Not modified.

        Returns:
            The evaluation, whose ``memory`` is what this state would leave.

        Raises:
            GeometryError: q is not finite or malformed.
            InvalidStateError: v is not finite or malformed.
            InvalidParameterError: A contact force is not finite.
        """
        memory = self._memory if memory is None else memory
        geometry = self.geometry
        geometry.update(q, v)
        near = geometry.near_pairs()
        if near is None:
            return self._empty(near)
        k = len(near.indices)
        work = self.work
        if self._object_geometry is not None and self.params.on_object[near.indices].any():
            placement = geometry.geometry_data.oMg[self._object_geometry]
            object_pairs = self.params.object_pairs
            work.face_axis[object_pairs] = placement.rotation[:, 2]
            work.face_centre[object_pairs] = placement.translation
            work.object_centre[:] = geometry.data.oMi[self.world.object_joint_id].translation
        work.indices[:k] = near.indices
        work.distances[:k] = near.distances
        work.points_link[:k] = near.points_link
        work.points_other[:k] = near.points_other
        work.normals[:k] = near.normals
        work.fixed[:k] = False
        self._stored_speeds(memory)
        for _ in range(2):
            n = contact_forces(
                self._params_struct,
                self._work_struct,
                k,
                geometry.jacobian_world,
                geometry.velocity,
            )
            if n >= 0:
                break
            # a possibly degenerate normal: contact_normal decides, then the kernel again
            for r in np.flatnonzero(work.needs_normal[:k]).tolist():
                index = int(near.indices[r])
                found = PairDistance(
                    geometry.pairs[index],
                    float(near.distances[r]),
                    near.points_link[r],
                    near.points_other[r],
                    near.normals[r],
                )
                work.normals[r] = contact_normal(geometry, found, memory.normals.get(index))
                work.fixed[r] = True
        if n == 0:
            return self._empty(near)
        return self._evaluation(near, work.rows[:n].copy(), work.contact_rows[:n].copy())

    def _evaluation(
        self, near: NearPairs, rows: np.ndarray, contact_rows: np.ndarray
    ) -> ContactEvaluation:
        """The record of n ≥ 1 contacts: the kernel's rows (n, 22), τ_c and wrench (copied).

        Raises:
            InvalidParameterError: A contact force is not finite.
        """
        table = _frozen(rows)
        forces = table[:, 16:19]
        tau = self.work.tau
        if not math.isfinite(tau @ tau):  # a non-finite force reaches τ_c through its link
            raise InvalidParameterError("forces_world", forces.tolist(), "finite forces [N]")
        touches_object = self._object_geometry is not None and bool(
            self.params.on_object[near.indices[contact_rows]].any()
        )
        return _new(
            ContactEvaluation,
            stiffness=table[:, 13],
            impact_speeds=table[:, 14],
            normal_forces=table[:, 15],
            friction_forces=table[:, 19:22],
            forces_world=forces,
            generalized_force=tau.copy(),
            object_force_world=self.work.wrench[:3].copy() if touches_object else self._zeros[3],
            object_moment_world=self.work.wrench[3:].copy() if touches_object else self._zeros[3],
            max_depth=max(float(table[:, 0].max()), 0.0),
            _pairs=self.geometry.pairs,
            _near=near,
            _rows=table,
            _contact_rows=contact_rows,
        )

    def _empty(self, near: NearPairs | None) -> ContactEvaluation:
        """The evaluation of a state where nothing touches (shared read-only zeros)."""
        zeros = self._zeros
        return _new(
            ContactEvaluation,
            stiffness=zeros[0],
            impact_speeds=zeros[0],
            normal_forces=zeros[0],
            friction_forces=zeros[1],
            forces_world=zeros[1],
            generalized_force=zeros[2],
            object_force_world=zeros[3],
            object_moment_world=zeros[3],
            max_depth=0.0,
            _pairs=self.geometry.pairs,
            _near=near,
            _rows=zeros[4],
            _contact_rows=zeros[5],
        )
