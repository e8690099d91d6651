"""The arm's dynamics and kinematics at one measured state, computed once per control period.

:class:`ArmKinematics` runs Pinocchio once per state (CRBA, RNEA, joint Jacobians, frame
placements, on its own ``pin.Data``) and hands the control laws what they read from it:

* the joint block M = M_θθ of the mass matrix (symmetric) and its :class:`MassSolver`, shared
  by every projector and pseudo-inverse of the period (one Cholesky factorisation);
* the bias forces h(q, q̇) on the joints;
* the world axis segments of the links (start = the link's joint, end = the next joint),
  for one link or, in one pass over the joint placements, for all;
* Σ J_pᵀ f for forces f at points p on links (:meth:`ArmKinematics.point_forces_torque`).

The last one uses the joints' world Jacobians (Pinocchio's WORLD convention: the spatial
velocity of the body point at the world origin) instead of one frame Jacobian per link. For a
force f at point p on link k, the world wrench about the origin is w = [f; p × f] and

    J_pᵀ f = Σ_{joints j moving link k} J_j,worldᵀ w,

so all the forces of a period map to torques with one (n_joints, n_forces) support matrix
product, whatever the number of links they act on.
"""

from __future__ import annotations

import itertools

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.control.gains import index_or_slice
from hrsm.control.projection import MassSolver
from hrsm.geometry import cross_rows
from hrsm.model.robot import Robot

__all__ = ["ArmKinematics"]


_ONES6 = np.ones(6)


