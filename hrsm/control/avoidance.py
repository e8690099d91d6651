"""Obstacle and self-collision avoidance, eqs. (56)-(61): Params, Work and compiled steps.

**Obstacles** (eqs. 56-58). Each link is sampled on its axis at 1/4 and 3/4 of its length.
The distance of a sample p to a cylinder obstacle (taken as the capsule around its axis:
conservative near the caps) is d = ‖p − c(p)‖ − R_obstacle − r_link, c(p) the closest point of
the obstacle's axis. For every (link, obstacle) pair with d_min < d_act = d_safety + d_0, at
the sample achieving d_min,

    h = k_p1 (e^{k_p2 (d_act − d_min)} − 1),   f = h (p − c)/‖p − c‖                (56)-(57)
    τ_avoid = M Jᵀ f   (or Jᵀ f with ``mass_weighted=False``)                        (58)

pushing the link away from the obstacle (spec §5: the scrape's "p_closest − p_desired" is not
what the text describes).

**Self-collision** (eqs. 59-61). For each pair of links (i, j), the closest points p_i, p_j of
their axes give d = ‖p_i − p_j‖ − 2 r_link and

    h = k1 / (1 + e^{k2 (d − (d_safety + d_0))})   (as ½ k1 (1 − tanh): no overflow)  (59)
    f_i = h (p_i − p_j)/‖p_i − p_j‖ on link i at p_i, −f_i on link j at p_j           (60)
    τ_self = N (J_iᵀ f_i + J_jᵀ f_j)                                                 (61)

with N the null-space projector of the primary tasks' Jacobian J_aug: ``null_space="dynamic"``
(default) N = I − J_augᵀ (J_aug^#)ᵀ, so J_aug M⁻¹ τ_self = 0; ``"paper"`` the literal
I − J_aug^# J_aug (J_aug τ_self = 0, not dynamically consistent; it is the transpose of the
dynamic one, applied column by column).

Forces f at points p map to torques through the joints' WORLD Jacobians (``data.J``, read from
Pinocchio): τ_j = Σ_k support[j, k] J_jᵀ [f; p × f] summed over the forces on link k.
The closest points come from the controller's one batched call
(:class:`~hrsm.control.terms.base.ClosestPointBatch`), fed by :func:`obstacle_queries` and
:func:`self_collision_queries`. Units: [m], [N], [N m].
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from hrsm.control.gains import AvoidanceGains, SelfCollisionGains
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.control.projection_kernel import constraint_projection_kernel
from hrsm.errors import InvalidParameterError
from hrsm.jit import njit
from hrsm.model.world import Cylinder
from hrsm.validation import positive

__all__ = [
    "LINK_SAMPLE_FRACTIONS",
    "ObstacleParams",
    "ObstacleWork",
    "SelfCollisionParams",
    "SelfCollisionWork",
    "obstacle_params",
    "obstacle_queries",
    "obstacle_step",
    "obstacle_work",
    "self_collision_params",
    "self_collision_queries",
    "self_collision_step",
    "self_collision_work",
]

#: Where each link is sampled along its axis (fractions of its length from its joint).
LINK_SAMPLE_FRACTIONS = (0.25, 0.75)


class ObstacleParams(NamedTuple):
    """Eqs. (56)-(58) for fixed cylinders, frozen.

    Attributes:
        fractions: Sample fractions along each link, (n_samples,).
        axis_starts: Obstacle axis starts (centre − ½ length axis) [m], (n_obs, 3).
        axis_ends: Obstacle axis ends [m], (n_obs, 3).
        radii: Obstacle radii [m], (n_obs,).
        link_radius: Capsule radius of the links [m].
        kp1: k_p1 [N].
        kp2: k_p2 [1/m].
        activation: d_safety + d_0 [m].
        mass_weighted: τ = M Jᵀ f (else Jᵀ f).
    """

    fractions: np.ndarray
    axis_starts: np.ndarray
    axis_ends: np.ndarray
    radii: np.ndarray
    link_radius: float
    kp1: float
    kp2: float
    activation: float
    mass_weighted: bool


class ObstacleWork(NamedTuple):
    """:func:`obstacle_step`'s outputs and scratch.

    Attributes:
        distances: d_min per (link, obstacle) [m], (n_links, n_obs).
        points: The sample achieving it [m], (n_links, n_obs, 3).
        directions: Unit push-away direction (0 on the axis), (n_links, n_obs, 3).
        magnitudes: h per (link, obstacle) [N], (n_links, n_obs).
        wrench: Scratch, [f; p × f] per link, (n_links, 6).
        scratch: Scratch, (n,).
        torque: τ_avoid [N m], (n,).
    """

    distances: np.ndarray
    points: np.ndarray
    directions: np.ndarray
    magnitudes: np.ndarray
    wrench: np.ndarray
    scratch: np.ndarray
    torque: np.ndarray


def obstacle_params(
    obstacles: Sequence[Cylinder],
    gains: AvoidanceGains | None = None,
    link_radius: float = 0.05,
    mass_weighted: bool = True,
    sample_fractions: Sequence[float] = LINK_SAMPLE_FRACTIONS,
) -> ObstacleParams:
    """The :class:`ObstacleParams` of the obstacles and gains (checked).

    Raises:
        InvalidParameterError: Naming ``obstacles[i]``, ``gains``, ``link_radius`` or
            ``sample_fractions``.
    """
    obstacles = tuple(obstacles)
    for index, obstacle in enumerate(obstacles):
        if not isinstance(obstacle, Cylinder):
            raise InvalidParameterError(f"obstacles[{index}]", obstacle, "a Cylinder")
    gains = AvoidanceGains() if gains is None else gains
    if not isinstance(gains, AvoidanceGains):
        raise InvalidParameterError("gains", gains, "an AvoidanceGains")
    fractions = np.asarray(sample_fractions, dtype=float).reshape(-1)
    if fractions.size == 0 or not np.all((fractions >= 0.0) & (fractions <= 1.0)):
        raise InvalidParameterError("sample_fractions", sample_fractions, "numbers in [0, 1]")
    centers = np.array([o.center for o in obstacles], dtype=float).reshape(-1, 3)
    half = np.array([0.5 * o.length * np.asarray(o.axis) for o in obstacles]).reshape(-1, 3)
    return ObstacleParams(
        np.ascontiguousarray(fractions),
        np.ascontiguousarray(centers - half),
        np.ascontiguousarray(centers + half),
        np.array([o.radius for o in obstacles], dtype=float),
        positive("link_radius", link_radius),
        float(gains.kp1),
        float(gains.kp2),
        float(gains.activation_distance),
        bool(mass_weighted),
    )


def obstacle_work(params: ObstacleParams, n_links: int) -> ObstacleWork:
    """Zeroed :class:`ObstacleWork` for ``n_links`` links (one joint each)."""
    n_obs = params.radii.size
    return ObstacleWork(
        np.zeros((n_links, n_obs)),
        np.zeros((n_links, n_obs, 3)),
        np.zeros((n_links, n_obs, 3)),
        np.zeros((n_links, n_obs)),
        np.zeros((n_links, 6)),
        np.zeros(n_links),
        np.zeros(n_links),
    )


@njit(cache=True)
def obstacle_queries(params: ObstacleParams, starts, ends, out) -> None:
    """Every link's sample points against every obstacle's axis: [a0, a1, b0, b1] rows.

    Row (link · n_samples + sample) · n_obs + obstacle is the zero-length segment at
    start + f (end − start) and the obstacle's axis.

    Args:
        params: The obstacles.
        starts: Link axis starts [m], (n_links, 3).
        ends: Link axis ends [m], (n_links, 3).
        out: Output, (4, n_links · n_samples · n_obs, 3).
    """
    fractions, axis_start, axis_end = params.fractions, params.axis_starts, params.axis_ends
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


@njit(cache=True)
def _add_wrench(w, px: float, py: float, pz: float, fx: float, fy: float, fz: float) -> None:
    """Add to w the wrench [f; p × f] about the world origin of a force f at p."""
    w[0] += fx
    w[1] += fy
    w[2] += fz
    w[3] += py * fz - pz * fy
    w[4] += pz * fx - px * fz
    w[5] += px * fy - py * fx


@njit(cache=True)
def _wrench_torque(wrench, support, jacobian, torque) -> None:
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
def _obstacle_distances(params: ObstacleParams, work: ObstacleWork, closest) -> None:
    """d_min, its sample point and the push-away direction of every (link, obstacle) pair."""
    p_sample, p_axis = closest[0], closest[1]
    n_samples, radii = params.fractions.shape[0], params.radii
    distances, points, directions = work.distances, work.points, work.directions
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
                gap = norm - radii[obstacle] - params.link_radius
                if best < 0 or gap < best_gap:  # the first smallest, as argmin
                    best, best_gap, best_norm = row, gap, norm
            distances[link, obstacle] = best_gap
            for axis in range(3):
                points[link, obstacle, axis] = p_sample[best, axis]
                offset = p_sample[best, axis] - p_axis[best, axis]
                directions[link, obstacle, axis] = offset / best_norm if best_norm > 1e-12 else 0.0


@njit(cache=True)
def obstacle_step(params: ObstacleParams, work: ObstacleWork, closest, support, jacobian, M):
    """τ_avoid of eqs. (56)-(58) into ``work.torque``; returns the smallest d_min [m].

    Args:
        params: The obstacles and gains.
        work: Outputs and scratch.
        closest: The closest points of :func:`obstacle_queries`' rows [m], (2, m, 3).
        support: support[j, k] = 1 when joint j moves link k, (n, n_links).
        jacobian: The joints' WORLD Jacobians [v_o; ω], one column per joint, (6, n).
        M: The joints' mass matrix [kg m²], (n, n).

    Returns:
        The smallest distance [m] (inf without obstacles, NaN if one is NaN).
    """
    _obstacle_distances(params, work, closest)
    distances, magnitudes, wrench = work.distances, work.magnitudes, work.wrench
    points, directions = work.points, work.directions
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
            h = 0.0
            if d < params.activation:
                h = params.kp1 * math.expm1(params.kp2 * (params.activation - d))
            magnitudes[link, obstacle] = h
            if h > 0.0:
                active = True
                p, n_hat = points[link, obstacle], directions[link, obstacle]
                _add_wrench(
                    wrench[link], p[0], p[1], p[2], h * n_hat[0], h * n_hat[1], h * n_hat[2]
                )
    torque = work.torque
    n = torque.shape[0]
    if not active:
        torque[:] = 0.0
    elif not params.mass_weighted:
        _wrench_torque(wrench, support, jacobian, torque)
    else:
        scratch = work.scratch
        _wrench_torque(wrench, support, jacobian, scratch)
        for i in range(n):
            total = 0.0
            for k in range(n):
                total += M[i, k] * scratch[k]
            torque[i] = total
    return smallest


class SelfCollisionParams(NamedTuple):
    """Eqs. (59)-(61) for fixed link pairs, frozen.

    Attributes:
        first: 0-based link i of each pair, (n_pairs,) int.
        second: 0-based link j of each pair, (n_pairs,) int.
        k1: k1 [N].
        k2: k2 [1/m].
        threshold: d_safety + d_0 [m].
        link_radius: Capsule radius [m].
        dynamic: N = I − J_augᵀ (J_aug^#)ᵀ (else the paper's I − J_aug^# J_aug).
        damping_threshold: Of the damped inverse of J_aug M⁻¹ J_augᵀ.
    """

    first: np.ndarray
    second: np.ndarray
    k1: float
    k2: float
    threshold: float
    link_radius: float
    dynamic: bool
    damping_threshold: float


class SelfCollisionWork(NamedTuple):
    """:func:`self_collision_step`'s outputs and scratch.

    Attributes:
        distance: Surface distance of each pair [m], (n_pairs,).
        magnitude: h_self of each pair [N], (n_pairs,).
        wrench: Scratch, [f; p × f] per link, (n_links, 6).
        unprojected: J_iᵀ f_i + J_jᵀ f_j before the projection [N m], (n,).
        torque: τ_self [N m], (n,).
        unit: Scratch, (n,).
        column: Scratch, (n,).
    """

    distance: np.ndarray
    magnitude: np.ndarray
    wrench: np.ndarray
    unprojected: np.ndarray
    torque: np.ndarray
    unit: np.ndarray
    column: np.ndarray


def self_collision_params(
    pairs: Sequence[tuple[int, int]],
    gains: SelfCollisionGains | None = None,
    link_radius: float = 0.05,
    null_space: str = "dynamic",
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
) -> SelfCollisionParams:
    """The :class:`SelfCollisionParams` of link pairs (1-based, |i − j| >= 2) and gains.

    Raises:
        InvalidParameterError: Naming ``pairs``, ``gains``, ``link_radius`` or ``null_space``.
    """
    array = np.asarray(pairs, dtype=object)
    if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] == 0:
        raise InvalidParameterError("pairs", pairs, "a non-empty list of (i, j) link pairs")
    for i, j in array.tolist():
        for link in (i, j):
            if isinstance(link, bool) or not isinstance(link, int | np.integer) or link < 1:
                raise InvalidParameterError("pairs", (i, j), "link numbers >= 1")
        if abs(i - j) < 2:
            raise InvalidParameterError("pairs", (i, j), "non-adjacent links (|i - j| >= 2)")
    gains = SelfCollisionGains() if gains is None else gains
    if not isinstance(gains, SelfCollisionGains):
        raise InvalidParameterError("gains", gains, "a SelfCollisionGains")
    if null_space not in ("dynamic", "paper"):
        raise InvalidParameterError("null_space", null_space, "'dynamic' or 'paper'")
    links = np.asarray(array.tolist(), dtype=np.int64) - 1
    return SelfCollisionParams(
        np.ascontiguousarray(links[:, 0]),
        np.ascontiguousarray(links[:, 1]),
        float(gains.k1),
        float(gains.k2),
        float(gains.threshold),
        positive("link_radius", link_radius),
        null_space == "dynamic",
        float(damping_threshold),
    )


def self_collision_work(params: SelfCollisionParams, n_links: int) -> SelfCollisionWork:
    """Zeroed :class:`SelfCollisionWork` for ``n_links`` links (one joint each)."""
    n_pairs = params.first.size
    return SelfCollisionWork(
        np.zeros(n_pairs),
        np.zeros(n_pairs),
        np.zeros((n_links, 6)),
        *(np.zeros(n_links) for _ in range(4)),
    )


@njit(cache=True)
def self_collision_queries(params: SelfCollisionParams, starts, ends, out) -> None:
    """Link i's axis against link j's for every pair: [a0, a1, b0, b1] rows, into out.

    Args:
        params: The pairs.
        starts: Link axis starts [m], (n_links, 3).
        ends: Link axis ends [m], (n_links, 3).
        out: Output, (4, n_pairs, 3).
    """
    for k in range(params.first.shape[0]):
        i, j = params.first[k], params.second[k]
        for axis in range(3):
            out[0, k, axis] = starts[i, axis]
            out[1, k, axis] = ends[i, axis]
            out[2, k, axis] = starts[j, axis]
            out[3, k, axis] = ends[j, axis]


@njit(cache=True)
def _self_collision_forces(params: SelfCollisionParams, work: SelfCollisionWork, closest):
    """Distances, h_self and Σ [f; p × f] per link of ±f_i at p_i, p_j (eqs. 59-60)."""
    p_i, p_j = closest[0], closest[1]
    wrench = work.wrench
    wrench[:] = 0.0
    for k in range(p_i.shape[0]):
        ax, ay, az = p_i[k, 0], p_i[k, 1], p_i[k, 2]
        bx, by, bz = p_j[k, 0], p_j[k, 1], p_j[k, 2]
        sx, sy, sz = ax - bx, ay - by, az - bz
        length = math.sqrt(sx * sx + sy * sy + sz * sz)
        d = length - 2.0 * params.link_radius
        h = params.k1 * 0.5 * (1.0 - math.tanh(0.5 * params.k2 * (d - params.threshold)))
        work.distance[k] = d
        work.magnitude[k] = h
        fx = fy = fz = 0.0
        if length > 1e-12:
            fx, fy, fz = h * (sx / length), h * (sy / length), h * (sz / length)
        _add_wrench(wrench[params.first[k]], ax, ay, az, fx, fy, fz)
        _add_wrench(wrench[params.second[k]], bx, by, bz, -fx, -fy, -fz)


@njit(cache=True)
def self_collision_step(
    params: SelfCollisionParams, work: SelfCollisionWork, closest, support, jacobian, L_inv, rows
):
    """τ_self of eqs. (59)-(61) into ``work.torque``; the smallest distance [m], or NaN.

    Args:
        params: The pairs and gains.
        work: Outputs and scratch.
        closest: The closest points (p_i, p_j) of :func:`self_collision_queries`' rows [m],
            (2, n_pairs, 3).
        support: support[j, k] = 1 when joint j moves link k, (n, n_links).
        jacobian: The joints' WORLD Jacobians [v_o; ω], one column per joint, (6, n).
        L_inv: L⁻¹ of M = L Lᵀ, (n, n) (not read without rows).
        rows: J_aug, the primary tasks' stacked rows, (m, n), m >= 0 (m = 0: no projection).

    Returns:
        The smallest pair distance [m]; NaN when the projection met non-finite values
        (``work.torque`` then not to be used).
    """
    _self_collision_forces(params, work, closest)
    unprojected, torque = work.unprojected, work.torque
    _wrench_torque(work.wrench, support, jacobian, unprojected)
    if rows.shape[0] == 0:
        torque[:] = unprojected
    elif params.dynamic:
        if not constraint_projection_kernel(
            L_inv, rows, unprojected, params.damping_threshold, torque
        ):
            return np.nan
    else:  # (I − J^# J) τ = Nᵀ τ, N the dynamic projector: (Nᵀ τ)_i = (N e_i) · τ
        unit, column = work.unit, work.column
        for i in range(torque.shape[0]):
            unit[:] = 0.0
            unit[i] = 1.0
            if not constraint_projection_kernel(
                L_inv, rows, unit, params.damping_threshold, column
            ):
                return np.nan
            total = 0.0
            for k in range(torque.shape[0]):
                total += column[k] * unprojected[k]
            torque[i] = total
    smallest = work.distance[0]
    for k in range(1, work.distance.shape[0]):
        if work.distance[k] < smallest:
            smallest = work.distance[k]
    return smallest
