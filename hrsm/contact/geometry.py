"""Distance queries and contact detection for the world's capsules and cylinders (paper §3.2).

One :class:`ContactGeometry` owns a Pinocchio data and geometry data for a
:class:`hrsm.model.World`. Per evaluation it

1. runs the forward kinematics with the joint Jacobians (``pin.computeJointJacobians``: the
   placements and the world-frame Jacobian ``data.J`` in one C++ pass) and updates the
   geometry placements;
2. finds the pairs within the contact margin (:data:`NARROW_PHASE`): by default with the
   compiled closed form of eq. (8) on every pair whose bounding spheres are close
   (:func:`hrsm.contact.kernel.narrow_phase`), handing to coal the pairs it does not
   cover; with ``narrow_phase="coal"``, a coal broad phase (the naive all-pairs AABB
   manager, AABBs inflated by the margin) then coal's exact distance of each candidate;
3. coal's signed distances and witness points (``pin.computeDistance``: analytic
   capsule-capsule, GJK/EPA for capsule-cylinder with tolerances tightened to
   :data:`DISTANCE_TOLERANCE`) are read back as Python floats;
4. turns the touching pairs (signed distance < 0) into contacts: J (m ∘ v) gives the
   relative spatial velocity of the two bodies of a contact (J the world-frame Jacobian of
   every dof, m the pair's relative support: +1 on the dofs moving the link only, −1 on
   those moving the other body only), so no per-contact Jacobian is formed. The simulator's
   path does this in the compiled :func:`hrsm.contact.kernel.contact_forces`.

What coal 3 returns when the shapes overlap (with ``enable_signed_distance``): a negative
distance equal to minus the penetration depth, witness points that are the deepest point of
each shape inside the other (``point_1 − point_2 = distance · normal``), the normal pointing
from the first shape to the second. Capsule-capsule is analytic (exact) but its normal is
zero when the two axes intersect; capsule-cylinder goes through EPA, whose normal is an
arbitrary one of several minimal directions when the axes intersect (e.g. a link threaded
coaxially through a cylinder). :func:`contact_normal` replaces both by a well-defined normal.
A NaN placement makes coal report distance 0 with NaN witness points, so non-finite poses
are rejected up front (:class:`hrsm.errors.GeometryError`).

Conventions:
    * The normal points from the other body into the link: it is the direction the other
      body pushes the link. For a link-link pair the "link" is the lower-numbered one.
    * The contact force acts on both bodies at the same world point, the midpoint of the two
      witness points (:attr:`Contact.point_world`).
    * δ̇ > 0 while the bodies approach; v_t is the velocity of the link relative to the other
      body at the contact point, projected on the tangent plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import NamedTuple

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.contact import kernel
from hrsm.errors import GeometryError, InvalidParameterError, InvalidStateError
from hrsm.geometry import closest_points_segments, cross
from hrsm.jit import as_struct
from hrsm.model.world import World
from hrsm.validation import positive

__all__ = [
    "AXIS_DEGENERACY_TOLERANCE",
    "CONTACT_MARGIN",
    "DISTANCE_TOLERANCE",
    "NARROW_PHASE",
    "NARROW_PHASES",
    "Contact",
    "ContactGeometry",
    "ContactKind",
    "ContactPair",
    "NearPairs",
    "PairDistance",
    "contact_normal",
]

#: Pairs closer than this are read back from coal, in [m]. Chosen 5 mm: near-contacts are
#: reported (for step-size control and diagnostics) while the broad phase keeps the candidate
#: set to a handful of pairs.
CONTACT_MARGIN = 5e-3
#: GJK and EPA tolerance of coal's distance queries, in [m]. coal's default 1e-6 gives errors
#: up to 1e-6 m on capsule-cylinder pairs; 1e-9 makes them agree with the closed form to
#: 1e-9 m.
DISTANCE_TOLERANCE = 1e-9
#: How :meth:`ContactGeometry.near_pairs` finds the pairs within the margin:
#:
#: * ``"coal"``: coal's broad phase, then coal's exact distance of each candidate (analytic
#:   for capsule-capsule, GJK/EPA for capsule-cylinder): the reference;
#: * ``"closed_form_capsules"``: the compiled closed form of eq. (8) for capsule-capsule
#:   pairs (:func:`hrsm.contact.kernel.narrow_phase`, bounding spheres instead of the
#:   broad phase), coal for every capsule-cylinder pair;
#: * ``"closed_form"``: the closed form also for a capsule against a cylinder's side (the
#:   whole capsule between the planes of its end faces); coal for the rest (near an end
#:   face or rim) and for intersecting axes.
NARROW_PHASES = ("coal", "closed_form_capsules", "closed_form")
#: The default narrow phase. Chosen ``"closed_form"``: exact for side contacts, where coal's
#: EPA reports capsule-cylinder depths ~2.5e-11 m too deep at DISTANCE_TOLERANCE (forces off
#: by ~4e-8 of their size), and it skips coal's broad phase and the read-back of its
#: results, the largest cost of an evaluation. Capsule pairs agree with coal to rounding.
NARROW_PHASE = "closed_form"
#: Axis segments closer than this, in [m], are "intersecting": the contact normal is then
#: undefined (coal returns a zero or arbitrary normal) and :func:`contact_normal` falls back.
AXIS_DEGENERACY_TOLERANCE = 1e-6


class ContactKind(StrEnum):
    """What a link touches: a fixed obstacle, the free object, or another link."""

    LINK_OBSTACLE = "link_obstacle"
    LINK_OBJECT = "link_object"
    LINK_LINK = "link_link"


@dataclass(frozen=True)
class ContactPair:
    """One collision pair of the world, with what the contact laws need to know about it.

    Attributes:
        index: Index in ``world.geometry_model.collisionPairs``.
        kind: Link-obstacle, link-object or link-link.
        link: The link (1-based, the paper's numbering); the first object of the pair.
        other: Name of the other body: the cylinder's name, or ``"link_j"``.
        other_link: The other link's number for a link-link pair, else None.
        link_geometry_id: Geometry-object index of the link's capsule.
        other_geometry_id: Geometry-object index of the other body.
        link_joint_id: Pinocchio joint carrying the link.
        other_joint_id: Pinocchio joint carrying the other body (0, the universe, for a fixed
            obstacle).
        link_radius: Capsule radius of the link in [m].
        link_half_length: Half the length of the link's capsule axis in [m].
        other_radius: Radius of the other capsule or cylinder in [m].
        other_half_length: Half the axis length of the other body in [m].
        other_is_cylinder: True for a cylinder (flat end faces), False for a capsule.
    """

    index: int
    kind: ContactKind
    link: int
    other: str
    other_link: int | None
    link_geometry_id: int
    other_geometry_id: int
    link_joint_id: int
    other_joint_id: int
    link_radius: float
    link_half_length: float
    other_radius: float
    other_half_length: float
    other_is_cylinder: bool


@dataclass(frozen=True)
class PairDistance:
    """The signed distance of a pair within the contact margin, as coal reports it.

    Attributes:
        pair: The pair.
        distance: Signed distance in [m], negative when penetrating.
        point_link_world: Witness point on the link's surface in [m], world frame, (3,).
        point_other_world: Witness point on the other body's surface in [m], (3,).
        normal_world: coal's normal turned to point from the other body into the link, (3,).
            Unit, except where the axes intersect (zero): :func:`contact_normal` repairs it.
    """

    pair: ContactPair
    distance: float
    point_link_world: np.ndarray
    point_other_world: np.ndarray
    normal_world: np.ndarray


@dataclass(frozen=True)
class Contact:
    """A touching pair: the contact's geometry and kinematics at one state.

    Attributes:
        pair: The pair (kind, link, other body).
        point_link_world: Deepest point of the link inside the other body in [m], (3,).
        point_other_world: Deepest point of the other body inside the link in [m], (3,).
        point_world: Where the contact force acts on both bodies: the midpoint of the two
            witness points, in [m], (3,).
        normal_world: Unit normal from the other body into the link, (3,).
        depth: Penetration depth δ ≥ 0 in [m] (eq. (8): r_A + r_B − l_AB for capsules).
        depth_rate: δ̇ in [m/s], positive while the bodies approach.
        tangential_velocity_world: Slip velocity v_t of the link relative to the other body
            at ``point_world`` in [m/s], orthogonal to the normal, (3,).
        sticking: True when |v_t| is below the sticking threshold (static contact), False
            when sliding (dynamic contact).
    """

    pair: ContactPair
    point_link_world: np.ndarray
    point_other_world: np.ndarray
    point_world: np.ndarray
    normal_world: np.ndarray
    depth: float
    depth_rate: float
    tangential_velocity_world: np.ndarray
    sticking: bool

    @property
    def kind(self) -> ContactKind:
        """Link-obstacle, link-object or link-link."""
        return self.pair.kind

    @property
    def link(self) -> int:
        """The link (1-based)."""
        return self.pair.link

    @property
    def other(self) -> str:
        """Name of the other body."""
        return self.pair.other


def _record(cls: type, **fields: object) -> object:
    """An instance of the frozen dataclass ``cls`` with ``fields`` (all of them).

    What ``cls(**fields)`` builds, without its per-field ``object.__setattr__`` calls: for the
    records built by the thousand in the simulator's hot path.
    """
    record = object.__new__(cls)
    record.__dict__.update(fields)
    return record


def _all_finite(array: np.ndarray) -> bool:
    """``np.isfinite(array).all()``, a dot product first (a finite Σ x² has no NaN or inf)."""
    flat = array if array.ndim == 1 else array.reshape(-1)
    return math.isfinite(flat @ flat) or bool(np.isfinite(flat).all())


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class _Near(NamedTuple):
    """The pairs within the margin, k ≥ 1 of them, in pair order, on Python floats (internal).

    Attributes:
        indices: Their indices in ``geometry_model.collisionPairs``, length k.
        distances: Signed distances in [m], length k.
        points_link: Witness points [x, y, z] on the links in [m], world frame, length k.
        points_other: Witness points on the other bodies in [m], length k.
        normals: coal's normals turned to point into the link (zero where coal's is not
            finite), length k.
        touching: The rows with a negative distance, in order.
    """

    indices: list[int]
    distances: list[float]
    points_link: list[list[float]]
    points_other: list[list[float]]
    normals: list[tuple[float, float, float]]
    touching: list[int]


class NearPairs(NamedTuple):
    """The pairs within the contact margin at one state, k ≥ 1 of them, as arrays.

    Attributes:
        indices: Their indices in ``geometry_model.collisionPairs``, in order, (k,) int.
        distances: Signed distances in [m], negative when penetrating, (k,).
        points_link: Witness points on the links in [m], world frame, (k, 3).
        points_other: Witness points on the other bodies in [m], (k, 3).
        normals: coal's normals turned to point from the other body into the link (zero
            where coal's is not finite), (k, 3).
    """

    indices: np.ndarray
    distances: np.ndarray
    points_link: np.ndarray
    points_other: np.ndarray
    normals: np.ndarray

    def pair_distances(self, pairs: tuple[ContactPair, ...]) -> tuple[PairDistance, ...]:
        """One :class:`PairDistance` per row (read-only views of copies of the arrays)."""
        links, others, normals = (
            _frozen(self.points_link.copy()),
            _frozen(self.points_other.copy()),
            _frozen(self.normals.copy()),
        )
        return tuple(
            _record(
                PairDistance,
                pair=pairs[index],
                distance=distance,
                point_link_world=links[k],
                point_other_world=others[k],
                normal_world=normals[k],
            )
            for k, (index, distance) in enumerate(
                zip(self.indices.tolist(), self.distances.tolist(), strict=True)
            )
        )


class ContactGeometry:
    """Distance queries on one world: the compiled closed form of eq. (8), or coal's.

    The object owns its own Pinocchio ``data`` and ``geometry_data`` (so evaluating contacts
    never disturbs the world's), kept fresh by :meth:`update`.

    Args:
        world: The world (arm, obstacles, optional free object) and its collision pairs.
        margin: Pairs with a signed distance below this are reported by :meth:`nearby_pairs`,
            in [m], > 0.
        tolerance: GJK/EPA tolerance of the distance queries in [m], > 0.
        narrow_phase: How :meth:`near_pairs` finds the pairs within the margin, one of
            :data:`NARROW_PHASES` (default :data:`NARROW_PHASE`).

    Attributes:
        world: The world.
        model: ``world.model``.
        data: This object's Pinocchio data (placements ``oMi`` and world-frame joint
            Jacobians ``J`` fresh after :meth:`update`).
        geometry_model: ``world.geometry_model``.
        geometry_data: This object's geometry data.
        margin: The contact margin in [m].
        pairs: Every collision pair, by index in ``geometry_model.collisionPairs``.
    """

    def __init__(
        self,
        world: World,
        margin: float = CONTACT_MARGIN,
        tolerance: float = DISTANCE_TOLERANCE,
        narrow_phase: str = NARROW_PHASE,
    ) -> None:
        if not isinstance(world, World):
            raise InvalidParameterError("world", type(world).__name__, "an hrsm.model.World")
        if narrow_phase not in NARROW_PHASES:
            raise InvalidParameterError("narrow_phase", narrow_phase, f"one of {NARROW_PHASES}")
        self.narrow_phase = narrow_phase
        self.world = world
        self.margin = positive("margin", margin)
        self.tolerance = positive("tolerance", tolerance)
        self.model = world.model
        self.data = world.model.createData()
        self.geometry_model = world.geometry_model
        self.geometry_data = pin.GeometryData(world.geometry_model)
        for request in self.geometry_data.collisionRequests:
            # inflates the broad phase's boxes: pairs closer than the margin overlap
            request.security_margin = self.margin
        for request in self.geometry_data.distanceRequests:
            request.gjk_tolerance = self.tolerance
            request.epa_tolerance = self.tolerance
            request.enable_signed_distance = True
        self.pairs = tuple(self._describe_pairs())
        self._broad_phase = pin.BroadPhaseManager_NaiveCollisionManager(
            self.model, self.geometry_model, self.geometry_data
        )
        self._callback = pin.CollisionCallBackCollect(self.geometry_model, self.geometry_data)
        self._found = self._callback.pair_indexes  # a live view of the callback's vector
        self._v: np.ndarray | None = None
        self._jacobian = self.data.J.reshape(6, self.model.nv)  # (6,) when nv = 1
        self._q_shape = (self.model.nq,)
        self._v_shape = (self.model.nv,)
        self._tabulate_pairs()
        self._q: np.ndarray | None = None
        self._tabulate_closed_form()

    def _tabulate_closed_form(self) -> None:
        """The compiled narrow phase's :class:`~hrsm.contact.kernel.NarrowPhaseTables`.

        Built for every narrow phase (the contact model's compiled step reads them too); a
        joint the compiled kinematics do not cover is refused unless the narrow phase is
        coal's (then its kind is ``JOINT_UNSUPPORTED`` and the compiled step is not used).
        """
        model, objects = self.model, self.geometry_model.geometryObjects
        kinds = {
            "JointModelRX": kernel.JOINT_RX,
            "JointModelRY": kernel.JOINT_RY,
            "JointModelRZ": kernel.JOINT_RZ,
            "JointModelSpherical": kernel.JOINT_SPHERICAL,
            "JointModelFreeFlyer": kernel.JOINT_FREE_FLYER,
        }
        names = [model.joints[i].shortname() for i in range(1, model.njoints)]
        unknown = sorted(set(names) - set(kinds))
        if unknown and self.narrow_phase != "coal":
            raise InvalidParameterError(
                "narrow_phase", self.narrow_phase, f"'coal' for a model with joints {unknown}"
            )
        pairs = self.pairs
        pair_cylinder = np.array([p.other_is_cylinder for p in pairs], dtype=bool)
        self.closed_form = kernel.NarrowPhaseTables(
            parents=np.array(model.parents, dtype=np.int64),
            kinds=np.array(
                [0] + [kinds.get(name, kernel.JOINT_UNSUPPORTED) for name in names],
                dtype=np.int64,
            ),
            idx_q=np.array(
                [0] + [model.joints[i].idx_q for i in range(1, model.njoints)], dtype=np.int64
            ),
            joint_rotation=np.array([m.rotation for m in model.jointPlacements]),
            joint_translation=np.array([m.translation for m in model.jointPlacements]),
            geometry_joint=np.array([o.parentJoint for o in objects], dtype=np.int64),
            axis_local=np.array([o.placement.rotation[:, 2] for o in objects]),
            centre_local=np.array([o.placement.translation for o in objects]),
            half_lengths=np.array([float(o.geometry.halfLength) for o in objects]),
            pair_geometries=np.array(
                [(p.link_geometry_id, p.other_geometry_id) for p in pairs], dtype=np.int64
            ).reshape(-1, 2),
            pair_radii=np.array([(p.link_radius, p.other_radius) for p in pairs]).reshape(-1, 2),
            pair_cylinder=pair_cylinder,
            pair_coal=(
                pair_cylinder.copy()
                if self.narrow_phase == "closed_form_capsules"
                else np.zeros(len(pairs), dtype=bool)
            ),
            margin=float(self.margin),
        )
        self._near_work = kernel.narrow_phase_work(model.njoints, len(pairs))
        if self.narrow_phase != "coal":
            self._closed_form_struct = as_struct(self.closed_form)
            self._near_work_struct = as_struct(self._near_work)

    def _tabulate_pairs(self) -> None:
        """Per-pair constants, looked up by pair index in the queries."""
        model = self.model
        # support[j, k] = 1 when dof k moves joint j's body (row 0: the universe, all zero)
        support = np.zeros((model.njoints, model.nv))
        for joint in range(1, model.njoints):
            for ancestor in model.supports[joint]:
                if ancestor > 0:
                    start = model.idx_vs[ancestor]
                    support[joint, start : start + model.nvs[ancestor]] = 1.0
        self._support = _frozen(support)
        pairs = self.pairs
        link_joints = np.array([p.link_joint_id for p in pairs], dtype=int)
        other_joints = np.array([p.other_joint_id for p in pairs], dtype=int)
        self._relative_support = _frozen(support[link_joints] - support[other_joints])

    def _describe_pairs(self) -> list[ContactPair]:
        world = self.world
        objects = self.geometry_model.geometryObjects
        kinds: dict[int, ContactKind] = {}
        for kind, indices in (
            (ContactKind.LINK_OBSTACLE, world.pairs.link_obstacle),
            (ContactKind.LINK_OBJECT, world.pairs.link_object),
            (ContactKind.LINK_LINK, world.pairs.link_link),
        ):
            for index in indices:
                kinds[int(index)] = kind
        link_of_geometry = {gid: j + 1 for j, gid in enumerate(world.link_geometry_ids)}
        pairs = []
        for index, collision_pair in enumerate(self.geometry_model.collisionPairs):
            first, second = int(collision_pair.first), int(collision_pair.second)
            if first not in link_of_geometry:
                first, second = second, first
            if first not in link_of_geometry or index not in kinds:
                raise InvalidParameterError(
                    f"collisionPairs[{index}]", (first, second), "a pair with a link capsule"
                )
            link_object, other_object = objects[first], objects[second]
            link_shape, other_shape = link_object.geometry, other_object.geometry
            if not isinstance(link_shape, coal.Capsule) or not isinstance(
                other_shape, coal.Capsule | coal.Cylinder
            ):
                raise InvalidParameterError(
                    f"collisionPairs[{index}]",
                    (type(link_shape).__name__, type(other_shape).__name__),
                    "a capsule against a capsule or a cylinder",
                )
            other_link = link_of_geometry.get(second)
            pairs.append(
                ContactPair(
                    index=index,
                    kind=kinds[index],
                    link=link_of_geometry[first],
                    other=f"link_{other_link}" if other_link is not None else other_object.name,
                    other_link=other_link,
                    link_geometry_id=first,
                    other_geometry_id=second,
                    link_joint_id=int(link_object.parentJoint),
                    other_joint_id=int(other_object.parentJoint),
                    link_radius=float(link_shape.radius),
                    link_half_length=float(link_shape.halfLength),
                    other_radius=float(other_shape.radius),
                    other_half_length=float(other_shape.halfLength),
                    other_is_cylinder=isinstance(other_shape, coal.Cylinder),
                )
            )
        return pairs

    @property
    def jacobian_world(self) -> np.ndarray:
        """World-frame Jacobian of every dof, ``data.J``, (6, nv), at the last update.

        The linear part is the velocity of the point at the world origin.
        """
        return self._jacobian

    @property
    def relative_support(self) -> np.ndarray:
        """The relative support m = s_link − s_other of every pair, (n_pairs, nv), read-only.

        s_j is the 0/1 support of joint j's body over the dofs: J (m ∘ v) is the relative
        spatial velocity of a pair's two bodies and (J ∘ m)ᵀ = J_linkᵀ − J_otherᵀ.
        """
        return self._relative_support

    @property
    def velocity(self) -> np.ndarray | None:
        """The velocity given to the last :meth:`update` (a copy), or None."""
        return self._v

    # ---------------------------------------------------------------- state
    def check_configuration(self, q: npt.ArrayLike) -> np.ndarray:
        """Return q as a float array, or raise :class:`GeometryError` (shape, NaN, quaternion)."""
        q = np.asarray(q, dtype=float)
        if q.shape != self._q_shape:
            raise GeometryError("q", q.shape, f"shape ({self.model.nq},)")
        if not _all_finite(q):
            raise GeometryError("q", q.tolist(), "a finite pose")
        if not pin.isNormalized(self.model, q, 1e-6):
            raise GeometryError("q", q.tolist(), "unit quaternions (base, object)")
        return q

    def update(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> None:
        """Forward kinematics, joint Jacobians and geometry placements at q (and keep v).

        Args:
            q: World configuration, shape (world.nq,).
            v: World velocity, shape (world.nv,); needed by :func:`detect_contacts` and
                :meth:`point_velocity_world`, which read a copy kept here.

        Raises:
            GeometryError: q is malformed or not finite.
            InvalidStateError: v is malformed or not finite.
        """
        q = np.asarray(q, dtype=float)
        if v is not None:
            v = np.array(v, dtype=float)  # a copy: later queries see this state's velocity
        # one test for the usual case (a finite Σ x² has no NaN or inf), then the precise
        # checks, in order, to name what is wrong
        if not (
            q.shape == self._q_shape
            and (v is None or v.shape == self._v_shape)
            and math.isfinite(q @ q + (0.0 if v is None else v @ v))
            and pin.isNormalized(self.model, q, 1e-6)
        ):
            q = self.check_configuration(q)
            if v is not None and (v.shape != self._v_shape or not _all_finite(v)):
                raise InvalidStateError("v", v.tolist(), f"finite, shape ({self.model.nv},)")
        self._v = v
        self._q = q
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model, self.geometry_data)
        # a view of data.J, refreshed with the data (reshaped: eigenpy gives (6,) for nv = 1)
        self._jacobian = self.data.J.reshape(6, self.model.nv)

    # ---------------------------------------------------------------- queries
    def _candidates(self) -> list[int]:
        self._broad_phase.update(False)
        self._callback.init()
        pin.computeCollisions(self._broad_phase, self._callback)
        found = self._found  # indexing beats converting the whole vector
        return sorted([found[k] for k in range(len(found))])

    def candidate_pair_indices(self) -> np.ndarray:
        """Pairs whose margin-inflated bounding boxes overlap (coal broad phase, in C++).

        Assumes :meth:`update` was called. A superset of the pairs closer than the margin.

        Returns:
            Indices into ``geometry_model.collisionPairs``, sorted, shape (n_candidates,).
        """
        return np.asarray(self._candidates(), dtype=int)

    def _read(self, index: int, result: coal.DistanceResult) -> PairDistance:
        return _pair_distances(self.pairs, self._stack([index], [result.min_distance], [result]))[0]

    def _stack(
        self, indices: list[int], distances: list[float], results: list[coal.DistanceResult]
    ) -> _Near:
        """Read coal's results back into Python floats; reject non-finite witness points.

        ``.tolist()`` of each small array: twice as fast as one ``np.array`` of
        them all (the arrays of the records are built from these lists when asked for).
        """
        links, others, normals = [], [], []
        total = sum(distances)  # finite only if every distance and point is
        for result in results:
            a = result.getNearestPoint1().tolist()
            b = result.getNearestPoint2().tolist()
            nx, ny, nz = result.normal.tolist()  # coal's normal points into the other body
            total += a[0] + a[1] + a[2] + b[0] + b[1] + b[2]
            links.append(a)
            others.append(b)
            normals.append((-nx, -ny, -nz) if math.isfinite(nx + ny + nz) else (0.0, 0.0, 0.0))
        if not math.isfinite(total):
            for index, distance, a, b in zip(indices, distances, links, others, strict=True):
                if not (math.isfinite(distance) and np.isfinite(a + b).all()):
                    pair = self.pairs[index]
                    raise GeometryError(
                        f"distance of pair {index} (link {pair.link} / {pair.other})",
                        (distance, a, b),
                        "finite witness points (is the pose finite?)",
                    )
        touching = [k for k, distance in enumerate(distances) if distance < 0.0]
        return _Near(indices, distances, links, others, normals, touching)

    def _near(self) -> _Near | None:
        """The pairs within the margin at the last update, or None (internal)."""
        return self._coal_near(self._candidates())

    def _coal_near(self, candidates: list[int]) -> _Near | None:
        """Coal's exact distances of ``candidates`` (pair indices): those within the margin."""
        geometry_model, geometry_data, margin = self.geometry_model, self.geometry_data, self.margin
        compute = pin.computeDistance
        indices: list[int] = []
        distances: list[float] = []
        results: list[coal.DistanceResult] = []
        for index in candidates:
            result = compute(geometry_model, geometry_data, index)
            distance = result.min_distance
            if not distance >= margin:  # also catches NaN
                indices.append(index)
                distances.append(distance)
                results.append(result)
        if not indices:
            return None
        return self._stack(indices, distances, results)

    def near_pairs(self) -> NearPairs | None:
        """The pairs within the margin at the last :meth:`update`, as arrays, or None.

        Raises:
            GeometryError: coal returned a non-finite distance or witness points.
        """
        if self.narrow_phase != "coal":
            return self._near_closed_form()
        return _arrays(self._near())

    def _near_closed_form(self) -> NearPairs | None:
        """:meth:`near_pairs` by the compiled closed form, coal for the pairs handed back.

        The placements are the compiled kinematics' (:func:`hrsm.contact.kernel.placements`),
        not ``data.oMi``: reading Pinocchio's SE3 placements into arrays from Python costs
        more than computing them (:mod:`hrsm.contact.kernel`).
        """
        if self._q is None:
            raise InvalidStateError("q", None, "a configuration: call update(q) first")
        kernel.placements(self._closed_form_struct, self._near_work_struct, self._q)
        k, h = kernel.narrow_phase(self._closed_form_struct, self._near_work_struct)
        indices, distances, links, others, normals, hand_back = self._near_work[2:]
        near = NearPairs(
            indices[:k].copy(),
            distances[:k].copy(),
            links[:k].copy(),
            others[:k].copy(),
            normals[:k].copy(),
        )
        if h:
            coal_near = _arrays(self._coal_near(hand_back[:h].tolist()))
            if coal_near is not None:
                near = _merge(near, coal_near)
        return near if len(near.indices) else None

    def pair_distance(self, index: int) -> PairDistance:
        """Exact signed distance of one pair (coal), at the placements of the last update.

        Args:
            index: Index of the pair in ``geometry_model.collisionPairs``.

        Raises:
            GeometryError: coal returned non-finite witness points.
        """
        index = int(index)
        if not 0 <= index < len(self.pairs):
            raise InvalidParameterError("index", index, f"a pair index in 0..{len(self.pairs) - 1}")
        return self._read(
            index, pin.computeDistance(self.geometry_model, self.geometry_data, index)
        )

    def nearby_pairs(self) -> tuple[PairDistance, ...]:
        """Every pair whose signed distance is below the margin, at the last update.

        Only the broad-phase candidates are queried exactly, not every pair.

        Raises:
            GeometryError: coal returned a non-finite distance or witness points.
        """
        near = self._near()
        return () if near is None else _pair_distances(self.pairs, near)

    def all_distances(self) -> np.ndarray:
        """Signed distance of every pair in [m], shape (n_pairs,), at the last update.

        The slow reference: ``pin.computeDistances`` on all pairs, then a Python read-back.
        """
        pin.computeDistances(self.geometry_model, self.geometry_data)
        return np.array([result.min_distance for result in self.geometry_data.distanceResults])

    # ---------------------------------------------------------------- placements
    def segment_world(self, geometry_id: int) -> np.ndarray:
        """Axis segment of a capsule or cylinder in [m], world frame, shape (2, 3).

        Row 0 is the end at local −z, row 1 the end at +z (for link j: joint j, joint j+1).
        """
        placement = self.geometry_data.oMg[geometry_id]
        half_length = float(self.geometry_model.geometryObjects[geometry_id].geometry.halfLength)
        axis = placement.rotation[:, 2] * half_length
        centre = placement.translation
        return np.array([centre - axis, centre + axis])

    def capsule_segments_world(self) -> np.ndarray:
        """Axis segments A1A2 of all link capsules in [m], shape (n_links, 2, 3)."""
        return np.array([self.segment_world(gid) for gid in self.world.link_geometry_ids])

    def _require_velocity(self) -> np.ndarray:
        if self._v is None:
            raise InvalidStateError(
                "v", None, "velocities: call ContactGeometry.update(q, v) before velocity queries"
            )
        return self._v

    def point_velocity_world(self, joint_id: int, point_world: npt.ArrayLike) -> np.ndarray:
        """Velocity in [m/s] of the point of joint ``joint_id``'s body at ``point_world``.

        From the body's spatial velocity in the world frame, J (s ∘ v) with s the 0/1
        support of the joint over the dofs, moved to the point; zero for the universe.

        Raises:
            InvalidStateError: The last :meth:`update` had no velocity.
        """
        v = self._require_velocity()
        if joint_id == 0:
            return np.zeros(3)
        twist = self._jacobian @ (self._support[joint_id] * v)  # [linear at origin; angular]
        return twist[:3] + cross(twist[3:], np.asarray(point_world))

    def cylinder_face_contact(self, pair: ContactPair, point_other_world: np.ndarray) -> bool:
        """True when the witness point on a cylinder lies on (or at the rim of) an end face."""
        if not pair.other_is_cylinder:
            return False
        local = self.geometry_data.oMg[pair.other_geometry_id].actInv(point_other_world)
        return bool(abs(local[2]) >= pair.other_half_length - 1e-6)


def contact_normal(
    geometry: ContactGeometry,
    found: PairDistance,
    previous_normal: npt.ArrayLike | None = None,
) -> np.ndarray:
    """A well-defined unit normal (from the other body into the link) for a touching pair.

    coal's normal is used unless the axes of the two bodies intersect (deep penetration, or
    a capsule inside a cylinder along its axis), where it is zero or arbitrary. Then the
    normal is, in order of preference, the previous normal of this pair, coal's normal, or a
    fixed direction, each projected perpendicular to the link's axis; the fixed direction is
    the world axis least aligned with the link's axis.

    Args:
        geometry: The geometry, updated at the current state.
        found: The pair's distance query.
        previous_normal: The pair's normal at the last committed state, (3,), or None.

    Returns:
        A unit normal, shape (3,).
    """
    normal = found.normal_world
    norm = math.sqrt(float(normal @ normal))
    pair = found.pair
    degenerate = abs(norm - 1.0) > 1e-6
    if not degenerate and -found.distance > pair.link_radius:
        # the link's axis is inside the other body: check whether the axes intersect
        link_segment = geometry.segment_world(pair.link_geometry_id)
        other_segment = geometry.segment_world(pair.other_geometry_id)
        closest = closest_points_segments(
            link_segment[0], link_segment[1], other_segment[0], other_segment[1]
        )
        degenerate = bool(closest.distance[0] < AXIS_DEGENERACY_TOLERANCE)
    if not degenerate:
        return normal / norm
    link_axis = geometry.geometry_data.oMg[pair.link_geometry_id].rotation[:, 2]
    candidates = [] if previous_normal is None else [np.asarray(previous_normal, dtype=float)]
    candidates.append(normal)
    candidates.append(np.eye(3)[int(np.argmin(np.abs(link_axis)))])
    for candidate in candidates:
        perpendicular = candidate - float(candidate @ link_axis) * link_axis
        length = math.sqrt(float(perpendicular @ perpendicular))
        if math.isfinite(length) and length > 1e-6:
            return perpendicular / length
    raise GeometryError("link axis", link_axis.tolist(), "a unit vector")  # pragma: no cover


def _arrays(near: _Near | None) -> NearPairs | None:
    """:class:`_Near` lists as :class:`NearPairs` arrays."""
    if near is None:
        return None
    points = np.array((near.points_link, near.points_other, near.normals))
    return NearPairs(
        np.array(near.indices), np.array(near.distances), points[0], points[1], points[2]
    )


def _merge(a: NearPairs, b: NearPairs) -> NearPairs:
    """The rows of two :class:`NearPairs` in pair order."""
    order = np.argsort(np.concatenate((a.indices, b.indices)), kind="stable")
    return NearPairs(
        *(np.concatenate((x, y))[order] for x, y in zip(a, b, strict=True))  # type: ignore[arg-type]
    )


def _pair_distances(pairs: tuple[ContactPair, ...], near: _Near | None) -> tuple[PairDistance, ...]:
    """One :class:`PairDistance` per row of ``near`` (:meth:`NearPairs.pair_distances`)."""
    return () if near is None else _arrays(near).pair_distances(pairs)