class ArmKinematics:
    """M, h, link axes and point-force torques of the arm at one state (module docstring).

    Call :meth:`update` with the measured (q, q̇), then read the attributes and methods; they
    describe that state until the next :meth:`update`.

    Args:
        robot: The arm (its model; its own ``data`` is left untouched).

    Attributes:
        model: The Pinocchio model.
        data: The Pinocchio data of this object (placements and Jacobians of the last update).
        frames: Frame id of each link (``link_frame_ids``).
        M: Joint block of the mass matrix [kg m²], shape (n, n), symmetric.
        mass: Its :class:`MassSolver` (property).
        h: Bias forces C(q, q̇) q̇ (and gravity, if any) on the joints [N m], shape (n,).
    """

    def __init__(self, robot: Robot) -> None:
        model = robot.model
        self.model = model
        self.data = model.createData()
        self.frames = list(robot.link_frame_ids)
        self.n = robot.n_links
        self._joint_v = robot.joint_v_indices.copy()
        self._joint_block = index_or_slice(self._joint_v)
        self._upper = np.triu(np.ones((model.nv, model.nv), dtype=bool))
        self._next_joint = np.asarray(robot.arm.link.next_joint_position, dtype=float)
        # A chain whose link frames sit at their joints and whose next joint (and the tip) sits
        # at next_joint_position (the generated URDFs): link k ends where link k + 1 starts.
        parents = [model.frames[frame].parentJoint for frame in self.frames]
        tip = model.frames[robot.tip_frame_id]
        placements = [model.jointPlacements[joint] for joint in parents[1:]] + [tip.placement]
        self._chain = (
            all(model.frames[frame].placement.isIdentity() for frame in self.frames)
            and all(model.parents[b] == a for a, b in itertools.pairwise(parents))
            and tip.parentJoint == parents[-1]
            and all(
                placement.rotation.tolist() == np.eye(3).tolist()
                and placement.translation.tolist() == self._next_joint.tolist()
                for placement in placements
            )
        )
        self._link_joints = parents
        self._tip_frame = robot.tip_frame_id
        self._zero_acceleration = np.zeros(model.nv)
        # support[j, k] = 1 when arm joint j moves link k (its frame's parent joint)
        v_to_joint = {int(model.idx_vs[i]): i for i in range(1, model.njoints)}
        arm_joints = [v_to_joint[int(index)] for index in self._joint_v]
        self._support = np.zeros((self.n, self.n))
        for k, frame in enumerate(self.frames):
            moving = set(model.supports[model.frames[frame].parentJoint])
            for j, joint in enumerate(arm_joints):
                if joint in moving:
                    self._support[j, k] = 1.0
        self.M = np.eye(self.n)
        self.h = np.zeros(self.n)
        self._mass: MassSolver | None = None
        self._starts: np.ndarray | None = None
        self._ends: np.ndarray | None = None
        self._world_jacobian_t: np.ndarray | None = None
        self._selection: tuple[np.ndarray, np.ndarray] | None = None

    def update(self, q: np.ndarray, v: np.ndarray) -> None:
        """Compute everything at (q, q̇) (shapes (nq,), (nv,), already checked)."""
        model, data = self.model, self.data
        upper = pin.crba(model, data, q)  # the upper triangle is filled
        M_full = np.where(self._upper, upper, upper.T)
        block = self._joint_block
        if isinstance(block, slice):
            self.M = np.ascontiguousarray(M_full[block, block])
        else:
            self.M = M_full[np.ix_(block, block)]
        self._mass = None
        self.h = pin.rnea(model, data, q, v, self._zero_acceleration)[self._joint_block]
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        self._starts = self._ends = None
        self._world_jacobian_t = None

    @property
    def mass(self) -> MassSolver:
        """The :class:`MassSolver` of M (made at the first use in a period, then shared)."""
        if self._mass is None:
            self._mass = MassSolver(self.M)
        return self._mass

    # ------------------------------------------------------------------ link axes
    def link_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """World start (joint) and end (next joint) of every link's axis [m], (n, 3) each."""
        if self._starts is None or self._ends is None:
            data = self.data
            if self._chain:  # the joint origins and the tip
                joints = data.oMi.tolist()
                points = [joints[joint].translation for joint in self._link_joints]
                points.append(data.oMf[self._tip_frame].translation)
                chain = np.array(points)
                chain.flags.writeable = False
                self._starts, self._ends = chain[:-1], chain[1:]
            else:
                frames = data.oMf.tolist()
                H = np.array([frames[frame].homogeneous for frame in self.frames])
                self._starts = np.ascontiguousarray(H[:, :3, 3])
                self._ends = H[:, :3, :3] @ self._next_joint + self._starts
        return self._starts, self._ends

    def link_axis(self, link: int) -> tuple[np.ndarray, np.ndarray]:
        """World start and end of the axis of one link (1-based) [m], shape (3,) each."""
        if self._starts is not None and self._ends is not None:
            return self._starts[link - 1], self._ends[link - 1]
        placement = self.data.oMf[self.frames[link - 1]]
        return np.asarray(placement.translation), np.asarray(placement.act(self._next_joint))

    # ------------------------------------------------------------------ forces at points
    @property
    def world_jacobian(self) -> np.ndarray:
        """Joint columns of the world Jacobian (WORLD convention), shape (6, n)."""
        if self._world_jacobian_t is None:
            self._world_jacobian_t = np.ascontiguousarray(self.data.J[:, self._joint_block].T)
        return self._world_jacobian_t.T

    def point_forces_torque(
        self, links: npt.ArrayLike, points: npt.ArrayLike, forces: npt.ArrayLike
    ) -> np.ndarray:
        """Σ J_pᵀ f [N m], shape (n,), for world forces f at world points p on links.

        Equal to :func:`hrsm.control.avoidance.link_wrench_torque` with the links'
        world-aligned frame Jacobians. A read-only ``links`` array is taken as a fixed set (the
        self-collision pairs): the support columns it selects are kept for the next call with
        the same array.

        Args:
            links: 0-based link index of each force, shape (m,).
            points: Application points [m], (m, 3).
            forces: World forces [N], (m, 3).
        """
        links = np.asarray(links, dtype=int)
        cached = self._selection
        if cached is not None and cached[0] is links:
            selection = cached[1]
        else:  # which joints move each force's link, (n, m)
            selection = self._support[:, links.reshape(-1)]
            if not links.flags.writeable:  # a fixed set of links (e.g. self-collision pairs)
                self._selection = (links, selection)
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        forces = np.asarray(forces, dtype=float).reshape(-1, 3)
        wrenches = np.concatenate((forces, cross_rows(points, forces)), axis=1)  # about origin
        on_joint = selection @ wrenches  # (n, 6): the wrench each joint carries
        return (on_joint * self.world_jacobian.T) @ _ONES6  # J_jᵀ (wrench on joint j)
