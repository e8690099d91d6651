"""Distance queries and contact detection for the world's capsules and cylinders (paper §3.2).

One :class:`ContactGeometry` owns a Pinocchio data and geometry data for a
:class:`hrsm.model.World`. Per evaluation it

1. runs the forward kinematics (with velocities) and updates the geometry placements;
2. finds candidate pairs in C++ with a coal broad phase (the naive all-pairs AABB manager,
   the fastest for the world's ~25 objects), the AABBs inflated by the contact margin, so
   that the Python side only sees the handful of pairs whose boxes overlap;
3. computes the exact signed distance and witness points of those candidates only
   (``pin.computeDistance``: coal's analytic capsule-capsule solver, GJK/EPA for
   capsule-cylinder with tolerances tightened to :data:`DISTANCE_TOLERANCE`);
4. turns the touching pairs (signed distance < 0) into :class:`Contact` records with the
   relative velocities of the two bodies at the contact point.

Measured on scenario 1's arm wrapped on a truss (277 pairs, 8 candidates, 3 touching): the
broad phase and exact queries take ~40 µs, against ~100 µs for ``pin.computeDistances`` on
all pairs followed by the unavoidable Python read-back of 277 results, and ~300 µs for a
Python loop of ``coal.distance`` (``benchmarks/bench_contact.py``).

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
from collections.abc import Mapping
from dataclasses import dataclass
from enum import StrEnum

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.contact.friction import FRICTION_REGULARISATION_VELOCITY
from hrsm.contact.segment_distance import closest_points_segments
from hrsm.errors import GeometryError, InvalidParameterError, InvalidStateError
from hrsm.model.world import World
from hrsm.validation import positive

__all__ = [
    "AXIS_DEGENERACY_TOLERANCE",
    "CONTACT_MARGIN",
    "DISTANCE_TOLERANCE",
    "Contact",
    "ContactGeometry",
    "ContactKind",
    "ContactPair",
    "PairDistance",
    "contact_normal",
    "detect_contacts",
]

#: Pairs closer than this are read back from coal, in [m]. Chosen 5 mm: near-contacts are
#: reported (for step-size control and diagnostics) while the broad phase keeps the candidate
#: set to a handful of pairs.
CONTACT_MARGIN = 5e-3
#: GJK and EPA tolerance of coal's distance queries, in [m]. coal's default 1e-6 gives errors
#: up to 1e-6 m on capsule-cylinder pairs; 1e-9 makes them agree with the closed form to
#: 1e-9 m for about 1 µs per query.
DISTANCE_TOLERANCE = 1e-9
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


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~15 µs on 3-vectors, this ~1 µs)."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _frozen(array: np.ndarray) -> np.ndarray:
    array.setflags(write=False)
    return array


class ContactGeometry:
    """Distance queries on one world: a broad phase in C++, exact distances for candidates.

    The object owns its own Pinocchio ``data`` and ``geometry_data`` (so evaluating contacts
    never disturbs the world's), kept fresh by :meth:`update`.

    Args:
        world: The world (arm, obstacles, optional free object) and its collision pairs.
        margin: Pairs with a signed distance below this are reported by :meth:`nearby_pairs`,
            in [m], > 0.
        tolerance: GJK/EPA tolerance of the distance queries in [m], > 0.

    Attributes:
        world: The world.
        model: ``world.model``.
        data: This object's Pinocchio data (fresh after :meth:`update`).
        geometry_model: ``world.geometry_model``.
        geometry_data: This object's geometry data.
        margin: The contact margin in [m].
        pairs: Every collision pair, by index in ``geometry_model.collisionPairs``.
    """

    def __init__(
        self, world: World, margin: float = CONTACT_MARGIN, tolerance: float = DISTANCE_TOLERANCE
    ) -> None:
        if not isinstance(world, World):
            raise InvalidParameterError("world", type(world).__name__, "an hrsm.model.World")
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
        self._has_velocity = False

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

    # ---------------------------------------------------------------- state
    def check_configuration(self, q: npt.ArrayLike) -> np.ndarray:
        """Return q as a float array, or raise :class:`GeometryError` (shape, NaN, quaternion)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.model.nq,):
            raise GeometryError("q", q.shape, f"shape ({self.model.nq},)")
        if not np.isfinite(q).all():
            raise GeometryError("q", q.tolist(), "a finite pose")
        if not pin.isNormalized(self.model, q, 1e-6):
            raise GeometryError("q", q.tolist(), "unit quaternions (base, object)")
        return q

    def update(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> None:
        """Forward kinematics (with velocities if given) and geometry placements at q.

        Args:
            q: World configuration, shape (world.nq,).
            v: World velocity, shape (world.nv,); needed by :func:`detect_contacts`.

        Raises:
            GeometryError: q is malformed or not finite.
            InvalidStateError: v is malformed or not finite.
        """
        q = self.check_configuration(q)
        self._has_velocity = v is not None
        if v is None:
            pin.forwardKinematics(self.model, self.data, q)
        else:
            v = np.asarray(v, dtype=float)
            if v.shape != (self.model.nv,) or not np.isfinite(v).all():
                raise InvalidStateError("v", v.tolist(), f"finite, shape ({self.model.nv},)")
            pin.forwardKinematics(self.model, self.data, q, v)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model, self.geometry_data)

    # ---------------------------------------------------------------- queries
    def _candidates(self) -> list[int]:
        self._broad_phase.update(False)
        self._callback.init()
        pin.computeCollisions(self._broad_phase, self._callback)
        return sorted(self._callback.pair_indexes)

    def candidate_pair_indices(self) -> np.ndarray:
        """Pairs whose margin-inflated bounding boxes overlap (coal broad phase, in C++).

        Assumes :meth:`update` was called. A superset of the pairs closer than the margin.

        Returns:
            Indices into ``geometry_model.collisionPairs``, sorted, shape (n_candidates,).
        """
        return np.asarray(self._candidates(), dtype=int)

    def _read(self, index: int, result: coal.DistanceResult) -> PairDistance:
        distance = result.min_distance
        point_link = result.getNearestPoint1()  # coal returns copies
        point_other = result.getNearestPoint2()
        if not math.isfinite(float(distance + point_link @ point_link + point_other @ point_other)):
            pair = self.pairs[index]
            raise GeometryError(
                f"distance of pair {index} (link {pair.link} / {pair.other})",
                (distance, point_link.tolist(), point_other.tolist()),
                "finite witness points (is the pose finite?)",
            )
        normal = np.negative(result.normal)  # a view into coal's result: copied
        if not math.isfinite(float(normal @ normal)):
            normal = np.zeros(3)
        return PairDistance(
            self.pairs[index],
            float(distance),
            _frozen(point_link),
            _frozen(point_other),
            _frozen(normal),
        )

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

        Only the broad-phase candidates are queried exactly, so this costs about 1 µs per
        candidate on top of the ~10 µs broad phase, instead of one query per pair.

        Raises:
            GeometryError: coal returned a non-finite distance or witness points.
        """
        nearby = []
        geometry_model, geometry_data, margin = self.geometry_model, self.geometry_data, self.margin
        for index in self._candidates():
            result = pin.computeDistance(geometry_model, geometry_data, index)
            if not result.min_distance >= margin:  # also catches NaN
                nearby.append(self._read(index, result))
        return tuple(nearby)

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

    def point_velocity_world(self, joint_id: int, point_world: npt.ArrayLike) -> np.ndarray:
        """Velocity in [m/s] of the point of joint ``joint_id``'s body at ``point_world``.

        From the joint's spatial velocity ``data.v`` transported to the point; zero for the
        universe.

        Raises:
            InvalidStateError: The last :meth:`update` had no velocity.
        """
        if not self._has_velocity:
            raise InvalidStateError(
                "v", None, "velocities: call ContactGeometry.update(q, v) before velocity queries"
            )
        if joint_id == 0:
            return np.zeros(3)
        motion_world = self.data.oMi[joint_id].act(self.data.v[joint_id])
        return motion_world.linear + _cross(motion_world.angular, np.asarray(point_world))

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


def detect_contacts(
    geometry: ContactGeometry,
    nearby: tuple[PairDistance, ...],
    previous_normals: Mapping[int, npt.ArrayLike] | None = None,
    sticking_velocity: float = FRICTION_REGULARISATION_VELOCITY,
) -> tuple[Contact, ...]:
    """Contacts (signed distance < 0) among ``nearby`` pairs, with relative velocities.

    Args:
        geometry: The geometry, updated at the current state with velocities.
        nearby: The output of :meth:`ContactGeometry.nearby_pairs`.
        previous_normals: Normal of each pair at the last committed state, by pair index,
            for the degenerate-normal fallback of :func:`contact_normal`.
        sticking_velocity: |v_t| below this, in [m/s], is reported as sticking.

    Returns:
        One :class:`Contact` per touching pair, in pair order.
    """
    previous_normals = {} if previous_normals is None else previous_normals
    contacts = []
    for found in nearby:
        if found.distance >= 0.0:
            continue
        pair = found.pair
        normal = contact_normal(geometry, found, previous_normals.get(pair.index))
        point = 0.5 * (found.point_link_world + found.point_other_world)
        relative_velocity = geometry.point_velocity_world(
            pair.link_joint_id, point
        ) - geometry.point_velocity_world(pair.other_joint_id, point)
        normal_velocity = float(relative_velocity @ normal)
        tangential = relative_velocity - normal_velocity * normal
        contacts.append(
            Contact(
                pair=pair,
                point_link_world=found.point_link_world,
                point_other_world=found.point_other_world,
                point_world=_frozen(point),
                normal_world=_frozen(normal),
                depth=-found.distance,
                depth_rate=-normal_velocity,
                tangential_velocity_world=_frozen(tangential),
                sticking=bool(float(tangential @ tangential) < sticking_velocity**2),
            )
        )
    return tuple(contacts)
