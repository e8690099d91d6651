"""The paper's tables, and every value it leaves open, as typed and validated data.

This module is the single source of truth for physical parameters. Tables 1, 2, 3 and 4 of
Chihi, Ben Hassine, Hu, "Segmented Hybrid Impedance Control for Hyper-Redundant Space
Manipulators", Appl. Sci. 2025, 15(3), 1133 are transcribed here once; the URDF generator,
the Pinocchio model, the Kane reference and the contact model all read them from here.

Values the paper does not give are defined beside the paper's, each with the reason for the
choice in the field's comment. Units are SI throughout (m, kg, s, N, rad).

Conventions:
    * Link frame j is the frame of joint j (the joint that carries body j). At q = 0 all link
      frames are aligned with the base frame; link j's next joint sits at
      ``link.next_joint_position`` (0.2 m along the local y axis).
    * Quaternions follow Pinocchio: ``[x, y, z, w]``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from hrsm.errors import HrsmWarning, InvalidParameterError
from hrsm.validation import Vector3, check_com_inertia, finite, positive, vector3

__all__ = [
    "PAPER_LINK",
    "SCENARIO1_AXES",
    "SCENARIO2_AXES",
    "TABLE3_MATERIAL",
    "ArmParameters",
    "BaseMotion",
    "BaseParameters",
    "ContactMaterial",
    "LinkParameters",
    "axes_from_letters",
    "chain_arm",
    "paper_arm",
]

_AXIS_LETTERS: dict[str, Vector3] = {
    "x": (1.0, 0.0, 0.0),
    "y": (0.0, 1.0, 0.0),
    "z": (0.0, 0.0, 1.0),
}

#: Table 1, joint rotation axes of scenario 1 (joints 1..24). Joints 6-14 turn about z: the
#: planar run that winds around the truss.
SCENARIO1_AXES = "xzxzxz" + "zzzzzzzz" + "xzxz" + "yzxzxz"
#: Table 4, joint rotation axes of scenario 2 (joints 1..24). Joints 14-24 turn about z: the
#: "virtual end-effector" that winds around the object.
SCENARIO2_AXES = "yzxzxzxzxzxzx" + "z" * 11


def axes_from_letters(letters: str) -> tuple[Vector3, ...]:
    """Turn a string such as ``"xzxz"`` into joint axes, one letter per joint.

    Args:
        letters: One of ``x``, ``y``, ``z`` per joint (case-insensitive).

    Returns:
        A tuple of unit 3-vectors, one per joint.
    """
    axes = []
    for index, letter in enumerate(letters.lower()):
        if letter not in _AXIS_LETTERS:
            raise InvalidParameterError(f"joint_axes[{index}]", letter, "one of 'x', 'y', 'z'")
        axes.append(_AXIS_LETTERS[letter])
    return tuple(axes)


# --------------------------------------------------------------------------------------------
# the link (Table 2)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class LinkParameters:
    """Geometry and mass of one link (Table 2: identical for all links).

    Attributes:
        mass: Link mass in [kg]. Table 2.
        first_moment: First moment of mass m*c in [kg m], link frame. Table 2; the centre of
            mass is ``first_moment / mass`` = [0, 0.16154, 0] m.
        inertia_at_joint: Principal moments (Ixx, Iyy, Izz) in [kg m^2] **about the link frame's
            origin (the joint)**, link frame axes. Table 2. This is the Kane/Hu convention that
            pairs an inertia with a first moment; see :attr:`inertia_com` for the COM value.
        next_joint_position: Position of the next joint in this link's frame in [m]. Table 2
            ("installation location"): links are 0.2 m long along local y.
        capsule_radius: Radius of the link's contact capsule in [m]. Not in the paper: chosen
            0.05 m because Table 2's axial moment 0.0027 = m r^2 / 2 gives r = 0.053 m.
    """

    mass: float = 1.95
    first_moment: Vector3 = (0.0, 0.315, 0.0)
    inertia_at_joint: Vector3 = (0.0582, 0.0027, 0.056)
    next_joint_position: Vector3 = (0.0, 0.2, 0.0)
    capsule_radius: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive("link.mass", self.mass))
        object.__setattr__(self, "first_moment", vector3("link.first_moment", self.first_moment))
        object.__setattr__(
            self, "inertia_at_joint", vector3("link.inertia_at_joint", self.inertia_at_joint)
        )
        object.__setattr__(
            self,
            "next_joint_position",
            vector3("link.next_joint_position", self.next_joint_position),
        )
        object.__setattr__(
            self, "capsule_radius", positive("link.capsule_radius", self.capsule_radius)
        )
        if float(np.linalg.norm(self.next_joint_position)) <= 0.0:
            raise InvalidParameterError(
                "link.next_joint_position", self.next_joint_position, "a non-zero vector"
            )
        check_com_inertia("link.inertia_at_joint", self.inertia_com)

    @property
    def com(self) -> np.ndarray:
        """Centre of mass c = first_moment / mass in [m], link frame, shape (3,)."""
        return np.asarray(self.first_moment) / self.mass

    @property
    def length(self) -> float:
        """Joint-to-joint length in [m]."""
        return float(np.linalg.norm(self.next_joint_position))

    @property
    def inertia_origin(self) -> np.ndarray:
        """Inertia about the joint (link-frame origin) in [kg m^2], shape (3, 3)."""
        return np.diag(self.inertia_at_joint)

    @property
    def inertia_com(self) -> np.ndarray:
        """Inertia about the centre of mass in [kg m^2], shape (3, 3).

        Parallel-axis theorem: I_c = I_O - m (|c|^2 I - c c^T). For Table 2 this is
        diag(0.00731, 0.0027, 0.00511).
        """
        c = self.com
        return self.inertia_origin - self.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))


#: Table 2, the paper's link.
PAPER_LINK = LinkParameters()


# --------------------------------------------------------------------------------------------
# the base (satellite), not given by the paper
# --------------------------------------------------------------------------------------------
class BaseMotion(StrEnum):
    """How the satellite base may move.

    ``FIXED``: welded to the world (scenario 1). ``ATTITUDE``: position fixed, attitude free and
    actively controlled, modelled with a spherical root joint at the base's centre of mass
    (paper §2; scenario 2).
    """

    FIXED = "fixed"
    ATTITUDE = "attitude"


@dataclass(frozen=True)
class BaseParameters:
    """The satellite base B1. The paper gives none of these values.

    Attributes:
        mass: [kg]. Chosen 400 kg: "a few hundred kg" (spec §1), a small servicing satellite.
        inertia: Principal moments about the base COM in [kg m^2]. Chosen 100 kg m^2 each: a
            uniform 1.2 m cube of 400 kg has 96 kg m^2; the spec asks for order 10^2.
        half_extent: Half side of the base's cube in [m], for display and contact. Chosen 0.6 m
            (a 1.2 m cube).
        mount_position: Position of joint 1 in the base frame in [m]. Chosen on the centre of
            the +y face, (0, 0.6, 0), so that the straight arm extends along +y.
    """

    mass: float = 400.0
    inertia: Vector3 = (100.0, 100.0, 100.0)
    half_extent: float = 0.6
    mount_position: Vector3 = (0.0, 0.6, 0.0)

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass", positive("base.mass", self.mass))
        object.__setattr__(self, "inertia", vector3("base.inertia", self.inertia))
        object.__setattr__(self, "half_extent", positive("base.half_extent", self.half_extent))
        object.__setattr__(
            self, "mount_position", vector3("base.mount_position", self.mount_position)
        )
        check_com_inertia("base.inertia", np.diag(self.inertia))


# --------------------------------------------------------------------------------------------
# the arm: link count, axes, limits
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ArmParameters:
    """A serial chain of identical links on a base.

    Attributes:
        n_links: Number of links and revolute joints (24 in the paper).
        joint_axes: Rotation axis of each joint in its joint frame, ``n_links`` 3-vectors.
            Tables 1 and 4. Non-unit axes are normalised with an :class:`HrsmWarning`.
        link: The link, identical for every joint (Table 2).
        base: The satellite (not in the paper).
        joint_position_limit: Symmetric joint range +-limit in [rad]. Not in the paper: chosen
            150 deg, a typical mechanical stop for snake-arm joints; wrapping a cylinder with
            ten 0.2 m links needs only about 40 deg per joint.
        joint_velocity_limit: [rad/s]. Not in the paper: chosen pi rad/s, far above the paper's
            desired joint rates (Figs. 8, 17, below 0.5 rad/s).
        joint_torque_limit: Actuator saturation in [N m]. Not in the paper: chosen 1000 N m so
            that the limit does not alter the paper's controller. The paper's force law
            (K_fp = 15) needs transients of ~300 N m at first contact on the truss (measured
            in scenario 1); a 100 N m limit saturated it and made the contact unstable.
        name: Robot name, used for the URDF.
    """

    n_links: int
    joint_axes: tuple[Vector3, ...]
    link: LinkParameters = field(default_factory=LinkParameters)
    base: BaseParameters = field(default_factory=BaseParameters)
    joint_position_limit: float = math.radians(150.0)
    joint_velocity_limit: float = math.pi
    joint_torque_limit: float = 1000.0
    name: str = "hrsm"

    def __post_init__(self) -> None:
        if isinstance(self.n_links, bool) or not isinstance(self.n_links, int | np.integer):
            raise InvalidParameterError("n_links", self.n_links, "an integer >= 1")
        if self.n_links < 1:
            raise InvalidParameterError("n_links", self.n_links, "an integer >= 1")
        object.__setattr__(self, "n_links", int(self.n_links))
        axes = tuple(self.joint_axes)
        if len(axes) != self.n_links:
            raise InvalidParameterError(
                "joint_axes",
                f"{len(axes)} axes",
                f"one axis per link ({self.n_links} axes, since n_links = {self.n_links})",
            )
        normalised = []
        for index, axis in enumerate(axes):
            vector = np.asarray(vector3(f"joint_axes[{index}]", axis))
            norm = float(np.linalg.norm(vector))
            if norm < 1e-12:
                raise InvalidParameterError(f"joint_axes[{index}]", axis, "a non-zero 3-vector")
            if abs(norm - 1.0) > 1e-12:
                warnings.warn(
                    f"joint_axes[{index}] = {tuple(vector)} has norm {norm:.6g}; normalised",
                    HrsmWarning,
                    stacklevel=3,
                )
            unit = vector / norm
            normalised.append((float(unit[0]), float(unit[1]), float(unit[2])))
        object.__setattr__(self, "joint_axes", tuple(normalised))
        for name in ("joint_position_limit", "joint_velocity_limit", "joint_torque_limit"):
            object.__setattr__(self, name, positive(name, getattr(self, name)))
        if not isinstance(self.name, str) or not self.name.isidentifier():
            raise InvalidParameterError("name", self.name, "a non-empty identifier string")

    @property
    def axes_array(self) -> np.ndarray:
        """Joint axes as an array of shape (n_links, 3)."""
        return np.asarray(self.joint_axes)

    @property
    def total_mass(self) -> float:
        """Mass of the links, without the base, in [kg]."""
        return self.n_links * self.link.mass


def paper_arm(scenario: int) -> ArmParameters:
    """The paper's 24-link arm with the joint axes of scenario 1 (Table 1) or 2 (Table 4)."""
    if scenario not in (1, 2):
        raise InvalidParameterError("scenario", scenario, "1 or 2")
    letters = SCENARIO1_AXES if scenario == 1 else SCENARIO2_AXES
    return ArmParameters(
        n_links=24, joint_axes=axes_from_letters(letters), name=f"hrsm_scenario{scenario}"
    )


