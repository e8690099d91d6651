"""Point kinematics of :class:`~hrsm.control.state.ControlState` that only the tests read.

Both are the direct forms the compiled laws are checked against (the conventions are
:mod:`hrsm.control.state`'s module docstring): a frame Jacobian shifted to a world point, and
Σ J_pᵀ f of world forces at world points on the links through the joints' world Jacobians.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.control.state import ControlState
from hrsm.errors import InvalidParameterError
from hrsm.geometry import cross_rows

__all__ = ["frame_point_jacobian", "point_forces_torque"]


def frame_point_jacobian(state: ControlState, frame: int, point_world: npt.ArrayLike) -> np.ndarray:
    """[linear velocity of the body point at ``point_world``; ω] (world), shape (6, nv).

    The frame's LOCAL_WORLD_ALIGNED Jacobian shifted to the point: J_lin − [r]× J_ang with
    r = point − frame origin.

    Raises:
        InvalidParameterError: ``point_world`` is not three finite numbers.
    """
    point = np.asarray(point_world, dtype=float)
    if point.shape != (3,) or not all(map(math.isfinite, point.tolist())):
        raise InvalidParameterError("point_world", point.tolist(), "three finite numbers [m]")
    J = np.array(pin.getFrameJacobian(state.model, state.data, frame, pin.LOCAL_WORLD_ALIGNED))
    rx, ry, rz = (point - state.data.oMf[frame].translation).tolist()
    wx, wy, wz = J[3], J[4], J[5]
    J[0] -= ry * wz - rz * wy  # J_lin −= r × J_ang, column by column
    J[1] -= rz * wx - rx * wz
    J[2] -= rx * wy - ry * wx
    return J


def point_forces_torque(
    state: ControlState, links: npt.ArrayLike, points: npt.ArrayLike, forces: npt.ArrayLike
) -> np.ndarray:
    """Σ J_pᵀ f [N m] on the arm joints, shape (n_links,), of world forces at world points.

    One :attr:`~hrsm.control.state.ControlState.support` product, whatever the number of
    links: the wrench [f; p × f] about the origin each joint carries, through its world
    Jacobian column.

    Args:
        state: The robot at the state of its last update.
        links: 0-based link index of each force, shape (m,).
        points: Application points [m], (m, 3).
        forces: World forces [N], (m, 3).
    """
    links = np.asarray(links, dtype=int).reshape(-1)
    selection = state.support[:, links]  # which joints move each force's link, (n, m)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    forces = np.asarray(forces, dtype=float).reshape(-1, 3)
    wrenches = np.concatenate((forces, cross_rows(points, forces)), axis=1)
    on_joint = selection @ wrenches  # (n, 6): the wrench each joint carries
    return np.sum(on_joint * state.world_jacobian.T, axis=1)  # J_jᵀ (wrench on joint j)
