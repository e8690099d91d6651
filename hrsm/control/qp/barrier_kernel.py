"""The collision barriers' per-tick arithmetic in compiled calls (numba), one call per step.

* :func:`capsule_distances_kernel`: the closest points of every candidate capsule pair of a
  :class:`~hrsm.control.qp.barrier_pairs.CapsulePairs` (the compiled segment kernel
  :func:`hrsm.geometry.closest_points_of_segment_stack_into`, eq. (8)) and their surface
  distances d = ‖p_a − p_b‖ − r_a − r_b.
* :func:`select_pairs_kernel`: the pairs closer than the influence distance that are local
  minima along the chain and have a direction.
* :func:`gather_witness_kernel`: the kept pairs as witness rows (points, unit normals).
* :func:`barrier_rows_kernel`: the rows of a
  :class:`~hrsm.control.qp.constraints.DistanceBarrier` for the witness rows, from Pinocchio's
  joint Jacobians and their rates (:class:`~hrsm.control.qp.point_kernel.JointKinematics`).

The pairs' fixed tables are a :class:`PairsParams`, their buffers a :class:`PairsWork`. The
array forms (:func:`hrsm.geometry.closest_points_of_segment_stack`, and
``tests/reference/qp_barrier.py``, through Pinocchio's joint Jacobian per point) are the
reference:
``tests/test_qp_kernels.py`` holds these equal to them to 1e-12 on seeded states.

Units: [m], [m/s], [m/s²].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from hrsm.control.qp.point_kernel import JointKinematics, body_motion, point_motion
from hrsm.geometry import closest_points_of_segment_stack_into
from hrsm.jit import njit

__all__ = [
    "BarrierParams",
    "PairsParams",
    "PairsWork",
    "barrier_rows_kernel",
    "capsule_distances_kernel",
    "gather_witness_kernel",
    "select_pairs_kernel",
]

#: |p_a − p_b| below which a pair has no direction (its axes cross: a deep overlap) [m].
DIRECTION_TOLERANCE = 1e-12


class PairsParams(NamedTuple):
    """A :class:`~hrsm.control.qp.barrier_pairs.CapsulePairs`' fixed tables (n_pairs pairs).

    Attributes:
        first: 0-based link a of each pair, (n_pairs,) int.
        second: 0-based link b of each link-link pair (ignored for the obstacle pairs).
        n_obstacle_pairs: The first pairs are link-obstacle ones (their b is an obstacle's axis,
            held in the work's ``segments[2:]``).
        offsets: r_a + r_b [m], (n_pairs,).
        neighbours: The pairs one link over along the chain, −1 for none, (n_pairs, 4) int.
        influence: Surface distance below which a pair is kept [m].
        chain_minima: Keep only local minima along the chain (d not above any neighbour's).
    """

    first: np.ndarray
    second: np.ndarray
    n_obstacle_pairs: int
    offsets: np.ndarray
    neighbours: np.ndarray
    influence: float
    chain_minima: bool


class PairsWork(NamedTuple):
    """The pairs' buffers.

    Attributes:
        segments: [a0, a1, b0, b1], (4, n_pairs, 3); rows 2-3 of the obstacle pairs hold the
            obstacles' axes.
        points: [p_a, p_b] on the axes [m], (2, n_pairs, 3).
        distances: d [m], (n_pairs,).
        selected: The kept pairs' indices in increasing order, (n_pairs,) int.
    """

    segments: np.ndarray
    points: np.ndarray
    distances: np.ndarray
    selected: np.ndarray


class BarrierParams(NamedTuple):
    """The barrier's gains: k₁ [1/s], k₂ [1/s²], d_safe [m] (``DistanceBarrier``)."""

    k1: float
    k2: float
    d_safe: float


@njit(cache=True)
def capsule_distances_kernel(
    params: PairsParams, work: PairsWork, starts: np.ndarray, ends: np.ndarray
) -> None:
    """Closest points on the axes (``work.points``) and surface distances (``work.distances``).

    Args:
        params: The pairs' :class:`PairsParams` (or their struct).
        work: Their :class:`PairsWork`.
        starts: World start of each link's axis [m], (n_links, 3).
        ends: World end of each link's axis [m], (n_links, 3).
    """
    first, segments, points = params.first, work.segments, work.points
    for k in range(first.shape[0]):
        i = first[k]
        for axis in range(3):
            segments[0, k, axis] = starts[i, axis]
            segments[1, k, axis] = ends[i, axis]
        if k >= params.n_obstacle_pairs:
            j = params.second[k]
            for axis in range(3):
                segments[2, k, axis] = starts[j, axis]
                segments[3, k, axis] = ends[j, axis]
    closest_points_of_segment_stack_into(segments, points)
    for k in range(first.shape[0]):
        work.distances[k] = _gap_norm(points, k) - params.offsets[k]


@njit(cache=True)
def _gap_norm(points: np.ndarray, k: int) -> float:
    """‖p_a − p_b‖ of pair k."""
    gx = points[0, k, 0] - points[1, k, 0]
    gy = points[0, k, 1] - points[1, k, 1]
    gz = points[0, k, 2] - points[1, k, 2]
    return math.sqrt(gx * gx + gy * gy + gz * gz)


@njit(cache=True)
def select_pairs_kernel(params: PairsParams, work: PairsWork) -> int:
    """The pairs with d < influence (local minima along the chain) that have a direction.

    Returns:
        The number of kept pairs (the first entries of ``work.selected``).
    """
    distances, neighbours = work.distances, params.neighbours
    count = 0
    for k in range(distances.shape[0]):
        d = distances[k]
        if not d < params.influence:
            continue
        if params.chain_minima:
            minimum = True
            for c in range(neighbours.shape[1]):
                other = neighbours[k, c]
                if other >= 0 and not d <= distances[other]:
                    minimum = False
            if not minimum:
                continue
        if not _gap_norm(work.points, k) >= DIRECTION_TOLERANCE:
            continue
        work.selected[count] = k
        count += 1
    return count


@njit(cache=True)
def gather_witness_kernel(
    params: PairsParams,
    work: PairsWork,
    joints_a: np.ndarray,
    joints_b: np.ndarray,
    out: object,
) -> None:
    """The kept pairs' witness rows: joints, points, unit normals (p_a − p_b) / ‖p_a − p_b‖.

    Args:
        params: The pairs' :class:`PairsParams`.
        work: Their :class:`PairsWork` after :func:`select_pairs_kernel`.
        joints_a: Joint id of every pair's a, (n_pairs,) int.
        joints_b: Joint id of every pair's b (0: the world), (n_pairs,) int.
        out: Output :class:`~hrsm.control.qp.constraints.WitnessRows` of m kept pairs.
    """
    points = work.points
    for row in range(out.offsets.shape[0]):
        k = work.selected[row]
        norm = _gap_norm(points, k)
        for axis in range(3):
            out.normals[row, axis] = (points[0, k, axis] - points[1, k, axis]) / norm
            out.points_a[row, axis] = points[0, k, axis]
            out.points_b[row, axis] = points[1, k, axis]
        out.joints_a[row] = joints_a[k]
        out.joints_b[row] = joints_b[k]
        out.offsets[row] = params.offsets[k]


@njit(cache=True)
def barrier_rows_kernel(
    params: BarrierParams,
    witness: object,
    kinematics: JointKinematics,
    G: np.ndarray,
    h: np.ndarray,
) -> None:
    """The rows −J_rel v̇ ≤ nᵀ(J̇_a v − J̇_b v) + k₁ ḋ + k₂ (d − d_safe) of m witness pairs.

    J_rel = nᵀ (J_a − J_b), J_p = J_j[:3] − [p]× J_j[3:] (so nᵀ J_p = nᵀ J_j[:3] − (n × p)ᵀ
    J_j[3:]); ṗ = v_o + ω × p; J̇_p v = a_o + α × p + ω × ṗ; d = nᵀ (p_a − p_b) − offset
    (:class:`~hrsm.control.qp.constraints.DistanceBarrier`).

    Args:
        params: The gains (:class:`BarrierParams` or their struct).
        witness: The :class:`~hrsm.control.qp.constraints.WitnessRows` of m pairs.
        kinematics: The state's :class:`~hrsm.control.qp.point_kernel.JointKinematics`.
        G: Output rows, (m, nx); its first nv columns are written, the rest left as given.
        h: Output bounds, (m,).
    """
    J, support = kinematics.J, kinematics.support
    normals, points_a, points_b = witness.normals, witness.points_a, witness.points_b
    motion_a, motion_b = np.zeros((6, 2)), np.zeros((6, 2))
    for k in range(normals.shape[0]):
        nx, ny, nz = normals[k, 0], normals[k, 1], normals[k, 2]
        ja, jb = witness.joints_a[k], witness.joints_b[k]
        ax, ay, az = points_a[k, 0], points_a[k, 1], points_a[k, 2]
        bx, by, bz = points_b[k, 0], points_b[k, 1], points_b[k, 2]
        # n × p: the moment arm of the rotational columns
        max_, may, maz = ny * az - nz * ay, nz * ax - nx * az, nx * ay - ny * ax
        mbx, mby, mbz = ny * bz - nz * by, nz * bx - nx * bz, nx * by - ny * bx
        for c in range(J.shape[1]):
            linear = nx * J[0, c] + ny * J[1, c] + nz * J[2, c]
            row_a = 0.0
            if support[ja, c] != 0.0:
                row_a = linear - (max_ * J[3, c] + may * J[4, c] + maz * J[5, c])
            row_b = 0.0
            if support[jb, c] != 0.0:
                row_b = linear - (mbx * J[3, c] + mby * J[4, c] + mbz * J[5, c])
            G[k, c] = -(row_a - row_b)
        body_motion(kinematics, ja, motion_a)
        body_motion(kinematics, jb, motion_b)
        va_x, va_y, va_z, aa_x, aa_y, aa_z = point_motion(motion_a, (ax, ay, az))
        vb_x, vb_y, vb_z, ab_x, ab_y, ab_z = point_motion(motion_b, (bx, by, bz))
        rate_a, drift_a = nx * va_x + ny * va_y + nz * va_z, nx * aa_x + ny * aa_y + nz * aa_z
        rate_b, drift_b = nx * vb_x + ny * vb_y + nz * vb_z, nx * ab_x + ny * ab_y + nz * ab_z
        gap = (nx * (ax - bx) + ny * (ay - by) + nz * (az - bz)) - witness.offsets[k]
        h[k] = (
            (drift_a - drift_b) + params.k1 * (rate_a - rate_b) + params.k2 * (gap - params.d_safe)
        )
