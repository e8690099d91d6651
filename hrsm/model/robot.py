"""The :class:`Robot`: one object that owns the Pinocchio model, its data and the capsules.

Configuration and velocity layout (Pinocchio's):
    * fixed base: ``q = [θ1 … θn]``, ``v = [θ̇1 … θ̇n]``.
    * attitude-free base: ``q = [qx, qy, qz, qw, θ1 … θn]`` (unit quaternion of the base in
      the world, Pinocchio's ``[x, y, z, w]`` order), ``v = [ω_B, θ̇1 … θ̇n]`` with ω_B the base
      angular velocity **expressed in the base frame** (spherical joint convention). The base
      frame's origin, its centre of mass, is the fixed pivot at the world origin.

Gravity is zero (orbit), set explicitly.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.model.geometry import link_capsules_geometry_model
from hrsm.model.loading import (
    BASE_JOINT_NAME,
    build_pinocchio_model,
    read_urdf_text,
    validate_model,
)
from hrsm.model.urdf import generate_urdf
from hrsm.params import ArmParameters, BaseMotion, paper_arm

__all__ = ["Robot", "RobotSummary"]


@dataclass(frozen=True)
class RobotSummary:
    """A few numbers describing a loaded robot (printed by ``make demo``)."""

    name: str
    base_motion: str
    n_links: int
    nq: int
    nv: int
    link_mass_kg: float
    arm_mass_kg: float
    base_mass_kg: float
    total_mass_kg: float
    reach_m: float
    n_frames: int
    n_capsules: int
    mass_matrix_condition: float

    def lines(self) -> list[str]:
        """Human-readable lines."""
        return [
            f"{self.name} ({self.base_motion} base): {self.n_links} links, nq = {self.nq}, "
            f"nv = {self.nv}",
            f"  masses: link {self.link_mass_kg:g} kg, arm {self.arm_mass_kg:g} kg, "
            f"base {self.base_mass_kg:g} kg, total {self.total_mass_kg:g} kg",
            f"  reach {self.reach_m:g} m, {self.n_frames} frames, {self.n_capsules} capsules",
            f"  cond(M) at q = 0: {self.mass_matrix_condition:.4g}",
        ]


class Robot:
    """The arm on its base, with Pinocchio model/data and coal capsule geometry.

    Build it from parameters (:meth:`from_params`, :meth:`paper`) or a URDF file
    (:meth:`from_urdf`). Kinematic quantities in ``data`` and ``geometry_data`` are fresh
    after :meth:`update`; every other method that takes ``q`` updates what it needs itself.

    Attributes:
        arm: The parameters the robot was built from.
        base_motion: Fixed or attitude-free base.
        model, data: Pinocchio model and data (zero gravity).
        geometry_model, geometry_data: One capsule per link (object j-1 is link j).
        link_frame_ids: Frame id of each link body frame ``link_j``, in link order.
        tip_frame_id: Frame id of ``tip``, the far end of the last link.
        base_frame_id: Frame id of the ``base`` body.
        joint_v_indices: Index in v of joint j (``joint_v_indices[j - 1]``), shape (n_links,).
        joint_q_indices: Index in q of joint j, shape (n_links,).
        base_v_slice: Slice of v holding ω_B (empty for a fixed base).
    """

    def __init__(
        self,
        arm: ArmParameters,
        base_motion: BaseMotion | str = BaseMotion.FIXED,
        urdf_text: str | None = None,
        source: str = "<generated>",
    ) -> None:
        try:
            self.base_motion = BaseMotion(base_motion)
        except ValueError:
            raise InvalidParameterError(
                "base_motion", base_motion, "'fixed' or 'attitude'"
            ) from None
        self.arm = arm
        text = generate_urdf(arm) if urdf_text is None else urdf_text
        self.model = build_pinocchio_model(text, self.base_motion, source)
        validate_model(self.model, source, expected_axes=arm.axes_array)
        self.data = self.model.createData()
        self.link_frame_ids = [self._frame_id(f"link_{j}") for j in range(1, arm.n_links + 1)]
        self.tip_frame_id = self._frame_id("tip")
        self.base_frame_id = self._frame_id("base")
        joint_ids = [self.model.getJointId(f"joint_{j}") for j in range(1, arm.n_links + 1)]
        self.joint_v_indices = np.array([self.model.idx_vs[i] for i in joint_ids])
        self.joint_q_indices = np.array([self.model.idx_qs[i] for i in joint_ids])
        self.base_v_slice = slice(0, 3) if self.base_motion is BaseMotion.ATTITUDE else slice(0, 0)
        self.geometry_model = link_capsules_geometry_model(arm, self.model, self.link_frame_ids)
        self.geometry_data = pin.GeometryData(self.geometry_model)

    # ---------------------------------------------------------------- constructors
    @classmethod
    def from_params(
        cls, arm: ArmParameters, base_motion: BaseMotion | str = BaseMotion.FIXED
    ) -> Robot:
        """Build from parameters through the generated URDF (in memory)."""
        return cls(arm, base_motion)

    @classmethod
    def paper(cls, scenario: int, base_motion: BaseMotion | str | None = None) -> Robot:
        """The paper's robot of scenario 1 or 2, from its URDF generated in memory.

        The text is the one committed as ``urdf/hrsm_scenario{1,2}.urdf`` (``hrsm urdf
        --check`` holds them equal), so no file is read: an installed hrsm builds the same
        model with or without a repository around it.

        Args:
            scenario: 1 (Table 1 axes) or 2 (Table 4 axes).
            base_motion: Defaults to the paper's: fixed in scenario 1, attitude-free in 2.
        """
        arm = paper_arm(scenario)
        if base_motion is None:
            base_motion = BaseMotion.FIXED if scenario == 1 else BaseMotion.ATTITUDE
        return cls(arm, base_motion, source=f"hrsm_scenario{scenario}.urdf (generated)")

    @classmethod
    def from_urdf(
        cls,
        path: str | os.PathLike[str],
        arm: ArmParameters,
        base_motion: BaseMotion | str = BaseMotion.FIXED,
    ) -> Robot:
        """Load a URDF file describing ``arm`` (validated against ``arm``'s axes)."""
        return cls(arm, base_motion, read_urdf_text(path), str(Path(path)))

    def _frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise InvalidParameterError("frame", name, "a frame of the URDF")
        return int(self.model.getFrameId(name))

    # ---------------------------------------------------------------- sizes and states
    @property
    def n_links(self) -> int:
        """Number of links (and revolute joints)."""
        return self.arm.n_links

    @property
    def nq(self) -> int:
        """Configuration size."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Velocity size."""
        return int(self.model.nv)

    def neutral(self) -> np.ndarray:
        """The straight arm with the base at identity, shape (nq,)."""
        return pin.neutral(self.model)

    def configuration(
        self,
        joint_angles: npt.ArrayLike,
        base_quaternion: npt.ArrayLike | None = None,
    ) -> np.ndarray:
        """Assemble q from joint angles [rad] (n_links,) and a base quaternion [x, y, z, w]."""
        angles = np.atleast_1d(np.asarray(joint_angles, dtype=float))
        if angles.shape != (self.n_links,):
            raise InvalidStateError(
                "joint_angles", angles.shape, f"shape ({self.n_links},) for {self.n_links} links"
            )
        q = self.neutral()
        q[self.joint_q_indices] = angles
        if self.base_motion is BaseMotion.ATTITUDE and base_quaternion is not None:
            quaternion = np.asarray(base_quaternion, dtype=float)
            if quaternion.shape != (4,):
                raise InvalidStateError("base_quaternion", quaternion, "4 numbers [x, y, z, w]")
            q[:4] = quaternion
        return self.check_configuration(q)

    def random_configuration(
        self, rng: np.random.Generator, angle_range: float = np.pi
    ) -> np.ndarray:
        """A random q: joint angles uniform in ±angle_range [rad], a uniform random attitude."""
        q = self.neutral()
        q[self.joint_q_indices] = rng.uniform(-angle_range, angle_range, self.n_links)
        if self.base_motion is BaseMotion.ATTITUDE:
            quaternion = rng.normal(size=4)
            q[:4] = quaternion / np.linalg.norm(quaternion)
        return q

    def check_configuration(self, q: npt.ArrayLike) -> np.ndarray:
        """Return q as a float array, or raise InvalidStateError (shape, finiteness, unit quat)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise InvalidStateError("q", q.shape, f"shape ({self.nq},)")
        if not np.all(np.isfinite(q)):
            raise InvalidStateError("q", q.tolist(), "finite values")
        if self.base_motion is BaseMotion.ATTITUDE:
            norm = float(np.linalg.norm(q[:4]))
            if abs(norm - 1.0) > 1e-6:
                raise InvalidStateError(
                    "q[0:4] (base quaternion)", q[:4].tolist(), f"a unit quaternion (norm {norm})"
                )
        return q

    def check_velocity(self, v: npt.ArrayLike, name: str = "v") -> np.ndarray:
        """Return v as a float array, or raise InvalidStateError."""
        v = np.asarray(v, dtype=float)
        if v.shape != (self.nv,):
            raise InvalidStateError(name, v.shape, f"shape ({self.nv},)")
        if not np.all(np.isfinite(v)):
            raise InvalidStateError(name, v.tolist(), "finite values")
        return v

    def v_indices(self, joints: Iterable[int]) -> np.ndarray:
        """Indices in v of the given joints (1-based, the paper's numbering)."""
        joints = list(joints)
        for joint in joints:
            if isinstance(joint, bool) or not isinstance(joint, int | np.integer):
                raise InvalidParameterError("joint", joint, f"an integer in 1..{self.n_links}")
            if not 1 <= joint <= self.n_links:
                raise InvalidParameterError("joint", joint, f"an integer in 1..{self.n_links}")
        return self.joint_v_indices[np.asarray(joints, dtype=int) - 1]

    # ---------------------------------------------------------------- kinematics & dynamics
    def update(self, q: npt.ArrayLike, v: npt.ArrayLike | None = None) -> None:
        """Refresh joint and frame placements, joint Jacobians and capsule placements at q.

        With v, the joint velocities in ``data`` are fresh too (for point velocities).
        """
        q = self.check_configuration(q)
        if v is None:
            pin.forwardKinematics(self.model, self.data, q)
        else:
            pin.forwardKinematics(self.model, self.data, q, self.check_velocity(v))
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry_model, self.geometry_data)

    def mass_matrix(self, q: npt.ArrayLike) -> np.ndarray:
        """Joint-space mass matrix M(q) [kg m^2 / kg], symmetric, shape (nv, nv). CRBA."""
        M = pin.crba(self.model, self.data, self.check_configuration(q))
        return np.triu(M) + np.triu(M, 1).T

    def bias_forces(self, q: npt.ArrayLike, v: npt.ArrayLike) -> np.ndarray:
        """Velocity-product forces h(q, v) = C(q, v) v, shape (nv,). RNEA with zero acceleration.

        Gravity is zero, so this is the paper's F_t^I of eq. (4).
        """
        q = self.check_configuration(q)
        v = self.check_velocity(v)
        return pin.rnea(self.model, self.data, q, v, np.zeros(self.nv)).copy()

    def forward_dynamics(
        self, q: npt.ArrayLike, v: npt.ArrayLike, tau: npt.ArrayLike
    ) -> np.ndarray:
        """Accelerations M⁻¹(τ − h), shape (nv,). ABA."""
        q = self.check_configuration(q)
        v = self.check_velocity(v)
        tau = self.check_velocity(tau, "tau")
        return pin.aba(self.model, self.data, q, v, tau).copy()

    def link_transforms_world(self, q: npt.ArrayLike) -> list[pin.SE3]:
        """World placement of every link frame at q (link order)."""
        pin.framesForwardKinematics(self.model, self.data, self.check_configuration(q))
        return [self.data.oMf[i].copy() for i in self.link_frame_ids]

    def summary(self) -> RobotSummary:
        """Sizes, masses and cond(M) at the neutral configuration."""
        q = self.neutral()
        M = self.mass_matrix(q)
        link_mass = self.arm.link.mass
        arm_mass = self.arm.total_mass
        return RobotSummary(
            name=self.arm.name,
            base_motion=self.base_motion.value,
            n_links=self.n_links,
            nq=self.nq,
            nv=self.nv,
            link_mass_kg=link_mass,
            arm_mass_kg=arm_mass,
            base_mass_kg=self.arm.base.mass,
            total_mass_kg=arm_mass + self.arm.base.mass,
            reach_m=self.n_links * self.arm.link.length,
            n_frames=int(self.model.nframes),
            n_capsules=len(self.geometry_model.geometryObjects),
            mass_matrix_condition=float(np.linalg.cond(M)),
        )

    def __repr__(self) -> str:
        return (
            f"Robot({self.arm.name!r}, base_motion={self.base_motion.value!r}, "
            f"n_links={self.n_links}, nq={self.nq}, nv={self.nv})"
        )

    @property
    def base_joint_id(self) -> int | None:
        """Pinocchio joint id of the spherical base joint (None for a fixed base)."""
        if self.base_motion is BaseMotion.FIXED:
            return None
        return int(self.model.getJointId(BASE_JOINT_NAME))
