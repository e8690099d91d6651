"""The collision barriers' per-tick arithmetic in compiled calls (numba), one call per step.

* :func:`capsule_distances_kernel`: the closest points of every candidate capsule pair of a
  :class:`~hrsm.control.qp.barrier_pairs.CapsulePairs` (the compiled segment kernel
  :func:`hrsm.geometry.closest_points_of_segment_stack_into`, which the paper controller's
  avoidance uses too) and their surface distances.
* :func:`select_pairs_kernel`: the pairs closer than the influence distance that are local
  minima along the chain and have a direction (what ``CapsulePairs.rows`` keeps).
* :func:`barrier_rows_kernel`: the rows of :func:`hrsm.control.qp.constraints.distance_barrier`
  for the kept pairs, from the joints' world Jacobians (Pinocchio's ``data.J``) and the joints'
  motions at v̇ = 0 (:meth:`hrsm.control.state.ControlState.joint_motion`).

The array forms (:func:`hrsm.geometry.closest_points_of_segment_stack`,
:func:`~hrsm.control.qp.constraints.distance_barrier` through
:meth:`~hrsm.control.state.ControlState.normal_rows`) stay the reference:
``tests/test_qp_kernels.py`` holds these equal to them to 1e-12 on seeded states.
They replaced ~25 numpy calls per barrier and tick (about a third of the cascade's scenario-1
tick, measured with benchmarks/bench_qp.py).

Units: [m], [m/s], [m/s²].
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from hrsm.geometry import closest_points_of_segment_stack_into
from hrsm.jit import njit

__all__ = [
    "barrier_rows_kernel",
    "capsule_distances_kernel",
    "gather_witness_kernel",
    "joint_column_support",
    "select_pairs_kernel",
]

#: |p_a − p_b| below which a pair has no direction (its axes cross: a deep overlap) [m].
DIRECTION_TOLERANCE = 1e-12


def joint_column_support(model: pin.Model) -> np.ndarray:
    """support[j, c] = 1 when velocity column c moves joint j's body (0 for the world, j = 0).

    The columns Pinocchio's ``getJointJacobian(model, data, j, WORLD)`` copies from
    ``data.J`` (those of the joints supporting j); the others are zero.

    Returns:
        Shape (njoints, nv), float 0/1, read-only.
    """
    support = np.zeros((model.njoints, model.nv))
    for joint in range(1, model.njoints):
        for parent in model.supports[joint]:
            if parent == 0:
                continue
            start = int(model.idx_vs[parent])
            support[joint, start : start + int(model.nvs[parent])] = 1.0
    support.flags.writeable = False
    return support


@njit(cache=True)
def capsule_distances_kernel(
    starts: np.ndarray,
    ends: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    n_obstacle_pairs: int,
    offsets: np.ndarray,
    segments: np.ndarray,
    points: np.ndarray,
    distances: np.ndarray,
) -> None:
    """Closest points on the axes and surface distances d = ‖p_a − p_b‖ − r_a − r_b.

    Args:
        starts: World start of each link's axis [m], (n_links, 3).
        ends: World end of each link's axis [m], (n_links, 3).
        first: 0-based link a of each pair, (n_pairs,) int.
        second: 0-based link b of each link-link pair (ignored for the first
            ``n_obstacle_pairs``), (n_pairs,) int.
        n_obstacle_pairs: The first pairs are link-obstacle ones: their b segment (the
            obstacle's axis) is already in ``segments[2:]``.
        offsets: r_a + r_b [m], (n_pairs,).
        segments: Work array [a0, a1, b0, b1], (4, n_pairs, 3); rows 2-3 of the obstacle
            pairs hold the obstacles' axes.
        points: Output [p_a, p_b] [m], (2, n_pairs, 3).
        distances: Output d [m], (n_pairs,).
    """
    for k in range(first.shape[0]):
        i = first[k]
        for axis in range(3):
            segments[0, k, axis] = starts[i, axis]
            segments[1, k, axis] = ends[i, axis]
        if k >= n_obstacle_pairs:
            j = second[k]
            for axis in range(3):
                segments[2, k, axis] = starts[j, axis]
                segments[3, k, axis] = ends[j, axis]
    closest_points_of_segment_stack_into(segments, points)
    for k in range(first.shape[0]):
        gx = points[0, k, 0] - points[1, k, 0]
        gy = points[0, k, 1] - points[1, k, 1]
        gz = points[0, k, 2] - points[1, k, 2]
        distances[k] = math.sqrt(gx * gx + gy * gy + gz * gz) - offsets[k]


@njit(cache=True)
def select_pairs_kernel(
    points: np.ndarray,
    distances: np.ndarray,
    neighbours: np.ndarray,
    influence: float,
    chain_minima: bool,
    selected: np.ndarray,
) -> int:
    """The pairs with d < influence (local minima along the chain) that have a direction.

    Args:
        points: [p_a, p_b] [m], (2, n_pairs, 3).
        distances: d [m], (n_pairs,).
        neighbours: The pairs one link over along the chain, −1 for none, (n_pairs, 4) int.
        influence: [m].
        chain_minima: Keep only local minima (d not above any neighbour's; a NaN is not).
        selected: Output, the kept pairs' indices in increasing order, (n_pairs,) int.

    Returns:
        The number of kept pairs (the first entries of ``selected``).
    """
    count = 0
    for k in range(distances.shape[0]):
        d = distances[k]
        if not d < influence:
            continue
        if chain_minima:
            minimum = True
            for c in range(neighbours.shape[1]):
                other = neighbours[k, c]
                if other >= 0 and not d <= distances[other]:
                    minimum = False
            if not minimum:
                continue
        gx = points[0, k, 0] - points[1, k, 0]
        gy = points[0, k, 1] - points[1, k, 1]
        gz = points[0, k, 2] - points[1, k, 2]
        if not math.sqrt(gx * gx + gy * gy + gz * gz) >= DIRECTION_TOLERANCE:
            continue
        selected[count] = k
        count += 1
    return count


@njit(cache=True)
def gather_witness_kernel(
    points: np.ndarray,
    selected: np.ndarray,
    joints_a: np.ndarray,
    joints_b: np.ndarray,
    offsets: np.ndarray,
    out_joints_a: np.ndarray,
    out_points_a: np.ndarray,
    out_joints_b: np.ndarray,
    out_points_b: np.ndarray,
    out_normals: np.ndarray,
    out_offsets: np.ndarray,
) -> None:
    """The kept pairs' witness rows: joints, points, unit normals (p_a − p_b) / ‖p_a − p_b‖.

    Args:
        points: [p_a, p_b] of every candidate pair [m], (2, n_pairs, 3).
        selected: The kept pairs (:func:`select_pairs_kernel`), (m,) int.
        joints_a: Joint id of every pair's a, (n_pairs,) int.
        joints_b: Joint id of every pair's b (0: the world), (n_pairs,) int.
        offsets: r_a + r_b of every pair [m], (n_pairs,).
        out_joints_a: Output, (m,) int.
        out_points_a: Output [m], (m, 3).
        out_joints_b: Output, (m,) int.
        out_points_b: Output [m], (m, 3).
        out_normals: Output, (m, 3).
        out_offsets: Output [m], (m,).
    """
    for row in range(selected.shape[0]):
        k = selected[row]
        gx = points[0, k, 0] - points[1, k, 0]
        gy = points[0, k, 1] - points[1, k, 1]
        gz = points[0, k, 2] - points[1, k, 2]
        norm = math.sqrt(gx * gx + gy * gy + gz * gz)
        out_normals[row, 0] = gx / norm
        out_normals[row, 1] = gy / norm
        out_normals[row, 2] = gz / norm
        for axis in range(3):
            out_points_a[row, axis] = points[0, k, axis]
            out_points_b[row, axis] = points[1, k, axis]
        out_joints_a[row] = joints_a[k]
        out_joints_b[row] = joints_b[k]
        out_offsets[row] = offsets[k]


@njit(cache=True)
def _rate_drift(
    motion: np.ndarray, px: float, py: float, pz: float, nx: float, ny: float, nz: float
) -> tuple[float, float]:
    """(nᵀ ṗ, nᵀ J̇_p v) of the body point p, motion [v_o, ω, a_o, α] (4, 3) of its body."""
    wx, wy, wz = motion[1, 0], motion[1, 1], motion[1, 2]
    vx = motion[0, 0] + (wy * pz - wz * py)
    vy = motion[0, 1] + (wz * px - wx * pz)
    vz = motion[0, 2] + (wx * py - wy * px)
    ex, ey, ez = motion[3, 0], motion[3, 1], motion[3, 2]
    acc_x = motion[2, 0] + (ey * pz - ez * py) + (wy * vz - wz * vy)
    acc_y = motion[2, 1] + (ez * px - ex * pz) + (wz * vx - wx * vz)
    acc_z = motion[2, 2] + (ex * py - ey * px) + (wx * vy - wy * vx)
    return nx * vx + ny * vy + nz * vz, nx * acc_x + ny * acc_y + nz * acc_z


@njit(cache=True)
def barrier_rows_kernel(
    jacobian: np.ndarray,
    support: np.ndarray,
    joints_a: np.ndarray,
    points_a: np.ndarray,
    motions_a: np.ndarray,
    joints_b: np.ndarray,
    points_b: np.ndarray,
    motions_b: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    k1: float,
    k2: float,
    d_safe: float,
    G: np.ndarray,
    h: np.ndarray,
) -> None:
    """The rows −J_rel v̇ ≤ nᵀ(J̇_a v − J̇_b v) + k₁ ḋ + k₂ (d − d_safe) of m witness pairs.

    J_rel = nᵀ (J_a − J_b), J_p = J_j[:3] − [p]× J_j[3:] (so nᵀ J_p = nᵀ J_j[:3] − (n × p)ᵀ
    J_j[3:]); ṗ = v_o + ω × p; J̇_p v = a_o + α × p + ω × ṗ; d = nᵀ (p_a − p_b) − offset
    (:func:`~hrsm.control.qp.constraints.distance_barrier`).

    Args:
        jacobian: ``data.J``: every joint's column of the WORLD Jacobians, (6, nv).
        support: :func:`joint_column_support`, (njoints, nv).
        joints_a: Joint id carrying each point a (0: the world), (m,) int.
        points_a: Witness points a, world [m], (m, 3).
        motions_a: [v_o, ω, a_o, α] of each a's joint at v̇ = 0 (zeros for the world), (m, 4, 3).
        joints_b: Joint ids of the points b, (m,) int.
        points_b: Witness points b [m], (m, 3).
        motions_b: Motions of b's joints, (m, 4, 3).
        normals: Unit normals from b to a, (m, 3).
        offsets: Subtracted from nᵀ(p_a − p_b) [m], (m,).
        k1: [1/s].
        k2: [1/s²].
        d_safe: [m].
        G: Output rows, (m, nx); its first nv columns are written, the rest left as given.
        h: Output bounds, (m,).
    """
    nv = jacobian.shape[1]
    for k in range(normals.shape[0]):
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        ja, jb = joints_a[k], joints_b[k]
        ax, ay, az = points_a[k, 0], points_a[k, 1], points_a[k, 2]
        bx, by, bz = points_b[k, 0], points_b[k, 1], points_b[k, 2]
        # n × p: the moment arm of the rotational columns
        max_, may, maz = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax
        mbx, mby, mbz = ny * bz - nz * by, nz * bx - nx * bz, nx * by - ny * bx
        for c in range(nv):
            row_a = 0.0
            if support[ja, c] != 0.0:
                row_a = (nx * jacobian[0, c] + ny * jacobian[1, c] + nz * jacobian[2, c]) - (
                    max_ * jacobian[3, c] + may * jacobian[4, c] + maz * jacobian[5, c]
                )
            row_b = 0.0
            if support[jb, c] != 0.0:
                row_b = (nx * jacobian[0, c] + ny * jacobian[1, c] + nz * jacobian[2, c]) - (
                    mbx * jacobian[3, c] + mby * jacobian[4, c] + mbz * jacobian[5, c]
                )
            G[k, c] = -(row_a - row_b)
        rate_a, drift_a = _rate_drift(motions_a[k], ax, ay, az, nx, ny, nz)
        rate_b, drift_b = _rate_drift(motions_b[k], bx, by, bz, nx, ny, nz)
        gap = (nx * (ax - bx) + ny * (ay - by) + nz * (az - bz)) - offsets[k]
        h[k] = (drift_a - drift_b) + k1 * (rate_a - rate_b) + k2 * (gap - d_safe)
