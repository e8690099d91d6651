"""The avoidance terms' geometry and forces (eqs. 56, 59-60) in compiled calls, one per tick.

:func:`obstacle_distance_kernel` picks each (link, obstacle) pair's closest sample as
:meth:`hrsm.control.avoidance.ObstacleAvoidance.distances` does. :func:`self_collision_kernel`
does what :meth:`hrsm.control.avoidance.SelfCollisionAvoidance.
compute_with` does before the null-space projection (distances, the sigmoid h_self, the
forces ±f on both links, Σ J_pᵀ f through the joints' world Jacobians as
:meth:`hrsm.control.state.ControlState.point_forces_torque` does), on scalars in explicit
loops. The array forms stay the reference (a test holds them equal to 1e-12).
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.control.projection_kernel import constraint_projection_kernel
from hrsm.jit import njit

__all__ = [
    "axis_queries_into",
    "obstacle_avoidance_kernel",
    "obstacle_distance_kernel",
    "pair_queries_into",
    "sample_queries_into",
    "self_collision_kernel",
    "self_collision_projected_kernel",
]


@njit(cache=True)
def self_collision_kernel(
    p_i: np.ndarray,
    p_j: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    k1: float,
    k2: float,
    threshold: float,
    link_radius: float,
    support: np.ndarray,
    jacobian: np.ndarray,
    distance: np.ndarray,
    magnitude: np.ndarray,
    torque: np.ndarray,
) -> None:
    """Distances, h_self and the unprojected τ = Σ (J_iᵀ f_i + J_jᵀ f_j), eqs. (59)-(60).

    Args:
        p_i: Closest point on link i's axis of each pair [m], (n_pairs, 3).
        p_j: Closest point on link j's axis [m], (n_pairs, 3).
        first: 0-based link i of each pair, (n_pairs,) int.
        second: 0-based link j of each pair, (n_pairs,) int.
        k1: Gain k1 [N].
        k2: Gain k2 [1/m].
        threshold: d_safety + d_0 [m].
        link_radius: Capsule radius [m].
        support: support[j, k] = 1 when joint j moves link k, (n, n_links).
        jacobian: The joints' world Jacobians [v_o; ω], one column per joint, (6, n).
        distance: Output, surface distance of each pair [m], (n_pairs,).
        magnitude: Output, h_self of each pair [N], (n_pairs,).
        torque: Output, the unprojected joint torque [N m], (n,).
    """
    n_links = support.shape[1]
    wrench = np.zeros((n_links, 6))  # Σ [f; p × f] (about the world origin) on each link
    for k in range(p_i.shape[0]):
        ax, ay, az = p_i[k, 0], p_i[k, 1], p_i[k, 2]
        bx, by, bz = p_j[k, 0], p_j[k, 1], p_j[k, 2]
        sx, sy, sz = ax - bx, ay - by, az - bz
        length = math.sqrt(sx * sx + sy * sy + sz * sz)
        d = length - 2.0 * link_radius
        h = k1 * 0.5 * (1.0 - math.tanh(0.5 * k2 * (d - threshold)))
        distance[k] = d
        magnitude[k] = h
        fx = fy = fz = 0.0
        if length > 1e-12:
            fx, fy, fz = h * (sx / length), h * (sy / length), h * (sz / length)
        w = wrench[first[k]]
        w[0] += fx
        w[1] += fy
        w[2] += fz
        w[3] += ay * fz - az * fy
        w[4] += az * fx - ax * fz
        w[5] += ax * fy - ay * fx
        w = wrench[second[k]]  # −f at p_j
        w[0] -= fx
        w[1] -= fy
        w[2] -= fz
        w[3] -= by * fz - bz * fy
        w[4] -= bz * fx - bx * fz
        w[5] -= bx * fy - by * fx
    _wrench_torque(wrench, support, jacobian, torque)


@njit(cache=True)
def obstacle_distance_kernel(
    p_sample: np.ndarray,
    p_axis: np.ndarray,
    n_samples: int,
    radii: np.ndarray,
    link_radius: float,
    distances: np.ndarray,
    points: np.ndarray,
    directions: np.ndarray,
) -> None:
    """d_min, its sample point and the push-away direction of every (link, obstacle) pair.

    Args:
        p_sample: The sample points (the queries' zero-length segments) [m], one row per
            (link, sample, obstacle) in that order, (n_links · n_samples · n_obs, 3).
        p_axis: Their closest points on the obstacles' axes [m], same shape.
        n_samples: Samples per link.
        radii: Obstacle radii [m], (n_obs,).
        link_radius: Capsule radius of the links [m].
        distances: Output, d_min [m], (n_links, n_obs).
        points: Output, the sample achieving it [m], (n_links, n_obs, 3).
        directions: Output, unit vector from the obstacle's axis to it (0 on the axis),
            (n_links, n_obs, 3).
    """
    n_links, n_obs = distances.shape[0], distances.shape[1]
    for link in range(n_links):
        for obstacle in range(n_obs):
            best = -1
            best_gap = 0.0
            best_norm = 0.0
            for sample in range(n_samples):
                row = (link * n_samples + sample) * n_obs + obstacle
                ox = p_sample[row, 0] - p_axis[row, 0]
                oy = p_sample[row, 1] - p_axis[row, 1]
                oz = p_sample[row, 2] - p_axis[row, 2]
                norm = math.sqrt(ox * ox + oy * oy + oz * oz)
                gap = norm - radii[obstacle] - link_radius
                if best < 0 or gap < best_gap:  # the first smallest, as argmin
                    best, best_gap, best_norm = row, gap, norm
            distances[link, obstacle] = best_gap
            for axis in range(3):
                points[link, obstacle, axis] = p_sample[best, axis]
                offset = p_sample[best, axis] - p_axis[best, axis]
                directions[link, obstacle, axis] = offset / best_norm if best_norm > 1e-12 else 0.0


@njit(cache=True)
def _wrench_torque(wrench: np.ndarray, support: np.ndarray, jacobian: np.ndarray, torque):
    """τ_j = Σ_k support[j, k] J_jᵀ w_k of link wrenches about the world origin, into torque."""
    n_links = support.shape[1]
    for j in range(torque.shape[0]):
        total = 0.0
        for link in range(n_links):
            if support[j, link] != 0.0:
                w = wrench[link]
                total += support[j, link] * (
                    w[0] * jacobian[0, j]
                    + w[1] * jacobian[1, j]
                    + w[2] * jacobian[2, j]
                    + w[3] * jacobian[3, j]
                    + w[4] * jacobian[4, j]
                    + w[5] * jacobian[5, j]
                )
        torque[j] = total


@njit(cache=True)
def obstacle_avoidance_kernel(
    p_sample: np.ndarray,
    p_axis: np.ndarray,
    n_samples: int,
    radii: np.ndarray,
    link_radius: float,
    kp1: float,
    kp2: float,
    activation: float,
    support: np.ndarray,
    jacobian: np.ndarray,
    M: np.ndarray,
    mass_weighted: bool,
    distances: np.ndarray,
    points: np.ndarray,
    directions: np.ndarray,
    magnitudes: np.ndarray,
    wrench: np.ndarray,
    scratch: np.ndarray,
    torque: np.ndarray,
) -> float:
    """τ_avoid of eqs. (56)-(58) from the closest points of the tick's queries; d_min.

    :meth:`hrsm.control.avoidance.ObstacleAvoidance.compute_from` in one call: the pairs'
    distances (:func:`obstacle_distance_kernel`), h = k_p1 (e^{k_p2 (d_act − d)} − 1) below
    the activation distance d_act = d_safety + d_0 (else 0), f = h n̂ at the closest sample,
    Σ J_pᵀ f through the joints' world Jacobians and, ``mass_weighted``, M times it.

    Args:
        p_sample: The sample points, one row per (link, sample, obstacle) [m], (m, 3).
        p_axis: Their closest points on the obstacles' axes [m], (m, 3).
        n_samples: Samples per link.
        radii: Obstacle radii [m], (n_obs,).
        link_radius: Capsule radius of the links [m].
        kp1: Gain k_p1 [N].
        kp2: Gain k_p2 [1/m].
        activation: d_safety + d_0 [m].
        support: support[j, k] = 1 when joint j moves link k, (n, n_links).
        jacobian: The joints' world Jacobians [v_o; ω], one column per joint, (6, n).
        M: The joints' mass matrix [kg m²], (n, n).
        mass_weighted: τ = M Jᵀ f (else Jᵀ f).
        distances: Output, d_min per (link, obstacle) [m], (n_links, n_obs).
        points: Output, the sample achieving it [m], (n_links, n_obs, 3).
        directions: Output, unit push-away direction (0 on the axis), (n_links, n_obs, 3).
        magnitudes: Output, h per (link, obstacle) [N], (n_links, n_obs).
        wrench: Scratch, (n_links, 6).
        scratch: Scratch, (n,).
        torque: Output, τ_avoid [N m], (n,) (zeros when no pair is active).

    Returns:
        The smallest distance [m] (inf without obstacles).
    """
    obstacle_distance_kernel(
        p_sample, p_axis, n_samples, radii, link_radius, distances, points, directions
    )
    n_links, n_obs = distances.shape[0], distances.shape[1]
    smallest = np.inf
    active = False
    for link in range(n_links):
        for axis in range(6):
            wrench[link, axis] = 0.0
        for obstacle in range(n_obs):
            d = distances[link, obstacle]
            if d < smallest or d != d:  # a NaN stays the minimum, as ndarray.min
                smallest = d if smallest == smallest else smallest
            h = kp1 * math.expm1(kp2 * (activation - d)) if d < activation else 0.0
            magnitudes[link, obstacle] = h
            if h > 0.0:
                active = True
                px = points[link, obstacle, 0]
                py = points[link, obstacle, 1]
                pz = points[link, obstacle, 2]
                fx = h * directions[link, obstacle, 0]
                fy = h * directions[link, obstacle, 1]
                fz = h * directions[link, obstacle, 2]
                w = wrench[link]
                w[0] += fx
                w[1] += fy
                w[2] += fz
                w[3] += py * fz - pz * fy
                w[4] += pz * fx - px * fz
                w[5] += px * fy - py * fx
    n = torque.shape[0]
    if not active:
        for i in range(n):
            torque[i] = 0.0
        return smallest
    if not mass_weighted:
        _wrench_torque(wrench, support, jacobian, torque)
        return smallest
    _wrench_torque(wrench, support, jacobian, scratch)
    for i in range(n):
        total = 0.0
        for k in range(n):
            total += M[i, k] * scratch[k]
        torque[i] = total
    return smallest


@njit(cache=True)
def self_collision_projected_kernel(
    p_i: np.ndarray,
    p_j: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    k1: float,
    k2: float,
    threshold: float,
    link_radius: float,
    support: np.ndarray,
    jacobian: np.ndarray,
    L_inv: np.ndarray,
    J_aug: np.ndarray,
    damping_threshold: float,
    distance: np.ndarray,
    magnitude: np.ndarray,
    unprojected: np.ndarray,
    torque: np.ndarray,
) -> float:
    """τ_self of eqs. (59)-(61) with the dynamic null space, in one call; d_min or NaN.

    :func:`self_collision_kernel`, then N τ = τ − J_augᵀ (J_aug M⁻¹ J_augᵀ)⁺ (M⁻¹J_augᵀ)ᵀ τ
    by :func:`~hrsm.control.projection_kernel.constraint_projection_kernel` (τ itself for
    J_aug with no rows).

    Args:
        p_i: Closest point on link i's axis of each pair [m], (n_pairs, 3).
        p_j: Closest point on link j's axis [m], (n_pairs, 3).
        first: 0-based link i of each pair, (n_pairs,) int.
        second: 0-based link j of each pair, (n_pairs,) int.
        k1: Gain k1 [N].
        k2: Gain k2 [1/m].
        threshold: d_safety + d_0 [m].
        link_radius: Capsule radius [m].
        support: support[j, k] = 1 when joint j moves link k, (n, n_links).
        jacobian: The joints' world Jacobians [v_o; ω], one column per joint, (6, n).
        L_inv: L⁻¹ of M = L Lᵀ, (n, n).
        J_aug: The primary tasks' stacked rows, (m, n), m >= 0.
        damping_threshold: Of the k×k damped inverse.
        distance: Output, surface distance of each pair [m], (n_pairs,).
        magnitude: Output, h_self of each pair [N], (n_pairs,).
        unprojected: Output, J_iᵀ f_i + J_jᵀ f_j before the projection [N m], (n,).
        torque: Output, τ_self [N m], (n,).

    Returns:
        The smallest pair distance [m], or NaN when the projection met non-finite values
        (``torque`` then not written: the array form runs and raises).
    """
    self_collision_kernel(
        p_i,
        p_j,
        first,
        second,
        k1,
        k2,
        threshold,
        link_radius,
        support,
        jacobian,
        distance,
        magnitude,
        unprojected,
    )
    if J_aug.shape[0] == 0:
        for i in range(torque.shape[0]):
            torque[i] = unprojected[i]
    elif not constraint_projection_kernel(L_inv, J_aug, unprojected, damping_threshold, torque):
        return np.nan
    smallest = distance[0]
    for k in range(1, distance.shape[0]):
        if distance[k] < smallest:
            smallest = distance[k]
    return smallest


@njit(cache=True)
def pair_queries_into(
    starts: np.ndarray, ends: np.ndarray, first: np.ndarray, second: np.ndarray, out: np.ndarray
) -> None:
    """Link i's axis against link j's for every pair: [a0, a1, b0, b1] rows, in place.

    :meth:`hrsm.control.avoidance.SelfCollisionAvoidance.queries_of` without allocation.

    Args:
        starts: Link axis starts [m], (n_links, 3).
        ends: Link axis ends [m], (n_links, 3).
        first: 0-based link i of each pair, (m,) int.
        second: 0-based link j of each pair, (m,) int.
        out: Output, (4, m, 3) (a view of the batch's stack).
    """
    for k in range(first.shape[0]):
        i, j = first[k], second[k]
        for axis in range(3):
            out[0, k, axis] = starts[i, axis]
            out[1, k, axis] = ends[i, axis]
            out[2, k, axis] = starts[j, axis]
            out[3, k, axis] = ends[j, axis]


@njit(cache=True)
def axis_queries_into(
    starts: np.ndarray,
    ends: np.ndarray,
    links: np.ndarray,
    axis_start: np.ndarray,
    axis_end: np.ndarray,
    out: np.ndarray,
) -> None:
    """Some links' axes against one target axis: [a0, a1, b0, b1] rows, in place.

    Args:
        starts: Link axis starts [m], (n_links, 3).
        ends: Link axis ends [m], (n_links, 3).
        links: 0-based links, (m,) int.
        axis_start: Start of the target's axis [m], (3,).
        axis_end: End of the target's axis [m], (3,).
        out: Output, (4, m, 3).
    """
    for k in range(links.shape[0]):
        link = links[k]
        for axis in range(3):
            out[0, k, axis] = starts[link, axis]
            out[1, k, axis] = ends[link, axis]
            out[2, k, axis] = axis_start[axis]
            out[3, k, axis] = axis_end[axis]


@njit(cache=True)
def sample_queries_into(
    starts: np.ndarray,
    ends: np.ndarray,
    fractions: np.ndarray,
    axis_start: np.ndarray,
    axis_end: np.ndarray,
    out: np.ndarray,
) -> None:
    """Every link's sample points against every obstacle's axis, in place.

    :meth:`hrsm.control.avoidance.ObstacleAvoidance.queries_of` without allocation: row
    (link · n_samples + sample) · n_obs + obstacle is the zero-length segment at
    start + f (end − start) and the obstacle's axis.

    Args:
        starts: Link axis starts [m], (n_links, 3).
        ends: Link axis ends [m], (n_links, 3).
        fractions: The sample fractions f along each link, (n_samples,).
        axis_start: Obstacle axis starts [m], (n_obs, 3).
        axis_end: Obstacle axis ends [m], (n_obs, 3).
        out: Output, (4, n_links · n_samples · n_obs, 3).
    """
    n_samples, n_obs = fractions.shape[0], axis_start.shape[0]
    for link in range(starts.shape[0]):
        for sample in range(n_samples):
            f = fractions[sample]
            for obstacle in range(n_obs):
                row = (link * n_samples + sample) * n_obs + obstacle
                for axis in range(3):
                    point = starts[link, axis] + f * (ends[link, axis] - starts[link, axis])
                    out[0, row, axis] = point
                    out[1, row, axis] = point
                    out[2, row, axis] = axis_start[obstacle, axis]
                    out[3, row, axis] = axis_end[obstacle, axis]
