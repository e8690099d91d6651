"""The meshcat scene of a :class:`~hrsm.model.world.World`: shapes, tree paths, colours, poses.

Scene tree, under :data:`ROOT` (paths below are relative to it)::

    arm/link_01 … arm/link_24     one capsule mesh per link (orange; red while in contact)
    base                          the satellite's cube
    obstacles/<name>              each fixed cylinder
    object                        the free cylinder, when there is one
    contacts/link_01 …            one force arrow per link, hidden while the link has no contact:
        contacts/link_jj          a small sphere at the contact point; the group's +y axis is
                                  the force direction
        contacts/link_jj/shaft    unit-length cylinder, scaled along y to the arrow length
        contacts/link_jj/head     cone, placed at the end of the shaft

Geometry is sent once (:meth:`Scene.setup_commands`); afterwards a frame only moves nodes
(:meth:`Scene.pose` gives the 4x4 placement of every moving node in the world frame), shows or
hides arrows and recolours links. The root node is shifted by minus the scene's centre so that
the viewer's orbit target (the origin of its world) is the middle of the scene.

Units are SI; quaternions follow Pinocchio's and three.js's ``[x, y, z, w]`` order.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import meshcat.geometry as g
import numpy as np
import numpy.typing as npt
import pinocchio as pin
import umsgpack

from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.model.world import World
from hrsm.params import BaseMotion

__all__ = [
    "ARROW_COLOR",
    "BASE_COLOR",
    "BASE_PATH",
    "CONTACT_COLOR",
    "DEFAULT_FORCE_SCALE",
    "LINK_COLOR",
    "OBJECT_COLOR",
    "OBJECT_PATH",
    "OBSTACLE_COLOR",
    "ROOT",
    "ContactFrame",
    "Scene",
    "SceneCommand",
    "ScenePose",
    "arrow_path",
    "capsule_mesh",
    "link_mesh_path",
    "link_path",
    "obstacle_path",
    "pack_set_transform",
    "pack_set_transforms",
]

#: Absolute meshcat path of the scene's root node.
ROOT = "/meshcat/hrsm"
BASE_PATH = "base"
OBJECT_PATH = "object"

#: RGB in [0, 1]. The link colour is the capsules' ``meshColor`` in :mod:`hrsm.model.geometry`.
LINK_COLOR = (0.85, 0.55, 0.10)
CONTACT_COLOR = (0.90, 0.10, 0.15)
BASE_COLOR = (0.72, 0.72, 0.76)
OBSTACLE_COLOR = (0.60, 0.60, 0.65)
OBJECT_COLOR = (0.30, 0.50, 0.85)
ARROW_COLOR = (0.10, 0.80, 0.30)

#: Arrow length per newton of contact force [m/N] (10 N draws a 0.3 m shaft).
DEFAULT_FORCE_SCALE = 0.03

_SHAFT_RADIUS = 0.012  # [m]
_HEAD_RADIUS = 0.03  # [m]
_HEAD_LENGTH = 0.07  # [m]
_POINT_RADIUS = 0.02  # [m]
_Y_AXIS = np.array([0.0, 1.0, 0.0])
#: Three.js cylinders run along y; ours (coal's) along z. Rx(+90 deg) maps y onto z.
_Y_TO_Z = np.array(
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)
#: Viewing direction (from the scene's centre towards the camera), world frame.
_VIEW_DIRECTION = np.array([0.9, -0.5, 1.1]) / np.linalg.norm([0.9, -0.5, 1.1])
_CAMERA_FOV = math.radians(75.0)  # meshcat's default perspective camera


def link_path(link: int) -> str:
    """Scene path of link ``link`` (1-based, the paper's numbering)."""
    return f"arm/link_{link:02d}"


def link_mesh_path(link: int) -> str:
    """Path of link ``link``'s mesh (where meshcat puts the object set at :func:`link_path`)."""
    return f"{link_path(link)}/<object>"


def arrow_path(link: int) -> str:
    """Scene path of the force arrow of link ``link``."""
    return f"contacts/link_{link:02d}"


def obstacle_path(name: str) -> str:
    """Scene path of the fixed cylinder called ``name``."""
    return f"obstacles/{name}"


def _hex(color: tuple[float, float, float]) -> int:
    red, green, blue = (round(255 * min(max(c, 0.0), 1.0)) for c in color)
    return (red << 16) | (green << 8) | blue


class _Placed(g.Geometry):
    """A meshcat geometry with a fixed placement inside its node (e.g. y-cylinder onto z).

    meshcat-python lowers ``intrinsic_transform()`` as a row-major list, which three.js reads
    column-major, so the transpose is returned here to get ``matrix`` itself.
    """

    def __init__(self, geometry: g.Geometry, matrix: np.ndarray) -> None:
        super().__init__()
        self.geometry = geometry
        self.uuid = geometry.uuid
        self.matrix = np.asarray(matrix, dtype=float)

    def intrinsic_transform(self) -> np.ndarray:
        return self.matrix.T

    def lower(self, object_data: Any) -> Any:
        return self.geometry.lower(object_data)


def _translation(x: float, y: float, z: float) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, 3] = (x, y, z)
    return matrix