def chain_arm(n_links: int, pattern: str = "xz") -> ArmParameters:
    """A chain of ``n_links`` paper links whose axes repeat ``pattern`` (for scaling studies)."""
    if isinstance(n_links, bool) or not isinstance(n_links, int) or n_links < 1:
        raise InvalidParameterError("n_links", n_links, "an integer >= 1")
    if not pattern:
        raise InvalidParameterError("pattern", pattern, "a non-empty string of x, y, z")
    letters = (pattern * (n_links // len(pattern) + 1))[:n_links]
    return ArmParameters(
        n_links=n_links, joint_axes=axes_from_letters(letters), name=f"hrsm_chain{n_links}"
    )


# --------------------------------------------------------------------------------------------
# contact materials (Table 3)
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ContactMaterial:
    """Contact law parameters (Table 3), for the Flores normal force and Stribeck friction.

    Attributes:
        robot_elastic_modulus: E1 of the robot surface (hard rubber) in [Pa]. Table 3.
        robot_poisson_ratio: nu1 of the robot surface, dimensionless. Table 3.
        target_elastic_modulus: E2 of the target surface (aluminium alloy) in [Pa]. Table 3.
        target_poisson_ratio: nu2 of the target surface. Table 3.
        force_exponent: n of eq. (9). Table 3 (1.5, Hertz).
        restitution: Coefficient of restitution Cr of eq. (10), in (0, 1]. Table 3.
        dynamic_friction: mu_d. Table 3.
        static_friction: mu_s >= mu_d. Table 3.
        stribeck_exponent: delta_s. Table 3.
        stribeck_velocity: v_s in [m/s]. Table 3.
    """

    robot_elastic_modulus: float = 7.84e6
    robot_poisson_ratio: float = 0.47
    target_elastic_modulus: float = 70.0e9
    target_poisson_ratio: float = 0.3
    force_exponent: float = 1.5
    restitution: float = 0.7
    dynamic_friction: float = 0.2
    static_friction: float = 0.4
    stribeck_exponent: float = 2.0
    stribeck_velocity: float = 0.1

    def __post_init__(self) -> None:
        for name in (
            "robot_elastic_modulus",
            "target_elastic_modulus",
            "force_exponent",
            "stribeck_exponent",
            "stribeck_velocity",
        ):
            object.__setattr__(self, name, positive(f"material.{name}", getattr(self, name)))
        for name in ("robot_poisson_ratio", "target_poisson_ratio"):
            value = finite(f"material.{name}", getattr(self, name))
            if not 0.0 <= value < 0.5:
                raise InvalidParameterError(f"material.{name}", value, "a number in [0, 0.5)")
            object.__setattr__(self, name, value)
        restitution = finite("material.restitution", self.restitution)
        if not 0.0 < restitution <= 1.0:
            raise InvalidParameterError("material.restitution", restitution, "a number in (0, 1]")
        object.__setattr__(self, "restitution", restitution)
        mu_d = finite("material.dynamic_friction", self.dynamic_friction)
        mu_s = finite("material.static_friction", self.static_friction)
        if mu_d < 0.0:
            raise InvalidParameterError("material.dynamic_friction", mu_d, "a number >= 0")
        if mu_s < mu_d:
            raise InvalidParameterError(
                "material.static_friction", mu_s, f"a number >= dynamic_friction ({mu_d})"
            )
        object.__setattr__(self, "dynamic_friction", mu_d)
        object.__setattr__(self, "static_friction", mu_s)

    @property
    def effective_modulus(self) -> float:
        """Hertz effective modulus E* in [Pa]: 1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2."""
        return 1.0 / (
            (1.0 - self.robot_poisson_ratio**2) / self.robot_elastic_modulus
            + (1.0 - self.target_poisson_ratio**2) / self.target_elastic_modulus
        )


#: Table 3, the paper's contact materials.
TABLE3_MATERIAL = ContactMaterial()
