"""Kane's method in plain numpy: the independent reference for the Pinocchio dynamics.

Paper §3.1, eqs. (3)-(7), after Hu, Jia, Xu 2012 ("A new computer-oriented approach with
efficient variables for multibody dynamics with motion constraints", Acta Astronautica 81).
For a system of rigid bodies j with mass m_j, inertia I_j about the centre of mass, partial
velocity matrix v_j^p of the COM and partial angular velocity matrix ω_j^p (both 3×nv, world
frame), the velocity and acceleration of body j are

    v_j = v_j^p u,            a_j = v_j^p u̇ + a_j^t,
    ω_j = ω_j^p u,            α_j = ω_j^p u̇ + α_j^t,

where a_j^t and α_j^t (the *acceleration remainders*) collect the terms not proportional to
u̇. Kane's equations F^I + F^A = 0 (3) then assemble to

    M(q) u̇ + F_t^I(q, u) = F^A                                                    (4)
    M     = Σ_j [ m_j (v_j^p)ᵀ v_j^p + (ω_j^p)ᵀ I_j ω_j^p ]                          (5)
    F_t^I = Σ_j [ m_j (v_j^p)ᵀ a_j^t + (ω_j^p)ᵀ (I_j α_j^t + ω_j × I_j ω_j) ]       (6)
    F^A   = Σ_s (v_s^p)ᵀ F_s + Σ_t (ω_t^p)ᵀ T_t                                     (7)

This module is written for clarity, not speed: every quantity is computed from its definition
with explicit loops. It deliberately imports neither Pinocchio, coal nor yourdfpy, so that
the tests that hold Pinocchio against it compare two independent implementations.

Conventions (chosen to match Pinocchio element by element):
    * Bodies are numbered 0 (the base) to n; joint j carries body j, and its frame is body j's
      frame. Joint j's frame sits at a fixed placement (R_j, p_j) in body j-1's frame at
      θ_j = 0, and turns about the unit axis a_j given in that frame:
      R_world_j = R_world_{j-1} R_j Rot(a_j, θ_j), p_world_j = p_world_{j-1} + R_world_{j-1} p_j.
    * ``base_motion = "fixed"``: q = [θ_1..θ_n], u = [θ̇_1..θ̇_n] (nq = nv = n).
    * ``base_motion = "attitude"``: the base is a spherical joint at the world origin (the
      base frame's origin is the pivot; its position is fixed). q = [q_x, q_y, q_z, q_w,
      θ_1..θ_n] with Pinocchio's quaternion order **[x, y, z, w]**; u = [ω_B, θ̇_1..θ̇_n] where
      ω_B is the base angular velocity **expressed in the base frame** (Pinocchio's
      ``JointModelSpherical`` convention), so nq = n + 4 and nv = n + 3. The first three
      entries of a generalised force are then the moment on the base in the base frame.
    * All partial velocities, forces and moments are expressed in the world frame.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.errors import InvalidParameterError, InvalidStateError, UrdfError
from hrsm.geometry import skew
from hrsm.params import ArmParameters, BaseMotion
from hrsm.urdf_limits import (
    MAX_BODY_MASS,
    MAX_INERTIA,
    MAX_LENGTH,
    check_link_count,
    check_magnitude,
)

__all__ = [
    "KaneChain",
    "angular_momentum_about_origin",
    "bias_forces",
    "forward_dynamics",
    "forward_kinematics",
    "generalized_active_force",
    "integrate_configuration",
    "kinetic_energy",
    "mass_matrix",
    "partial_angular_velocities",
    "partial_velocities",
    "quaternion_to_rotation",
    "rpy_to_rotation",
]

#: Largest accepted deviation of the base quaternion's norm from 1.
QUATERNION_NORM_TOLERANCE = 1e-6


# --------------------------------------------------------------------------------------------
# small rotation helpers
# --------------------------------------------------------------------------------------------
def _axis_angle(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation about a unit ``axis`` by ``angle`` [rad] (Rodrigues), shape (3, 3).

    R = I + sin θ [a]× + (1 - cos θ) [a]×².
    """
    K = skew(axis)
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def rpy_to_rotation(rpy: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix of URDF roll-pitch-yaw angles.

    Args:
        rpy: (roll, pitch, yaw) in [rad], shape (3,).

    Returns:
        R = Rz(yaw) Ry(pitch) Rx(roll), shape (3, 3) (fixed axes x, then y, then z).
    """
    roll, pitch, yaw = np.asarray(rpy, dtype=float)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return Rz @ Ry @ Rx


def quaternion_to_rotation(quaternion: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix of a unit quaternion in Pinocchio's order [x, y, z, w].

    Args:
        quaternion: [x, y, z, w], shape (4,); normalised before use.

    Returns:
        The rotation matrix R (child to parent), shape (3, 3).
    """
    x, y, z, w = np.asarray(quaternion, dtype=float) / np.linalg.norm(quaternion)
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
            [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
            [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def _quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b of quaternions in [x, y, z, w] order, shape (4,)."""
    va, wa = a[:3], a[3]
    vb, wb = b[:3], b[3]
    vector = wa * vb + wb * va + np.cross(va, vb)
    return np.array([vector[0], vector[1], vector[2], wa * wb - va @ vb])


def _quaternion_exp(rotation_vector: np.ndarray) -> np.ndarray:
    """Quaternion [x, y, z, w] of the rotation vector φ: [sin(|φ|/2) φ/|φ|, cos(|φ|/2)]."""
    angle = float(np.linalg.norm(rotation_vector))
    if angle < 1e-12:
        half = 0.5 * rotation_vector  # sin(|φ|/2)/|φ| -> 1/2
        return np.array([half[0], half[1], half[2], 1.0])
    vector = math.sin(0.5 * angle) / angle * rotation_vector
    return np.array([vector[0], vector[1], vector[2], math.cos(0.5 * angle)])


# --------------------------------------------------------------------------------------------
# the chain
# --------------------------------------------------------------------------------------------
def _parameter_array(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, f"finite numbers of shape {shape}") from None
    if array.shape != shape or not np.all(np.isfinite(array)):
        raise InvalidParameterError(name, value, f"finite numbers of shape {shape}")
    array.setflags(write=False)
    return array


def _base_motion(value: BaseMotion | str) -> BaseMotion:
    try:
        return BaseMotion(value)
    except ValueError:
        raise InvalidParameterError("base_motion", value, "'fixed' or 'attitude'") from None


def _check_inertia(name: str, inertia: np.ndarray) -> None:
    """Raise unless a 3x3 inertia about the COM is symmetric positive semi-definite."""
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * (1.0 + np.abs(inertia).max())):
        raise InvalidParameterError(name, inertia.tolist(), "a symmetric 3x3 matrix")
    if np.linalg.eigvalsh(0.5 * (inertia + inertia.T))[0] < -1e-12 * (1.0 + np.trace(inertia)):
        raise InvalidParameterError(name, inertia.tolist(), "a positive semi-definite matrix")


@dataclass(frozen=True, eq=False)
class KaneChain:
    """A serial chain of n revolute joints on a fixed or attitude-free base.

    Body j (j = 1..n) is carried by joint j; body 0 is the base. Arrays are indexed by j - 1.

    Attributes:
        joint_rotations: R_j, orientation of joint j's frame in body j-1's frame at θ_j = 0,
            shape (n, 3, 3).
        joint_translations: p_j, origin of joint j's frame in body j-1's frame in [m],
            shape (n, 3).
        joint_axes: a_j, unit rotation axis of joint j in its own frame (= body j's frame),
            shape (n, 3). Normalised on construction.
        masses: m_j in [kg], shape (n,). Zero is allowed (a massless body).
        coms: c_j, centre of mass of body j in its frame in [m], shape (n, 3).
        inertias: I_j, inertia of body j about its COM in its frame in [kg m^2],
            shape (n, 3, 3).
        base_motion: :class:`BaseMotion` ``FIXED`` or ``ATTITUDE`` (spherical joint at the base
            frame's origin, which is also the world origin).
        base_mass: Base mass in [kg] (only matters when the attitude is free).
        base_com: Base COM in the base frame in [m], shape (3,).
        base_inertia: Base inertia about its COM in the base frame in [kg m^2], shape (3, 3).
    """

    joint_rotations: np.ndarray
    joint_translations: np.ndarray
    joint_axes: np.ndarray
    masses: np.ndarray
    coms: np.ndarray
    inertias: np.ndarray
    base_motion: BaseMotion = BaseMotion.FIXED
    base_mass: float = 0.0
    base_com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    base_inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def __post_init__(self) -> None:
        """Validate shapes and values, normalise the axes and make the arrays read-only."""
        masses = np.array(self.masses, dtype=float, ndmin=1)
        n = masses.shape[0]
        if masses.ndim != 1 or n < 1:
            raise InvalidParameterError("masses", self.masses, "a 1-D array of n >= 1 masses")
        set_ = object.__setattr__
        set_(self, "masses", _parameter_array("masses", masses, (n,)))
        if np.any(self.masses < 0.0):
            raise InvalidParameterError("masses", self.masses.tolist(), "masses >= 0")
        set_(
            self,
            "joint_rotations",
            _parameter_array("joint_rotations", self.joint_rotations, (n, 3, 3)),
        )
        for j, R in enumerate(self.joint_rotations, start=1):
            if not np.allclose(R.T @ R, np.eye(3), atol=1e-9) or np.linalg.det(R) < 0.0:
                raise InvalidParameterError(f"joint_rotations[{j - 1}]", R.tolist(), "a rotation")
        set_(
            self,
            "joint_translations",
            _parameter_array("joint_translations", self.joint_translations, (n, 3)),
        )
        axes = np.array(_parameter_array("joint_axes", self.joint_axes, (n, 3)))
        norms = np.linalg.norm(axes, axis=1)
        if np.any(norms < 1e-12):
            raise InvalidParameterError("joint_axes", axes.tolist(), "non-zero 3-vectors")
        set_(self, "joint_axes", _parameter_array("joint_axes", axes / norms[:, None], (n, 3)))
        set_(self, "coms", _parameter_array("coms", self.coms, (n, 3)))
        set_(self, "inertias", _parameter_array("inertias", self.inertias, (n, 3, 3)))
        for j, inertia in enumerate(self.inertias):
            _check_inertia(f"inertias[{j}]", inertia)
        set_(self, "base_motion", _base_motion(self.base_motion))
        base_mass = float(_parameter_array("base_mass", self.base_mass, ()))
        if base_mass < 0.0:
            raise InvalidParameterError("base_mass", base_mass, "a mass >= 0")
        set_(self, "base_mass", base_mass)
        set_(self, "base_com", _parameter_array("base_com", self.base_com, (3,)))
        set_(self, "base_inertia", _parameter_array("base_inertia", self.base_inertia, (3, 3)))
        _check_inertia("base_inertia", self.base_inertia)

    # ---------------------------------------------------------------- sizes
    @property
    def n_joints(self) -> int:
        """Number n of revolute joints (= number of moving bodies besides the base)."""
        return int(self.masses.shape[0])

    @property
    def n_base_dofs(self) -> int:
        """Velocity dimension of the base: 0 when fixed, 3 when the attitude is free."""
        return 3 if self.base_motion is BaseMotion.ATTITUDE else 0

    @property
    def nq(self) -> int:
        """Configuration dimension: n (fixed base) or n + 4 (quaternion [x, y, z, w] first)."""
        return self.n_joints + (4 if self.base_motion is BaseMotion.ATTITUDE else 0)

    @property
    def nv(self) -> int:
        """Velocity dimension: n (fixed base) or n + 3 (base-frame ω_B first)."""
        return self.n_joints + self.n_base_dofs

    def body_mass(self, body: int) -> float:
        """Mass of ``body`` (0 = base, 1..n) in [kg]."""
        return self.base_mass if body == 0 else float(self.masses[body - 1])

    def body_com(self, body: int) -> np.ndarray:
        """COM of ``body`` in its own frame in [m], shape (3,)."""
        return self.base_com if body == 0 else self.coms[body - 1]

    def body_inertia(self, body: int) -> np.ndarray:
        """Inertia of ``body`` about its COM in its own frame in [kg m^2], shape (3, 3)."""
        return self.base_inertia if body == 0 else self.inertias[body - 1]

    # ---------------------------------------------------------------- constructors
    @classmethod
    def from_arm(cls, arm: ArmParameters, base_motion: BaseMotion | str) -> KaneChain:
        """Build the chain from the parameter tables alone (no URDF involved).

        Joint 1 sits at ``arm.base.mount_position`` in the base frame, joint j+1 at
        ``arm.link.next_joint_position`` in link j's frame; all joint frames are aligned with
        the base frame at q = 0 (R_j = I). Link COM ``arm.link.com`` and inertia about the COM
        ``arm.link.inertia_com`` (Table 2, converted from the joint by the parallel-axis
        theorem). The base COM is the base frame's origin (the pivot) and its inertia is
        diag(``arm.base.inertia``).

        Args:
            arm: The arm's parameters (:mod:`hrsm.params`).
            base_motion: ``"fixed"`` or ``"attitude"``.

        Returns:
            The chain.
        """
        n = arm.n_links
        translations = np.tile(np.asarray(arm.link.next_joint_position, dtype=float), (n, 1))
        translations[0] = arm.base.mount_position
        return cls(
            joint_rotations=np.tile(np.eye(3), (n, 1, 1)),
            joint_translations=translations,
            joint_axes=arm.axes_array,
            masses=np.full(n, arm.link.mass),
            coms=np.tile(arm.link.com, (n, 1)),
            inertias=np.tile(arm.link.inertia_com, (n, 1, 1)),
            base_motion=_base_motion(base_motion),
            base_mass=arm.base.mass,
            base_com=np.zeros(3),
            base_inertia=np.diag(arm.base.inertia),
        )

    @classmethod
    def from_urdf(
        cls, path: str | os.PathLike[str], base_motion: BaseMotion | str = BaseMotion.FIXED
    ) -> KaneChain:
        """Build the chain from a URDF file, parsed with :mod:`xml.etree.ElementTree` only.

        From the root link the single chain of ``revolute``/``continuous`` joints is followed.
        Links hanging on ``fixed`` joints are lumped into the body they hang on: their
        placement is composed into the body frame, their inertia rotated (I_body = R I Rᵀ) and
        combined by the parallel-axis theorem about the common COM,
        I = Σ_i [I_i + m_i (|d_i|² E - d_i d_iᵀ)], d_i = c_i - c. A movable joint whose parent
        is a lumped link gets the composed placement, as in Pinocchio's URDF parser. The root
        body (and whatever is fixed to it) becomes the base.

        URDF conventions: ``<origin rpy>`` is R = Rz(y) Ry(p) Rx(r); the ``<axis>`` defaults to
        (1, 0, 0) and is normalised; an ``<inertial>`` defaults to mass 0; the ``<inertia>`` is
        about the COM in the ``<inertial><origin>`` frame. A ``continuous`` joint is treated as
        revolute with one angle (Pinocchio instead gives it nq = 2, [cos θ, sin θ]).

        Args:
            path: Path of the URDF file.
            base_motion: ``"fixed"`` (default) or ``"attitude"`` (spherical joint at the root
                link's frame origin, like ``pin.buildModelFromUrdf(path,
                pin.JointModelSpherical())``).

        Returns:
            The chain.

        Raises:
            UrdfError: unreadable or unsafe XML, unsupported joint types (prismatic, floating,
                planar), several roots, a cycle, or branching of the movable chain.
        """
        return _chain_from_urdf(Path(path), _base_motion(base_motion))


# --------------------------------------------------------------------------------------------
# URDF parsing (independent of Pinocchio)
# --------------------------------------------------------------------------------------------
_UNSAFE_XML = re.compile(r"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


class _Inertial(NamedTuple):
    mass: float
    com: np.ndarray  # (3,) in the link frame
    inertia: np.ndarray  # (3, 3) about the COM, link frame axes


def _floats(source: str, element: ET.Element | None, attribute: str, default: str) -> np.ndarray:
    text = default if element is None else element.get(attribute, default)
    try:
        values = np.array([float(token) for token in text.split()])
    except ValueError:
        raise UrdfError(source, f"<{element.tag} {attribute}='{text}'> is not numeric") from None
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise UrdfError(source, f"<{element.tag} {attribute}='{text}'>: expected 3 finite numbers")
    return values


def _origin(source: str, element: ET.Element) -> tuple[np.ndarray, np.ndarray]:
    """(R, p) of an element's ``<origin>`` child (identity when absent)."""
    origin = element.find("origin")
    xyz = _floats(source, origin, "xyz", "0 0 0")
    for axis, value in zip("xyz", xyz, strict=True):
        what = f"<{element.tag} name='{element.get('name', '')}'> origin {axis}"
        check_magnitude(source, what, float(value), MAX_LENGTH, "m")
    rpy = _floats(source, origin, "rpy", "0 0 0")
    return rpy_to_rotation(rpy), xyz


def _link_inertial(source: str, link: ET.Element) -> _Inertial:
    inertial = link.find("inertial")
    if inertial is None:
        return _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    mass_element = inertial.find("mass")
    try:
        mass = float(mass_element.get("value", "0")) if mass_element is not None else 0.0
    except ValueError:
        raise UrdfError(source, f"link '{link.get('name')}' has a non-numeric mass") from None
    if not math.isfinite(mass) or mass < 0.0:
        raise UrdfError(source, f"link '{link.get('name')}' has mass {mass!r}: expected >= 0")
    check_magnitude(source, f"link '{link.get('name')}' mass", mass, MAX_BODY_MASS, "kg")
    R, p = _origin(source, inertial)
    element = inertial.find("inertia")
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    try:
        ixx, ixy, ixz, iyy, iyz, izz = (
            float(element.get(name, "0")) if element is not None else 0.0 for name in names
        )
    except ValueError:
        raise UrdfError(source, f"link '{link.get('name')}' has a non-numeric inertia") from None
    inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if not np.all(np.isfinite(inertia)):
        raise UrdfError(source, f"link '{link.get('name')}' has a non-finite inertia")
    largest = float(np.max(np.abs(inertia)))
    check_magnitude(
        source, f"link '{link.get('name')}' inertia entry", largest, MAX_INERTIA, "kg m^2"
    )
    return _Inertial(mass, p, R @ inertia @ R.T)


def _lump(parts: list[tuple[float, np.ndarray, np.ndarray]]) -> _Inertial:
    """Combine (mass, COM, inertia about COM) triples, all in one frame, into one body."""
    mass = sum(m for m, _, _ in parts)
    if mass <= 0.0:
        return _Inertial(0.0, np.zeros(3), np.zeros((3, 3)))
    com = sum(m * c for m, c, _ in parts) / mass
    inertia = np.zeros((3, 3))
    for m, c, I_c in parts:
        d = c - com
        inertia += I_c + m * (float(d @ d) * np.eye(3) - np.outer(d, d))
    return _Inertial(mass, com, inertia)


def _chain_from_urdf(path: Path, base_motion: BaseMotion) -> KaneChain:
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise UrdfError(source, f"cannot be read ({error.strerror})") from None
    except UnicodeDecodeError:
        raise UrdfError(source, "is not UTF-8 text: expected a URDF (XML) file") from None
    match = _UNSAFE_XML.search(text)
    if match:
        raise UrdfError(source, f"contains '<!{match.group(1)}': not allowed in a URDF")
    check_link_count(text, source)
    try:
        robot = ET.fromstring(text)
    except ET.ParseError as error:
        raise UrdfError(source, f"is not well-formed XML ({error})") from None
    if robot.tag != "robot":
        raise UrdfError(source, f"root element is <{robot.tag}>: expected <robot>")

    links = {link.get("name"): link for link in robot.findall("link")}
    children: dict[str, list[ET.Element]] = {name: [] for name in links}
    child_links: set[str] = set()
    for joint in robot.findall("joint"):
        name = joint.get("name")
        kind = joint.get("type")
        if kind not in ("revolute", "continuous", "fixed"):
            raise UrdfError(
                source, f"joint '{name}' is of type '{kind}': expected revolute/continuous/fixed"
            )
        parent, child = joint.find("parent"), joint.find("child")
        if parent is None or child is None:
            raise UrdfError(source, f"joint '{name}' lacks a <parent> or <child>")
        parent_name, child_name = parent.get("link"), child.get("link")
        for link_name in (parent_name, child_name):
            if link_name not in links:
                raise UrdfError(source, f"joint '{name}' refers to unknown link '{link_name}'")
        if child_name in child_links:
            raise UrdfError(source, f"link '{child_name}' is the child of several joints")
        child_links.add(child_name)
        children[parent_name].append(joint)
    roots = [name for name in links if name not in child_links]
    if len(roots) != 1:
        raise UrdfError(source, f"has {len(roots)} root links {roots}: expected exactly one")

    def collect_body(
        link_name: str,
    ) -> tuple[
        list[tuple[float, np.ndarray, np.ndarray]], list[tuple[ET.Element, np.ndarray, np.ndarray]]
    ]:
        """Lump ``link_name`` and its fixed descendants; return mass parts and movable joints.

        Each movable joint comes with its placement (R, p) in the body frame (= the frame of
        ``link_name``).
        """
        parts = []
        movable = []
        stack = [(link_name, np.eye(3), np.zeros(3))]
        while stack:
            name, R_body_link, p_body_link = stack.pop()
            inertial = _link_inertial(source, links[name])
            parts.append(
                (
                    inertial.mass,
                    p_body_link + R_body_link @ inertial.com,
                    R_body_link @ inertial.inertia @ R_body_link.T,
                )
            )
            for joint in children[name]:
                R_origin, p_origin = _origin(source, joint)
                R = R_body_link @ R_origin
                p = p_body_link + R_body_link @ p_origin
                if joint.get("type") == "fixed":
                    stack.append((joint.find("child").get("link"), R, p))
                else:
                    movable.append((joint, R, p))
        return parts, movable

    base_parts, movable = collect_body(roots[0])
    base = _lump(base_parts)
    rotations, translations, axes, masses, coms, inertias = [], [], [], [], [], []
    while movable:
        if len(movable) > 1:
            names = [joint.get("name") for joint, _, _ in movable]
            raise UrdfError(
                source, f"the chain branches into the movable joints {names}: expected one chain"
            )
        joint, R, p = movable[0]
        axis = _floats(source, joint.find("axis"), "xyz", "1 0 0")
        if np.linalg.norm(axis) < 1e-12:
            raise UrdfError(source, f"joint '{joint.get('name')}' has a zero axis")
        parts, movable = collect_body(joint.find("child").get("link"))
        body = _lump(parts)
        rotations.append(R)
        translations.append(p)
        axes.append(axis / np.linalg.norm(axis))
        masses.append(body.mass)
        coms.append(body.com)
        inertias.append(body.inertia)
    if not masses:
        raise UrdfError(source, "has no revolute or continuous joint")
    return KaneChain(
        joint_rotations=np.array(rotations),
        joint_translations=np.array(translations),
        joint_axes=np.array(axes),
        masses=np.array(masses),
        coms=np.array(coms),
        inertias=np.array(inertias),
        base_motion=base_motion,
        base_mass=base.mass,
        base_com=base.com,
        base_inertia=base.inertia,
    )


# --------------------------------------------------------------------------------------------
# validation at the boundary
# --------------------------------------------------------------------------------------------
def _state_vector(name: str, value: npt.ArrayLike, size: int, allowed: str) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidStateError(name, value, allowed) from None
    if array.shape != (size,):
        raise InvalidStateError(name, value, f"{allowed}; got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InvalidStateError(name, value, f"{allowed}; got non-finite entries")
    return array


def _check_q(chain: KaneChain, q: npt.ArrayLike) -> np.ndarray:
    if chain.base_motion is BaseMotion.ATTITUDE:
        allowed = f"shape ({chain.nq},): base quaternion [x, y, z, w] then {chain.n_joints} angles"
    else:
        allowed = f"shape ({chain.nq},): {chain.n_joints} joint angles in [rad]"
    q = _state_vector("q", q, chain.nq, allowed)
    if chain.base_motion is BaseMotion.ATTITUDE:
        norm = float(np.linalg.norm(q[:4]))
        if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
            raise InvalidStateError(
                "q[0:4] (base quaternion [x, y, z, w])",
                q[:4].tolist(),
                f"a unit quaternion (|q| within {QUATERNION_NORM_TOLERANCE} of 1; got {norm})",
            )
    return q


def _check_u(chain: KaneChain, u: npt.ArrayLike, name: str = "u") -> np.ndarray:
    if chain.base_motion is BaseMotion.ATTITUDE:
        allowed = (
            f"shape ({chain.nv},): base angular velocity (base frame) then {chain.n_joints} rates"
        )
    else:
        allowed = f"shape ({chain.nv},): {chain.n_joints} joint rates in [rad/s]"
    return _state_vector(name, u, chain.nv, allowed)


def _check_body(chain: KaneChain, body: object) -> int:
    if isinstance(body, bool) or not isinstance(body, int | np.integer):
        raise InvalidParameterError("body", body, f"an integer in [0, {chain.n_joints}]")
    if not 0 <= int(body) <= chain.n_joints:
        raise InvalidParameterError("body", body, f"an integer in [0, {chain.n_joints}]")
    return int(body)


def _vector3(name: str, value: npt.ArrayLike) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, "three finite numbers") from None
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise InvalidParameterError(name, value, "three finite numbers")
    return array


# --------------------------------------------------------------------------------------------
# kinematics
# --------------------------------------------------------------------------------------------
class _Kinematics(NamedTuple):
    """Positions and orientations of every body at one configuration (world frame).

    rotations[j]: R_world_j, shape (n+1, 3, 3); origins[j]: o_j, body j's frame origin (the
    joint j origin for j >= 1, the pivot = world origin for j = 0), shape (n+1, 3);
    axes[j]: k_j = R_world_j a_j, world axis of joint j (axes[0] unused), shape (n+1, 3);
    coms[j]: world COM of body j, shape (n+1, 3).
    """

    rotations: np.ndarray
    origins: np.ndarray
    axes: np.ndarray
    coms: np.ndarray


def _kinematics(chain: KaneChain, q: np.ndarray) -> _Kinematics:
    n = chain.n_joints
    rotations = np.zeros((n + 1, 3, 3))
    origins = np.zeros((n + 1, 3))
    axes = np.zeros((n + 1, 3))
    coms = np.zeros((n + 1, 3))
    if chain.base_motion is BaseMotion.ATTITUDE:
        rotations[0] = quaternion_to_rotation(q[:4])
        angles = q[4:]
    else:
        rotations[0] = np.eye(3)
        angles = q
    coms[0] = rotations[0] @ chain.base_com
    for j in range(1, n + 1):
        R_parent = rotations[j - 1]
        origins[j] = origins[j - 1] + R_parent @ chain.joint_translations[j - 1]
        axis = chain.joint_axes[j - 1]
        rotations[j] = R_parent @ chain.joint_rotations[j - 1] @ _axis_angle(axis, angles[j - 1])
        axes[j] = rotations[j] @ axis
        coms[j] = origins[j] + rotations[j] @ chain.coms[j - 1]
    return _Kinematics(rotations, origins, axes, coms)


def forward_kinematics(chain: KaneChain, q: npt.ArrayLike) -> list[tuple[np.ndarray, np.ndarray]]:
    """Placement of every body frame in the world.

    R_world_j = R_world_{j-1} R_j Rot(a_j, θ_j), p_world_j = p_world_{j-1} + R_world_{j-1} p_j,
    starting from the base (R_world_0 = I when fixed, the quaternion's rotation when the
    attitude is free; p_world_0 = 0).

    Args:
        chain: The chain.
        q: Configuration, shape (nq,) (see the module docstring).

    Returns:
        ``[(R_world_body, p_world_body), ...]`` for body 0 (the base) to n; rotations of shape
        (3, 3), positions in [m] of shape (3,).
    """
    kin = _kinematics(chain, _check_q(chain, q))
    return [(kin.rotations[j].copy(), kin.origins[j].copy()) for j in range(chain.n_joints + 1)]


def _partial_angular(chain: KaneChain, kin: _Kinematics, body: int) -> np.ndarray:
    """ω^p of ``body``: column of joint i <= body is k_i; base columns are R_world_0."""
    omega_p = np.zeros((3, chain.nv))
    offset = chain.n_base_dofs
    if offset:
        omega_p[:, :3] = kin.rotations[0]  # ω = R_world_0 ω_B
    for i in range(1, body + 1):
        omega_p[:, offset + i - 1] = kin.axes[i]
    return omega_p


def _partial_linear(chain: KaneChain, kin: _Kinematics, body: int, point: np.ndarray) -> np.ndarray:
    """v^p of a world point fixed to ``body``: columns k_i × (r - o_i); base -[r]× R_world_0."""
    v_p = np.zeros((3, chain.nv))
    offset = chain.n_base_dofs
    if offset:
        v_p[:, :3] = -skew(point) @ kin.rotations[0]  # v = (R_world_0 ω_B) × r
    for i in range(1, body + 1):
        v_p[:, offset + i - 1] = np.cross(kin.axes[i], point - kin.origins[i])
    return v_p


def partial_angular_velocities(chain: KaneChain, q: npt.ArrayLike, body: int) -> np.ndarray:
    """Partial angular velocity matrix ω^p of a body, so that ω_body = ω^p u (world frame).

    Column of joint i is the world joint axis k_i = R_world_i a_i when joint i is between the
    base and the body (i <= body), else zero; for an attitude-free base the first three
    columns are R_world_0 (u holds ω_B in the base frame).

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        body: Body index, 0 (base) to n.

    Returns:
        ω^p, shape (3, nv), in [rad/s per unit of u].
    """
    body = _check_body(chain, body)
    return _partial_angular(chain, _kinematics(chain, _check_q(chain, q)), body)


def partial_velocities(
    chain: KaneChain, q: npt.ArrayLike, body: int, point_in_body: npt.ArrayLike
) -> np.ndarray:
    """Partial velocity matrix v^p of a point fixed to a body, so that v_point = v^p u.

    Column of joint i (i <= body) is k_i × (r - o_i), with r the point and o_i joint i's
    origin in the world; for an attitude-free base the first three columns are
    -[r]× R_world_0 (the pivot is the world origin).

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        body: Body index, 0 (base) to n.
        point_in_body: The point in the body's frame in [m], shape (3,).

    Returns:
        v^p, shape (3, nv), in [m/s per unit of u], world frame.
    """
    body = _check_body(chain, body)
    point_local = _vector3("point_in_body", point_in_body)
    kin = _kinematics(chain, _check_q(chain, q))
    point = kin.origins[body] + kin.rotations[body] @ point_local
    return _partial_linear(chain, kin, body, point)


# --------------------------------------------------------------------------------------------
# dynamics
# --------------------------------------------------------------------------------------------
def mass_matrix(chain: KaneChain, q: npt.ArrayLike) -> np.ndarray:
    """Generalised mass matrix, paper eq. (5).

    M = Σ_j [ m_j (v_j^p)ᵀ v_j^p + (ω_j^p)ᵀ I_j ω_j^p ], summed over the base (its partial
    velocities vanish when fixed) and bodies 1..n, with v_j^p the partial velocity of body j's
    COM and I_j = R_world_j I_j,body R_world_jᵀ its inertia about the COM in the world frame.

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).

    Returns:
        M, shape (nv, nv), symmetric positive (semi-)definite, in [kg m^2] for rotational
        speeds.
    """
    kin = _kinematics(chain, _check_q(chain, q))
    M = np.zeros((chain.nv, chain.nv))
    for j in range(chain.n_joints + 1):
        v_p = _partial_linear(chain, kin, j, kin.coms[j])
        omega_p = _partial_angular(chain, kin, j)
        R = kin.rotations[j]
        inertia_world = R @ chain.body_inertia(j) @ R.T
        M += chain.body_mass(j) * v_p.T @ v_p + omega_p.T @ inertia_world @ omega_p
    return M


class _Motion(NamedTuple):
    """Velocities and acceleration remainders of every body (world frame), index 0..n.

    omega[j]: ω_j; velocity_com[j]: v of body j's COM; alpha_t[j]: α_j^t;
    accel_com_t[j]: a_j^t of body j's COM.
    """

    omega: np.ndarray
    velocity_com: np.ndarray
    alpha_t: np.ndarray
    accel_com_t: np.ndarray


def _motion(chain: KaneChain, kin: _Kinematics, u: np.ndarray) -> _Motion:
    """Recursive velocities and acceleration remainders (the parts not proportional to u̇).

    Base: ω_0 = R_world_0 ω_B (zero when fixed); its remainder α_0^t = 0, because
    d/dt(R_world_0 ω_B) = R_world_0 ω̇_B + R_world_0 [ω_B]× ω_B = R_world_0 ω̇_B. The pivot
    (world origin) does not move. Then for j = 1..n, with d_j = o_j - o_{j-1} fixed in body
    j-1, r_j = c_j - o_j fixed in body j, and k_j fixed in body j-1 (so k̇_j = ω_{j-1} × k_j):

        ω_j       = ω_{j-1} + k_j θ̇_j
        α_j^t     = α_{j-1}^t + θ̇_j ω_{j-1} × k_j
        v_{o_j}   = v_{o_{j-1}} + ω_{j-1} × d_j
        a_{o_j}^t = a_{o_{j-1}}^t + α_{j-1}^t × d_j + ω_{j-1} × (ω_{j-1} × d_j)
        v_{c_j}   = v_{o_j} + ω_j × r_j
        a_{c_j}^t = a_{o_j}^t + α_j^t × r_j + ω_j × (ω_j × r_j)
    """
    n = chain.n_joints
    omega = np.zeros((n + 1, 3))
    alpha_t = np.zeros((n + 1, 3))
    velocity_origin = np.zeros((n + 1, 3))
    accel_origin_t = np.zeros((n + 1, 3))
    velocity_com = np.zeros((n + 1, 3))
    accel_com_t = np.zeros((n + 1, 3))
    offset = chain.n_base_dofs
    if offset:
        omega[0] = kin.rotations[0] @ u[:3]
    r0 = kin.coms[0] - kin.origins[0]
    velocity_com[0] = np.cross(omega[0], r0)
    accel_com_t[0] = np.cross(omega[0], np.cross(omega[0], r0))
    for j in range(1, n + 1):
        rate = u[offset + j - 1]
        k = kin.axes[j]
        d = kin.origins[j] - kin.origins[j - 1]
        omega[j] = omega[j - 1] + k * rate
        alpha_t[j] = alpha_t[j - 1] + rate * np.cross(omega[j - 1], k)
        velocity_origin[j] = velocity_origin[j - 1] + np.cross(omega[j - 1], d)
        accel_origin_t[j] = (
            accel_origin_t[j - 1]
            + np.cross(alpha_t[j - 1], d)
            + np.cross(omega[j - 1], np.cross(omega[j - 1], d))
        )
        r = kin.coms[j] - kin.origins[j]
        velocity_com[j] = velocity_origin[j] + np.cross(omega[j], r)
        accel_com_t[j] = (
            accel_origin_t[j] + np.cross(alpha_t[j], r) + np.cross(omega[j], np.cross(omega[j], r))
        )
    return _Motion(omega, velocity_com, alpha_t, accel_com_t)


def bias_forces(chain: KaneChain, q: npt.ArrayLike, u: npt.ArrayLike) -> np.ndarray:
    """Velocity-product generalised inertia forces F_t^I, paper eq. (6).

    F_t^I = Σ_j [ m_j (v_j^p)ᵀ a_j^t + (ω_j^p)ᵀ (I_j α_j^t + ω_j × I_j ω_j) ], with the
    acceleration remainders a_j^t, α_j^t computed by the recursion of ``_motion`` (no finite
    differences). With the sign convention M u̇ + F_t^I = F^A, this equals Pinocchio's
    ``rnea(model, data, q, u, 0)`` with zero gravity (the Coriolis and centrifugal terms).

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        u: Generalised speeds, shape (nv,).

    Returns:
        F_t^I, shape (nv,), in [N m] for rotational speeds.
    """
    q = _check_q(chain, q)
    u = _check_u(chain, u)
    kin = _kinematics(chain, q)
    motion = _motion(chain, kin, u)
    forces = np.zeros(chain.nv)
    for j in range(chain.n_joints + 1):
        v_p = _partial_linear(chain, kin, j, kin.coms[j])
        omega_p = _partial_angular(chain, kin, j)
        R = kin.rotations[j]
        inertia_world = R @ chain.body_inertia(j) @ R.T
        omega = motion.omega[j]
        moment = inertia_world @ motion.alpha_t[j] + np.cross(omega, inertia_world @ omega)
        forces += chain.body_mass(j) * v_p.T @ motion.accel_com_t[j] + omega_p.T @ moment
    return forces


def generalized_active_force(
    chain: KaneChain,
    q: npt.ArrayLike,
    forces: Sequence[tuple[int, npt.ArrayLike, npt.ArrayLike]] = (),
    moments: Sequence[tuple[int, npt.ArrayLike]] = (),
) -> np.ndarray:
    """Generalised active force of applied forces and moments, paper eq. (7).

    F^A = Σ_s (v_s^p)ᵀ F_s + Σ_t (ω_t^p)ᵀ T_t, with v_s^p the partial velocity of the point
    where F_s acts and ω_t^p the partial angular velocity of the body T_t acts on.

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        forces: ``(body, point_in_body, force_world)`` triples: body index 0..n, the point of
            application in the body's frame in [m], shape (3,), and the force in the world
            frame in [N], shape (3,).
        moments: ``(body, moment_world)`` pairs: body index 0..n and a pure moment in the
            world frame in [N m], shape (3,).

    Returns:
        F^A, shape (nv,), in [N m] for rotational speeds.
    """
    kin = _kinematics(chain, _check_q(chain, q))
    total = np.zeros(chain.nv)
    for index, (body, point_in_body, force) in enumerate(forces):
        body = _check_body(chain, body)
        point_local = _vector3(f"forces[{index}] point", point_in_body)
        force = _vector3(f"forces[{index}] force", force)
        point = kin.origins[body] + kin.rotations[body] @ point_local
        total += _partial_linear(chain, kin, body, point).T @ force
    for index, (body, moment) in enumerate(moments):
        body = _check_body(chain, body)
        moment = _vector3(f"moments[{index}] moment", moment)
        total += _partial_angular(chain, kin, body).T @ moment
    return total


def forward_dynamics(
    chain: KaneChain, q: npt.ArrayLike, u: npt.ArrayLike, tau: npt.ArrayLike
) -> np.ndarray:
    """Generalised accelerations from eq. (4): u̇ = M⁻¹ (τ - F_t^I).

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        u: Generalised speeds, shape (nv,).
        tau: Generalised force F^A, shape (nv,): for an attitude-free base the first three
            entries are the moment on the base in the base frame [N m], then the joint
            torques [N m]. Use :func:`generalized_active_force` to map external loads.

    Returns:
        u̇, shape (nv,) (base angular acceleration in the base frame, then joint accelerations
        in [rad/s^2]); equal to Pinocchio's ``aba(model, data, q, u, tau)``.
    """
    q = _check_q(chain, q)
    u = _check_u(chain, u)
    try:
        tau_array = np.asarray(tau, dtype=float)
    except (TypeError, ValueError):
        raise InvalidParameterError("tau", tau, f"shape ({chain.nv},), finite") from None
    if tau_array.shape != (chain.nv,) or not np.all(np.isfinite(tau_array)):
        raise InvalidParameterError("tau", tau, f"shape ({chain.nv},), finite")
    return np.linalg.solve(mass_matrix(chain, q), tau_array - bias_forces(chain, q, u))


def kinetic_energy(chain: KaneChain, q: npt.ArrayLike, u: npt.ArrayLike) -> float:
    """Kinetic energy T = Σ_j ½ (m_j |v_{c_j}|² + ω_jᵀ I_j ω_j) in [J].

    Velocities come from the recursion of ``_motion`` (not from M), so that the identity
    T = ½ uᵀ M u is a genuine test.

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        u: Generalised speeds, shape (nv,).

    Returns:
        T in [J].
    """
    q = _check_q(chain, q)
    u = _check_u(chain, u)
    kin = _kinematics(chain, q)
    motion = _motion(chain, kin, u)
    energy = 0.0
    for j in range(chain.n_joints + 1):
        R = kin.rotations[j]
        inertia_world = R @ chain.body_inertia(j) @ R.T
        v, omega = motion.velocity_com[j], motion.omega[j]
        energy += 0.5 * (chain.body_mass(j) * float(v @ v) + float(omega @ inertia_world @ omega))
    return energy


def angular_momentum_about_origin(
    chain: KaneChain, q: npt.ArrayLike, u: npt.ArrayLike
) -> np.ndarray:
    """Angular momentum about the world origin (the base pivot), world frame.

    H_O = Σ_j [ m_j c_j × v_{c_j} + I_j ω_j ], base included, with c_j the world COM.
    With no external loads and the base joint unactuated it is conserved.

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        u: Generalised speeds, shape (nv,).

    Returns:
        H_O in [kg m^2/s], shape (3,).
    """
    q = _check_q(chain, q)
    u = _check_u(chain, u)
    kin = _kinematics(chain, q)
    motion = _motion(chain, kin, u)
    momentum = np.zeros(3)
    for j in range(chain.n_joints + 1):
        R = kin.rotations[j]
        inertia_world = R @ chain.body_inertia(j) @ R.T
        momentum += chain.body_mass(j) * np.cross(kin.coms[j], motion.velocity_com[j])
        momentum += inertia_world @ motion.omega[j]
    return momentum


def integrate_configuration(
    chain: KaneChain, q: npt.ArrayLike, u: npt.ArrayLike, dt: float
) -> np.ndarray:
    """Move a configuration along constant speeds u for a time dt (Pinocchio's ``integrate``).

    Joint angles: θ ← θ + θ̇ dt. Base quaternion (attitude base): q_B ← q_B ⊗ exp(ω_B dt),
    right multiplication because ω_B is expressed in the base frame, with
    exp(φ) = [sin(|φ|/2) φ/|φ|, cos(|φ|/2)] in [x, y, z, w] order; the result is normalised.

    Args:
        chain: The chain.
        q: Configuration, shape (nq,).
        u: Generalised speeds, shape (nv,).
        dt: Time step in [s] (any finite sign).

    Returns:
        The new configuration, shape (nq,).
    """
    q = _check_q(chain, q)
    u = _check_u(chain, u)
    if isinstance(dt, bool) or not isinstance(dt, int | float | np.floating | np.integer):
        raise InvalidParameterError("dt", dt, "a finite number of seconds")
    if not math.isfinite(float(dt)):
        raise InvalidParameterError("dt", dt, "a finite number of seconds")
    dt = float(dt)
    q_new = q.copy()
    offset = chain.n_base_dofs
    if offset:
        quaternion = _quaternion_product(q[:4] / np.linalg.norm(q[:4]), _quaternion_exp(u[:3] * dt))
        q_new[:4] = quaternion / np.linalg.norm(quaternion)
        q_new[4:] = q[4:] + u[3:] * dt
    else:
        q_new = q + u * dt
    return q_new