def capsule_mesh(
    radius: float, length: float, segments: int = 16, rings: int = 5
) -> g.TriangularMeshGeometry:
    """A capsule along z, centred on the origin, as one triangle mesh.

    Args:
        radius: Capsule radius [m].
        length: Length of the cylindrical part (joint to joint) [m].
        segments: Vertices around the axis.
        rings: Latitude rings per hemispherical cap (excluding the pole).
    """
    half = 0.5 * length
    profile = []  # (z, r) from the bottom pole to the top pole, poles excluded
    for i in range(rings):
        phi = -0.5 * math.pi + math.pi * 0.5 * (i + 1) / rings
        profile.append((-half + radius * math.sin(phi), radius * math.cos(phi)))
    for i in range(rings):
        phi = math.pi * 0.5 * i / rings
        profile.append((half + radius * math.sin(phi), radius * math.cos(phi)))
    theta = 2.0 * math.pi * np.arange(segments) / segments
    vertices = [[0.0, 0.0, -half - radius]]
    for z, r in profile:
        vertices.extend([[r * math.cos(a), r * math.sin(a), z] for a in theta])
    vertices.append([0.0, 0.0, half + radius])
    faces = []
    for j in range(segments):  # bottom fan
        faces.append([0, 1 + (j + 1) % segments, 1 + j])
    for ring in range(len(profile) - 1):
        low, high = 1 + ring * segments, 1 + (ring + 1) * segments
        for j in range(segments):
            k = (j + 1) % segments
            faces.append([low + j, low + k, high + k])
            faces.append([low + j, high + k, high + j])
    top, last = len(vertices) - 1, 1 + (len(profile) - 1) * segments
    for j in range(segments):  # top fan
        faces.append([last + j, last + (j + 1) % segments, top])
    return g.TriangularMeshGeometry(np.asarray(vertices), np.asarray(faces))


@dataclass(frozen=True)
class SceneCommand:
    """One meshcat command, encoded as the viewer receives it.

    Attributes:
        type: ``"set_object"``, ``"set_transform"``, ``"set_property"`` or ``"set_animation"``.
        path: Absolute meshcat path (``""`` for an animation).
        data: The msgpack-encoded command (what meshcat's ZMQ bridge forwards to browsers).
    """

    type: str
    path: str
    data: bytes

    @classmethod
    def from_lowered(cls, lowered: Mapping[str, Any]) -> SceneCommand:
        """Encode a lowered meshcat command (a dict with ``type`` and ``path``)."""
        return cls(str(lowered["type"]), str(lowered["path"]), umsgpack.packb(dict(lowered)))


