"""The simulated world: the arm on its base, fixed cylinders, and an optional free object.

Everything lives in **one** Pinocchio model with several root joints, so that a single ABA
call integrates the whole system and a single ``computeDistances`` call covers every
geometry pair:

    * the arm's root: welded (fixed base) or a spherical joint (attitude-free base), then the
      24 revolute joints, exactly as :class:`hrsm.model.Robot` builds them;
    * the free object (when there is one): a free-flyer root joint named ``object`` appended
      last, so the arm's indices in q and v are the same as in the Robot's model.

Object state layout: ``q[object_q_slice] = [x, y, z, qx, qy, qz, qw]`` (position of the
object's centre in the world, orientation as Pinocchio's ``[x, y, z, w]`` quaternion);
``v[object_v_slice] = [v, ω]`` expressed in the object frame (Pinocchio free-flyer convention).

Fixed cylinders hang on the universe joint. Geometry objects are ordered: link capsules
(index j-1 for link j), then obstacles, then the object.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.model.robot import Robot
from hrsm.validation import check_com_inertia, positive, vector3

__all__ = ["Cylinder", "FreeObject", "World"]

OBJECT_JOINT_NAME = "object"


def _rotation_z_to(axis: np.ndarray) -> np.ndarray:
    return pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), axis).matrix()


@dataclass(frozen=True)
class Cylinder:
    """A fixed cylinder (an obstacle or the truss of scenario 1).

    Attributes:
        name: Identifier, unique in the world.
        radius: [m], > 0.
        length: [m], > 0, along ``axis``.
        center: Position of the cylinder's centre in the world [m], shape (3,).
        axis: Direction of the cylinder's axis in the world, shape (3,), normalised.
    """

    name: str
    radius: float
    length: float
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name:
            raise InvalidParameterError("cylinder.name", self.name, "a non-empty string")
        object.__setattr__(self, "radius", positive(f"{self.name}.radius", self.radius))
        object.__setattr__(self, "length", positive(f"{self.name}.length", self.length))
        object.__setattr__(self, "center", vector3(f"{self.name}.center", self.center))
        axis = np.asarray(vector3(f"{self.name}.axis", self.axis))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise InvalidParameterError(f"{self.name}.axis", self.axis, "a non-zero 3-vector")
        unit = axis / norm
        object.__setattr__(self, "axis", (float(unit[0]), float(unit[1]), float(unit[2])))

    @property
    def placement(self) -> pin.SE3:
        """World placement of the cylinder frame (z along the axis, origin at the centre)."""
        return pin.SE3(_rotation_z_to(np.asarray(self.axis)), np.asarray(self.center))


@dataclass(frozen=True)
class FreeObject:
    """A free-floating solid cylinder (the object of scenario 2).

    Attributes:
        cylinder: Its shape and initial pose (``center``, ``axis``).
        mass: [kg], > 0. Scenario 2: 100 kg.
    """

    cylinder: Cylinder
    mass: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive(f"{self.cylinder.name}.mass", self.mass))

    @property
    def inertia(self) -> np.ndarray:
        """Inertia about the centre in the object frame (z = axis) [kg m^2], shape (3, 3).

        Solid cylinder: I_zz = m r^2 / 2, I_xx = I_yy = m (3 r^2 + L^2) / 12.
        """
        r, length, m = self.cylinder.radius, self.cylinder.length, self.mass
        transverse = m * (3.0 * r * r + length * length) / 12.0
        return np.diag([transverse, transverse, 0.5 * m * r * r])


@dataclass
class PairSets:
    """Indices into ``geometry_model.collisionPairs`` of each kind of pair.

    Attributes:
        link_obstacle: Link capsule against a fixed cylinder.
        link_object: Link capsule against the free object.
        link_link: Non-adjacent link capsules (|i - j| >= 2).
    """

    link_obstacle: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    link_object: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))
    link_link: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


class World:
    """The arm, its base, fixed cylinders and an optional free object in one Pinocchio model.

    Attributes:
        robot: The arm alone (its model is what controllers use).
        obstacles: The fixed cylinders.
        free_object: The free object, or None.
        model, data: The combined Pinocchio model (zero gravity) and its data.
        geometry_model, geometry_data: Capsules, obstacles, object, with all collision pairs.
        pairs: Which collision-pair indices are link-obstacle, link-object, link-link.
        n_links: Number of arm links.
        arm_nq, arm_nv: Sizes of the arm's part of q and v (its leading entries).
        object_q_slice, object_v_slice: Where the object's state sits in q and v.
        object_joint_id: Pinocchio joint id of the object (None without object).
        obstacle_geometry_ids, object_geometry_id: Geometry-object indices.
        link_geometry_ids: Geometry-object index of each link capsule (link order).
    """

    def __init__(
        self,
        robot: Robot,
        obstacles: Sequence[Cylinder] = (),
        free_object: FreeObject | None = None,
    ) -> None:
        self.robot = robot
        self.obstacles = tuple(obstacles)
        self.free_object = free_object
        names = [c.name for c in self.obstacles] + (
            [free_object.cylinder.name] if free_object else []
        )
        if len(set(names)) != len(names):
            raise InvalidParameterError("obstacles.name", names, "unique names")
        self.n_links = robot.n_links
        self.arm_nq = robot.nq
        self.arm_nv = robot.nv
        model = pin.Model(robot.model)
        self.object_joint_id: int | None = None
        if free_object is not None:
            inertia = free_object.inertia
            check_com_inertia(f"{free_object.cylinder.name}.inertia", inertia)
            joint_id = model.addJoint(
                0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), OBJECT_JOINT_NAME
            )
            model.appendBodyToJoint(
                joint_id, pin.Inertia(free_object.mass, np.zeros(3), inertia), pin.SE3.Identity()
            )
            model.addBodyFrame(OBJECT_JOINT_NAME, joint_id, pin.SE3.Identity(), 0)
            self.object_joint_id = int(joint_id)
        model.gravity = pin.Motion.Zero()
        self.model = model
        self.data = model.createData()
        self.object_q_slice = slice(self.arm_nq, self.arm_nq + (7 if free_object else 0))
        self.object_v_slice = slice(self.arm_nv, self.arm_nv + (6 if free_object else 0))
        self._build_geometry()

    def _build_geometry(self) -> None:
        geometry_model = pin.GeometryModel()
        for source in self.robot.geometry_model.geometryObjects:
            geometry_model.addGeometryObject(pin.GeometryObject(source))
        self.link_geometry_ids = list(range(self.n_links))
        universe_frame = 0
        self.obstacle_geometry_ids = []
        for cylinder in self.obstacles:
            geometry = pin.GeometryObject(
                cylinder.name,
                0,
                universe_frame,
                cylinder.placement,
                coal.Cylinder(cylinder.radius, cylinder.length),
            )
            geometry.meshColor = np.array([0.6, 0.6, 0.65, 1.0])
            self.obstacle_geometry_ids.append(geometry_model.addGeometryObject(geometry))
        self.object_geometry_id: int | None = None
        if self.free_object is not None:
            cylinder = self.free_object.cylinder
            # The object's body frame has z along the cylinder axis: the rotation lives in the
            # initial configuration, so the geometry placement is the identity.
            geometry = pin.GeometryObject(
                cylinder.name,
                self.object_joint_id,
                int(self.model.getFrameId(OBJECT_JOINT_NAME)),
                pin.SE3.Identity(),
                coal.Cylinder(cylinder.radius, cylinder.length),
            )
            geometry.meshColor = np.array([0.3, 0.5, 0.85, 1.0])
            self.object_geometry_id = geometry_model.addGeometryObject(geometry)
        pairs = PairSets()
        lists: dict[str, list[int]] = {"link_obstacle": [], "link_object": [], "link_link": []}

        def add(kind: str, first: int, second: int) -> None:
            geometry_model.addCollisionPair(pin.CollisionPair(first, second))
            lists[kind].append(len(geometry_model.collisionPairs) - 1)

        for link in self.link_geometry_ids:
            for obstacle in self.obstacle_geometry_ids:
                add("link_obstacle", link, obstacle)
            if self.object_geometry_id is not None:
                add("link_object", link, self.object_geometry_id)
        for i in self.link_geometry_ids:
            for j in self.link_geometry_ids:
                if j >= i + 2:
                    add("link_link", i, j)
        pairs.link_obstacle = np.asarray(lists["link_obstacle"], dtype=int)
        pairs.link_object = np.asarray(lists["link_object"], dtype=int)
        pairs.link_link = np.asarray(lists["link_link"], dtype=int)
        self.pairs = pairs
        self.geometry_model = geometry_model
        self.geometry_data = pin.GeometryData(geometry_model)

    # ---------------------------------------------------------------- states
    @property
    def nq(self) -> int:
        """Size of the world configuration."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Size of the world velocity."""
        return int(self.model.nv)

    def initial_configuration(self, arm_q: npt.ArrayLike) -> np.ndarray:
        """World q from the arm's q, with the object at its declared pose.

        Args:
            arm_q: The arm's configuration, shape (robot.nq,).
        """
        arm_q = self.robot.check_configuration(arm_q)
        q = pin.neutral(self.model)
        q[: self.arm_nq] = arm_q
        if self.free_object is not None:
            placement = self.free_object.cylinder.placement
            q[self.object_q_slice] = pin.SE3ToXYZQUAT(placement)
        return q

    def check_state(self, q: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Validate a world state; return float arrays or raise InvalidStateError."""
        q = np.asarray(q, dtype=float)
        v = np.asarray(v, dtype=float)
        if q.shape != (self.nq,):
            raise InvalidStateError("q", q.shape, f"shape ({self.nq},)")
        if v.shape != (self.nv,):
            raise InvalidStateError("v", v.shape, f"shape ({self.nv},)")
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            raise InvalidStateError("state", "non-finite values", "finite q and v")
        return q, v

    def object_placement(self, q: npt.ArrayLike) -> pin.SE3:
        """World placement of the free object at q (raises without an object)."""
        if self.free_object is None:
            raise InvalidParameterError("free_object", None, "a world with a free object")
        return pin.XYZQUATToSE3(np.asarray(q)[self.object_q_slice])