def pack_set_transform(path: str, matrix: npt.ArrayLike) -> bytes:
    """The msgpack bytes of meshcat's ``set_transform`` command, without building a dict.

    Equivalent to ``umsgpack.packb({"type": "set_transform", "path": path, "matrix": m})``
    with ``m`` the column-major entries as float32; several times faster, for the live view.

    Args:
        path: Absolute meshcat path.
        matrix: Homogeneous transform, shape (4, 4).
    """
    return pack_set_transforms([path], np.asarray(matrix, dtype=float)[None])[0]


def pack_set_transforms(paths: list[str], matrices: npt.ArrayLike) -> list[bytes]:
    """:func:`pack_set_transform` of many nodes at once.

    Args:
        paths: Absolute meshcat paths, k of them.
        matrices: Homogeneous transforms, shape (k, 4, 4).
    """
    stack = np.asarray(matrices, dtype=float)
    if stack.shape != (len(paths), 4, 4):
        raise InvalidParameterError("matrices", stack.shape, f"shape ({len(paths)}, 4, 4)")
    payload = np.empty((len(paths), 16, 5), dtype=np.uint8)
    payload[:, :, 0] = 0xCA  # msgpack float32, then 4 big-endian bytes; column-major entries
    column_major = stack.transpose(0, 2, 1).reshape(len(paths), 16).astype(">f4")
    payload[:, :, 1:] = column_major.view(np.uint8).reshape(len(paths), 16, 4)
    return [
        _transform_prefix(path) + row.tobytes() for path, row in zip(paths, payload, strict=True)
    ]


_PREFIXES: dict[str, bytes] = {}


def _transform_prefix(path: str) -> bytes:
    prefix = _PREFIXES.get(path)
    if prefix is None:
        prefix = (
            b"\x83"
            + umsgpack.packb("type")
            + umsgpack.packb("set_transform")
            + umsgpack.packb("path")
            + umsgpack.packb(path)
            + umsgpack.packb("matrix")
            + b"\xdc"
            + struct.pack(">H", 16)
        )
        _PREFIXES[path] = prefix
    return prefix


class ContactFrame(NamedTuple):
    """The contacts of one instant, one aggregated contact per link.

    Attributes:
        in_contact: Whether each link touches something, shape (n_links,), bool.
        point_world: Contact point of each link in the world [m], shape (n_links, 3), or None.
        force_world: Contact force on each link in the world [N], shape (n_links, 3), or None.
    """

    in_contact: np.ndarray
    point_world: np.ndarray | None = None
    force_world: np.ndarray | None = None

    @classmethod
    def from_any(cls, contacts: Any, n_links: int) -> ContactFrame | None:
        """Normalise contacts given as a ContactFrame, a mapping or an object.

        A mapping or object provides ``link_in_contact`` and optionally
        ``link_contact_point`` and ``link_contact_force`` (the simulator's log channels and
        contact-evaluation attributes). Missing contact flags are derived from a non-zero force.
        """
        if contacts is None:
            return None
        if isinstance(contacts, ContactFrame):
            in_contact, points, forces = contacts
        else:

            def read(name: str) -> Any:
                if isinstance(contacts, Mapping):
                    return contacts.get(name)
                return getattr(contacts, name, None)

            in_contact = read("link_in_contact")
            points = read("link_contact_point")
            forces = read("link_contact_force")
        if points is not None:
            points = _shaped("link_contact_point", points, (n_links, 3))
        if forces is not None:
            forces = _shaped("link_contact_force", forces, (n_links, 3))
        if in_contact is None:
            if forces is None:
                return None
            in_contact = np.linalg.norm(forces, axis=1) > 0.0
        flags = np.asarray(in_contact).astype(bool).reshape(-1)
        if flags.shape != (n_links,):
            raise InvalidStateError("link_in_contact", flags.shape, f"shape ({n_links},)")
        return cls(flags, points, forces)


def _shaped(name: str, value: npt.ArrayLike, shape: tuple[int, ...]) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.shape != shape:
        raise InvalidStateError(name, array.shape, f"shape {shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidStateError(name, "non-finite values", "finite numbers")
    return array


@dataclass
class ScenePose:
    """What one frame shows: placements, arrow visibility, link colours.

    Attributes:
        transforms: Scene path -> placement in the world frame, shape (4, 4), for every node
            that moves (links, base, object, arrows, shafts, heads).
        visible: Arrow path -> shown; one arrow per active contact.
        colors: Link mesh path -> RGB in [0, 1].
    """

    transforms: dict[str, np.ndarray] = field(default_factory=dict)
    visible: dict[str, bool] = field(default_factory=dict)
    colors: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def shown_arrows(self) -> list[str]:
        """The arrow paths shown in this frame."""
        return sorted(path for path, shown in self.visible.items() if shown)


class Scene:
    """The meshcat scene of a world: shapes once, poses per frame.

    The scene owns its own Pinocchio data, so posing never disturbs ``world.data`` (which the
    simulator integrates with).

    Args:
        world: Arm, base, obstacles, object.
        force_scale: Arrow length per newton [m/N], > 0.
        bounds_q: World configurations, shape (nq,) or (k, nq), that the camera must frame;
            the initial configuration (straight arm) when None.
    """

    def __init__(
        self,
        world: World,
        force_scale: float = DEFAULT_FORCE_SCALE,
        bounds_q: npt.ArrayLike | None = None,
    ) -> None:
        force_scale = float(force_scale)
        if not math.isfinite(force_scale) or force_scale <= 0.0:
            raise InvalidParameterError("force_scale", force_scale, "a finite length > 0 [m/N]")
        self.world = world
        self.force_scale = force_scale
        self.n_links = world.n_links
        self._model = world.model
        self._data = world.model.createData()
        self._geometry_model = world.geometry_model
        self._geometry_data = pin.GeometryData(world.geometry_model)
        robot = world.robot
        self._base_frame_id = robot.base_frame_id
        self.base_moves = robot.base_motion is BaseMotion.ATTITUDE
        self.link_paths = [link_path(j) for j in range(1, self.n_links + 1)]
        self.link_mesh_paths = [link_mesh_path(j) for j in range(1, self.n_links + 1)]
        self.arrow_paths = [arrow_path(j) for j in range(1, self.n_links + 1)]
        self.obstacle_paths = [obstacle_path(c.name) for c in world.obstacles]
        self.object_path = OBJECT_PATH if world.free_object is not None else None
        if bounds_q is None:
            bounds_q = world.initial_configuration(robot.neutral())
        self.center, self.radius = self._bounds(np.atleast_2d(np.asarray(bounds_q, dtype=float)))

    # ------------------------------------------------------------------ paths
    @staticmethod
    def absolute(path: str) -> str:
        """Absolute meshcat path of a scene path."""
        return f"{ROOT}/{path}" if path else ROOT

    # ------------------------------------------------------------------ geometry
    def _placements(self, q: np.ndarray) -> None:
        pin.forwardKinematics(self._model, self._data, q)
        pin.updateGeometryPlacements(
            self._model, self._data, self._geometry_model, self._geometry_data
        )
        pin.updateFramePlacement(self._model, self._data, self._base_frame_id)

    def _bounds(self, configurations: np.ndarray) -> tuple[np.ndarray, float]:
        world = self.world
        points = []
        reach = world.robot.arm.link.length / 2.0 + world.robot.arm.link.capsule_radius
        for q in configurations:
            q = self._check_q(q)
            self._placements(q)
            for index in world.link_geometry_ids:
                placement = self._geometry_data.oMg[index]
                axis = placement.rotation[:, 2]
                points += [
                    placement.translation + reach * axis,
                    placement.translation - reach * axis,
                ]
            base = self._data.oMf[self._base_frame_id]
            half = world.robot.arm.base.half_extent
            for corner in np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T:
                points.append(base.act(half * corner.astype(float)))
            cylinders = list(world.obstacles)
            if world.free_object is not None:
                cylinders.append(world.free_object.cylinder)
            for cylinder in cylinders:
                center, axis = np.asarray(cylinder.center), np.asarray(cylinder.axis)
                for sign in (-1.0, 1.0):
                    points.append(center + sign * (0.5 * cylinder.length * axis))
                    points.append(center + sign * cylinder.radius * np.ones(3))
        cloud = np.asarray(points)
        low, high = cloud.min(axis=0), cloud.max(axis=0)
        return 0.5 * (low + high), max(0.5 * float(np.linalg.norm(high - low)), 0.5)

    def _check_q(self, q: npt.ArrayLike) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.world.nq,):
            raise InvalidStateError("q", q.shape, f"shape ({self.world.nq},) (world configuration)")
        if not np.all(np.isfinite(q)):
            raise InvalidStateError("q", "non-finite values", "finite numbers")
        return q

    # ------------------------------------------------------------------ commands
    def setup_commands(self, pose: ScenePose | None = None) -> list[SceneCommand]:
        """Every command that builds the scene: shapes, materials, static placements, camera.

        Args:
            pose: The first frame to show; the world's initial configuration without contact
                when None (arrows hidden, links in :data:`LINK_COLOR`).
        """
        world = self.world
        arm = world.robot.arm
        commands: list[SceneCommand] = []

        def put(path: str, geometry: g.Geometry, color: tuple[float, float, float]) -> None:
            material = g.MeshPhongMaterial(color=_hex(color), shininess=30)
            lowered = {
                "type": "set_object",
                "path": self.absolute(path),
                "object": g.Mesh(geometry, material).lower(),
            }
            commands.append(SceneCommand.from_lowered(lowered))

        def place(path: str, matrix: np.ndarray) -> None:
            commands.append(SceneCommand("set_transform", path, pack_set_transform(path, matrix)))

        def prop(path: str, key: str, value: Any) -> None:
            lowered = {"type": "set_property", "path": path, "property": key, "value": value}
            commands.append(SceneCommand.from_lowered(lowered))

        # centre the scene on the orbit target, aim the camera
        place(ROOT, _translation(*(-self.center)))
        distance = 1.15 * self.radius / math.tan(0.5 * _CAMERA_FOV)
        view = distance * _VIEW_DIRECTION
        # the camera node "rotated" is Rx(90 deg) below /Cameras/default: local (a, b, c) is
        # world (a, -c, b)
        prop("/Cameras/default/rotated/<object>", "position", [view[0], view[2], -view[1]])
        prop("/Axes", "visible", False)

        capsule = capsule_mesh(arm.link.capsule_radius, arm.link.length)
        for path in self.link_paths:
            put(path, capsule, LINK_COLOR)
        half = arm.base.half_extent
        put(BASE_PATH, g.Box([2.0 * half] * 3), BASE_COLOR)
        for cylinder, path in zip(world.obstacles, self.obstacle_paths, strict=True):
            shape = g.Cylinder(cylinder.length, cylinder.radius)
            put(path, _Placed(shape, _Y_TO_Z), OBSTACLE_COLOR)
            place(self.absolute(path), cylinder.placement.homogeneous)
        if world.free_object is not None:
            cylinder = world.free_object.cylinder
            put(
                OBJECT_PATH,
                _Placed(g.Cylinder(cylinder.length, cylinder.radius), _Y_TO_Z),
                OBJECT_COLOR,
            )
        shaft = _Placed(g.Cylinder(1.0, _SHAFT_RADIUS), _translation(0.0, 0.5, 0.0))
        head = _Placed(
            g.Cylinder(_HEAD_LENGTH, radiusTop=0.0, radiusBottom=_HEAD_RADIUS),
            _translation(0.0, 0.5 * _HEAD_LENGTH, 0.0),
        )
        for path in self.arrow_paths:
            put(path, g.Sphere(_POINT_RADIUS), ARROW_COLOR)
            put(f"{path}/shaft", shaft, ARROW_COLOR)
            put(f"{path}/head", head, ARROW_COLOR)
            prop(self.absolute(path), "visible", False)
        if pose is None:
            pose = self.pose(self.world_initial_q())
        commands.extend(self.pose_commands(pose))
        return commands

    def world_initial_q(self) -> np.ndarray:
        """The world's initial configuration (straight arm, object at its declared pose)."""
        return self.world.initial_configuration(self.world.robot.neutral())

    def pose_commands(
        self, pose: ScenePose, previous: ScenePose | None = None
    ) -> list[SceneCommand]:
        """Commands that show ``pose``; with ``previous``, visibility and colour only if changed."""
        paths = [self.absolute(path) for path in pose.transforms]
        commands = []
        if paths:
            packed = pack_set_transforms(paths, np.stack(list(pose.transforms.values())))
            commands = [
                SceneCommand("set_transform", path, data)
                for path, data in zip(paths, packed, strict=True)
            ]
        for path, shown in pose.visible.items():
            if previous is None or previous.visible.get(path) != shown:
                lowered = {
                    "type": "set_property",
                    "path": self.absolute(path),
                    "property": "visible",
                    "value": bool(shown),
                }
                commands.append(SceneCommand.from_lowered(lowered))
        for path, color in pose.colors.items():
            if previous is None or previous.colors.get(path) != color:
                lowered = {
                    "type": "set_property",
                    "path": self.absolute(path),
                    "property": "color",
                    "value": [*color, 1.0],
                }
                commands.append(SceneCommand.from_lowered(lowered))
        return commands

    # ------------------------------------------------------------------ poses
    def pose(self, q: npt.ArrayLike, contacts: Any = None) -> ScenePose:
        """Placements, arrows and colours at world configuration ``q``.

        Args:
            q: World configuration, shape (world.nq,).
            contacts: A :class:`ContactFrame`, or a mapping/object with ``link_in_contact``
                (n_links,) and optionally ``link_contact_point`` (n_links, 3) [m] and
                ``link_contact_force`` (n_links, 3) [N], world frame; None for no contact.
                A link in contact is drawn in :data:`CONTACT_COLOR`; it gets an arrow when
                points and forces are given.
        """
        q = self._check_q(q)
        self._placements(q)
        world = self.world
        pose = ScenePose()
        oMg = self._geometry_data.oMg
        for index, path in zip(world.link_geometry_ids, self.link_paths, strict=True):
            pose.transforms[path] = oMg[index].homogeneous
        if self.base_moves:
            pose.transforms[BASE_PATH] = self._data.oMf[self._base_frame_id].homogeneous
        if self.object_path is not None and world.object_geometry_id is not None:
            pose.transforms[self.object_path] = oMg[world.object_geometry_id].homogeneous
        frame = ContactFrame.from_any(contacts, self.n_links)
        flags = np.zeros(self.n_links, dtype=bool) if frame is None else frame.in_contact
        for link, path in enumerate(self.link_mesh_paths):
            pose.colors[path] = CONTACT_COLOR if flags[link] else LINK_COLOR
        arrows = frame is not None and frame.point_world is not None
        for link, path in enumerate(self.arrow_paths):
            shown = bool(arrows and flags[link])
            pose.visible[path] = shown
            if shown and frame is not None:
                point, force = frame.point_world[link], frame.force_world[link]
                pose.transforms.update(self._arrow(path, point, force))
        return pose

    def _arrow(self, path: str, point: np.ndarray, force: np.ndarray | None) -> dict[str, Any]:
        magnitude = 0.0 if force is None else float(np.linalg.norm(force))
        group = np.eye(4)
        group[:3, 3] = point
        if magnitude > 0.0 and force is not None:
            direction = force / magnitude
            group[:3, :3] = pin.Quaternion.FromTwoVectors(_Y_AXIS, direction).matrix()
        length = self.force_scale * magnitude
        shaft = np.diag([1.0, max(length, 1e-6), 1.0, 1.0])
        return {path: group, f"{path}/shaft": shaft, f"{path}/head": _translation(0.0, length, 0.0)}
