"""Obstacle and self-collision avoidance, eqs. (56)-(61).

**Obstacles** (eqs. 56-58). Each link is sampled at two points on its axis, at 1/4 and 3/4
of its length (the paper's "above and below the joint", covering the obstacle's height). The
distance of a point to a cylinder obstacle is the closed form

    d = ‖p − c(p)‖ − R_obstacle − r_link,   c(p) the closest point of the obstacle's axis segment,

which treats the obstacle as the capsule around its axis (never larger than the true
distance to the cylinder: conservative near the caps). For every (link, obstacle) pair with
d_min < d_safety + d_0, at the sample point that achieves d_min,

    h = k_p1 (e^{k_p2 (d_safety + d_0 − d_min)} − 1),   f = h (p − c)/‖p − c‖          (56)-(57)
    τ_avoid = M Jᵀ f   (or Jᵀ f with ``mass_weighted=False``)                        (58)

The direction pushes the link away from the obstacle (spec §5: the scrape's
"p_closest − p_desired" is not what the text describes).

**Self-collision** (eqs. 59-61). For each listed pair of links (i, j) the closest points p_i,
p_j of their axis segments give d = ‖p_i − p_j‖ − 2 r_link and

    h = k1 / (1 + e^{k2 (d − (d_safety + d_0))})                                      (59)
    f_i = h (p_i − p_j)/‖p_i − p_j‖ on link i at p_i, −f_i on link j at p_j           (60)
    τ_self = N (J_iᵀ f_i + J_jᵀ f_j)                                                 (61)

with N the null-space projector of the primary tasks' stacked Jacobian J_aug. Default
``null_space="dynamic"``: the dynamically consistent torque projector N = I − J_augᵀ
(J_aug^#)ᵀ, so that J_aug M⁻¹ τ_self = 0 (no primary-task acceleration). ``"paper"``: the
literal (I − J_aug^# J_aug) of eq. (61), which gives J_aug τ_self = 0 instead (a velocity
projector applied to a torque; not dynamically consistent).

Forces at points are applied through the links' frame Jacobians: for a force f at point p on
link k with origin o_k, J_pᵀ f = J_k,linᵀ f + J_k,angᵀ ((p − o_k) × f), so the pure functions
here take the stacked world-aligned link Jacobians (n_links, 6, n) and link origins.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.control.gains import AvoidanceGains, SelfCollisionGains
from hrsm.control.projection import (
    DEFAULT_DAMPING_THRESHOLD,
    dynamically_consistent_pinv,
    null_space_projector,
)
from hrsm.errors import InvalidParameterError
from hrsm.model.world import Cylinder
from hrsm.validation import positive

__all__ = [
    "LINK_SAMPLE_FRACTIONS",
    "ObstacleAvoidance",
    "ObstacleAvoidanceOutput",
    "SelfCollisionAvoidance",
    "SelfCollisionOutput",
    "closest_points_on_segments",
    "link_wrench_torque",
    "obstacle_magnitude",
    "self_collision_magnitude",
]

#: Where each link is sampled along its axis (fractions of its length from its joint).
LINK_SAMPLE_FRACTIONS = (0.25, 0.75)


def _points(name: str, value: npt.ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3 or not np.all(np.isfinite(array)):
        raise InvalidParameterError(name, array.shape, "finite points of shape (m, 3)")
    return array


def closest_points_on_segments(
    a0: npt.ArrayLike, a1: npt.ArrayLike, b0: npt.ArrayLike, b1: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of segment pairs [a0, a1] and [b0, b1] (Ericson, RTCD §5.1.9).

    Args:
        a0: Start points of the first segments [m], shape (m, 3) (broadcastable).
        a1: End points of the first segments [m], shape (m, 3).
        b0: Start points of the second segments [m], shape (m, 3).
        b1: End points of the second segments [m], shape (m, 3).

    Returns:
        (p_a, p_b), each of shape (m, 3). Parallel pairs return one valid closest pair.
    """
    a0, a1, b0, b1 = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (a0, a1, b0, b1))
    d1 = a1 - a0
    d2 = b1 - b0
    r = a0 - b0
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    f = np.einsum("ij,ij->i", d2, r)
    c = np.einsum("ij,ij->i", d1, r)
    b = np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-300
    denominator = a * e - b * b
    general = denominator > 1e-12 * a * e
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denominator, 1.0), 0, 1), 0)
    t = (b * s + f) / np.maximum(e, tiny)
    low = t < 0.0
    high = t > 1.0
    s = np.where(low, np.clip(-c / np.maximum(a, tiny), 0, 1), s)
    s = np.where(high, np.clip((b - c) / np.maximum(a, tiny), 0, 1), s)
    t = np.clip(t, 0.0, 1.0)
    return a0 + s[:, None] * d1, b0 + t[:, None] * d2


def obstacle_magnitude(distance: npt.ArrayLike, gains: AvoidanceGains) -> np.ndarray:
    """h_avoid of eq. (56), shape of ``distance``.

    k_p1 (e^{k_p2 (d_safety + d_0 − d)} − 1) below the activation distance, 0 at and beyond
    it: continuous there, strictly decreasing in d below it.
    """
    d = np.asarray(distance, dtype=float)
    active = d < gains.activation_distance
    return np.where(active, gains.kp1 * np.expm1(gains.kp2 * (gains.activation_distance - d)), 0.0)


def self_collision_magnitude(distance: npt.ArrayLike, gains: SelfCollisionGains) -> np.ndarray:
    """h_self of eq. (59): k1 / (1 + e^{k2 (d − (d_safety + d_0))}) (overflow-safe)."""
    d = np.asarray(distance, dtype=float)
    return gains.k1 * 0.5 * (1.0 - np.tanh(0.5 * gains.k2 * (d - gains.threshold)))


def link_wrench_torque(
    link_jacobians: npt.ArrayLike,
    link_origins: npt.ArrayLike,
    links: npt.ArrayLike,
    points: npt.ArrayLike,
    forces: npt.ArrayLike,
) -> np.ndarray:
    """Σ J_pᵀ f for forces f at points p on links, through the links' frame Jacobians.

    Args:
        link_jacobians: World-aligned Jacobians of the link frames, (n_links, 6, n).
        link_origins: Link frame origins in the world [m], (n_links, 3).
        links: 0-based link index of each force, shape (m,).
        points: Application points [m], (m, 3).
        forces: World forces [N], (m, 3).

    Returns:
        Joint torque [N m], shape (n,).
    """
    jacobians = np.asarray(link_jacobians, dtype=float)
    origins = np.asarray(link_origins, dtype=float)
    links = np.asarray(links, dtype=int)
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    forces = np.asarray(forces, dtype=float).reshape(-1, 3)
    n_links = jacobians.shape[0]
    wrench = np.zeros((n_links, 6))
    np.add.at(wrench[:, :3], links, forces)
    np.add.at(wrench[:, 3:], links, np.cross(points - origins[links], forces))
    return np.einsum("kij,ki->j", jacobians, wrench)


class ObstacleAvoidanceOutput(NamedTuple):
    """What :meth:`ObstacleAvoidance.compute` produced.

    Attributes:
        torque: τ_avoid [N m], shape (n,).
        distances: d_min per (link, obstacle) [m], shape (n_links, n_obstacles).
        magnitudes: h_avoid per (link, obstacle), same shape.
        points: Sample point achieving d_min per pair [m], (n_links, n_obstacles, 3).
        directions: Unit push-away direction per pair, (n_links, n_obstacles, 3).
    """

    torque: np.ndarray
    distances: np.ndarray
    magnitudes: np.ndarray
    points: np.ndarray
    directions: np.ndarray


class ObstacleAvoidance:
    """τ_avoid of eqs. (56)-(58) for fixed cylinder obstacles.

    Args:
        obstacles: The cylinders to avoid (not the object being carried).
        gains: k_p1, k_p2, d_safety, d_0.
        link_radius: Radius of the links' capsules [m] (hrsm.params: 0.05 m).
        mass_weighted: τ = M Jᵀ f as the paper writes (True), or Jᵀ f.
        sample_fractions: Where links are sampled along their axis, in [0, 1].
    """

    def __init__(
        self,
        obstacles: Sequence[Cylinder],
        gains: AvoidanceGains | None = None,
        link_radius: float = 0.05,
        mass_weighted: bool = True,
        sample_fractions: Sequence[float] = LINK_SAMPLE_FRACTIONS,
    ) -> None:
        self.obstacles = tuple(obstacles)
        for index, obstacle in enumerate(self.obstacles):
            if not isinstance(obstacle, Cylinder):
                raise InvalidParameterError(f"obstacles[{index}]", obstacle, "a Cylinder")
        self.gains = AvoidanceGains() if gains is None else gains
        if not isinstance(self.gains, AvoidanceGains):
            raise InvalidParameterError("gains", self.gains, "an AvoidanceGains")
        self.link_radius = positive("link_radius", link_radius)
        self.mass_weighted = bool(mass_weighted)
        fractions = np.asarray(sample_fractions, dtype=float).reshape(-1)
        if fractions.size == 0 or np.any(~np.isfinite(fractions)) or np.any(fractions < 0.0):
            raise InvalidParameterError("sample_fractions", sample_fractions, "numbers in [0, 1]")
        if np.any(fractions > 1.0):
            raise InvalidParameterError("sample_fractions", sample_fractions, "numbers in [0, 1]")
        self.sample_fractions = fractions
        centers = np.array([o.center for o in self.obstacles]).reshape(-1, 3)
        half = np.array([0.5 * o.length * np.asarray(o.axis) for o in self.obstacles])
        half = half.reshape(-1, 3)
        self._axis_start = centers - half
        self._axis_end = centers + half
        self._radii = np.array([o.radius for o in self.obstacles])

    def distances(
        self, link_starts: npt.ArrayLike, link_ends: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d_min, the sample point achieving it and the push-away direction per pair.

        Args:
            link_starts: Each link's joint position (world) [m], (n_links, 3).
            link_ends: Each link's far end (the next joint) [m], (n_links, 3).

        Returns:
            (distances (n_links, n_obs), points (n_links, n_obs, 3), directions (same)).
        """
        starts = _points("link_starts", link_starts)
        ends = _points("link_ends", link_ends)
        n_links, n_obs = starts.shape[0], len(self.obstacles)
        if ends.shape != starts.shape:
            raise InvalidParameterError("link_ends", ends.shape, f"shape {starts.shape}")
        if n_obs == 0:
            empty = np.zeros((n_links, 0))
            return empty, np.zeros((n_links, 0, 3)), np.zeros((n_links, 0, 3))
        # samples: (n_links, n_samples, 3)
        samples = (
            starts[:, None, :] + self.sample_fractions[None, :, None] * (ends - starts)[:, None, :]
        )
        axis = self._axis_end - self._axis_start  # (n_obs, 3)
        rel = samples[:, :, None, :] - self._axis_start[None, None, :, :]  # (L, S, O, 3)
        t = np.clip(np.einsum("lsoi,oi->lso", rel, axis) / np.einsum("oi,oi->o", axis, axis), 0, 1)
        closest = self._axis_start[None, None] + t[..., None] * axis[None, None]
        offset = samples[:, :, None, :] - closest
        norm = np.linalg.norm(offset, axis=-1)  # (L, S, O)
        gap = norm - self._radii[None, None, :] - self.link_radius
        best = np.argmin(gap, axis=1)  # (L, O)
        li, oi = np.meshgrid(np.arange(n_links), np.arange(n_obs), indexing="ij")
        distances = gap[li, best, oi]
        points = samples[li, best]
        vectors = offset[li, best, oi]
        lengths = norm[li, best, oi]
        directions = np.where(
            lengths[..., None] > 1e-12, vectors / np.maximum(lengths, 1e-12)[..., None], 0.0
        )
        return distances, points, directions

    def compute(
        self,
        M: npt.ArrayLike,
        link_jacobians: npt.ArrayLike,
        link_origins: npt.ArrayLike,
        link_ends: npt.ArrayLike,
    ) -> ObstacleAvoidanceOutput:
        """τ_avoid, eq. (58).

        Args:
            M: Mass matrix of the joints [kg m²], shape (n, n).
            link_jacobians: World-aligned link-frame Jacobians, (n_links, 6, n).
            link_origins: Link frame origins = link start points [m], (n_links, 3).
            link_ends: Link far ends [m], (n_links, 3).
        """
        M = np.asarray(M, dtype=float)
        distances, points, directions = self.distances(link_origins, link_ends)
        magnitudes = obstacle_magnitude(distances, self.gains)
        links, obstacles = np.nonzero(magnitudes > 0.0)
        torque = np.zeros(M.shape[0])
        if links.size:
            forces = magnitudes[links, obstacles, None] * directions[links, obstacles]
            torque = link_wrench_torque(
                link_jacobians, link_origins, links, points[links, obstacles], forces
            )
            if self.mass_weighted:
                torque = M @ torque
        return ObstacleAvoidanceOutput(torque, distances, magnitudes, points, directions)


class SelfCollisionOutput(NamedTuple):
    """What :meth:`SelfCollisionAvoidance.compute` produced.

    Attributes:
        torque: τ_self after the null-space projection [N m], shape (n,).
        unprojected: J_iᵀ f_i + J_jᵀ f_j before projection [N m], shape (n,).
        distances: Surface distance per pair [m], shape (n_pairs,).
        magnitudes: h_self per pair, shape (n_pairs,).
    """

    torque: np.ndarray
    unprojected: np.ndarray
    distances: np.ndarray
    magnitudes: np.ndarray


class SelfCollisionAvoidance:
    """τ_self of eqs. (59)-(61) between pairs of links, in the primary tasks' null space.

    Args:
        pairs: Link pairs (1-based link numbers), e.g. the virtual end-effector's links
            against the rest; adjacent links (|i − j| < 2) are rejected (they always touch).
        gains: k1, k2, d_safety, d_0.
        link_radius: Capsule radius [m].
        null_space: ``"dynamic"`` (default, J_aug M⁻¹ τ_self = 0) or ``"paper"``
            (I − J^# J, J_aug τ_self = 0); see the module docstring.
        damping_threshold: Regularisation of the projector.
    """

    def __init__(
        self,
        pairs: Sequence[tuple[int, int]],
        gains: SelfCollisionGains | None = None,
        link_radius: float = 0.05,
        null_space: str = "dynamic",
        damping_threshold: float = DEFAULT_DAMPING_THRESHOLD,
    ) -> None:
        array = np.asarray(pairs, dtype=object)
        if array.ndim != 2 or array.shape[1] != 2 or array.shape[0] == 0:
            raise InvalidParameterError("pairs", pairs, "a non-empty list of (i, j) link pairs")
        for i, j in array.tolist():
            for link in (i, j):
                if isinstance(link, bool) or not isinstance(link, int | np.integer) or link < 1:
                    raise InvalidParameterError("pairs", (i, j), "link numbers >= 1")
            if abs(i - j) < 2:
                raise InvalidParameterError("pairs", (i, j), "non-adjacent links (|i - j| >= 2)")
        self.pairs = np.asarray(array.tolist(), dtype=int)
        self.gains = SelfCollisionGains() if gains is None else gains
        if not isinstance(self.gains, SelfCollisionGains):
            raise InvalidParameterError("gains", self.gains, "a SelfCollisionGains")
        self.link_radius = positive("link_radius", link_radius)
        if null_space not in ("dynamic", "paper"):
            raise InvalidParameterError("null_space", null_space, "'dynamic' or 'paper'")
        self.null_space = null_space
        self.damping_threshold = damping_threshold

    def distances(
        self, link_starts: npt.ArrayLike, link_ends: npt.ArrayLike
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(surface distance (n_pairs,), p_i (n_pairs, 3), p_j (n_pairs, 3)) of the pairs."""
        starts = _points("link_starts", link_starts)
        ends = _points("link_ends", link_ends)
        if self.pairs.max() > starts.shape[0]:
            raise InvalidParameterError(
                "pairs", self.pairs.tolist(), f"link numbers in 1..{starts.shape[0]}"
            )
        i = self.pairs[:, 0] - 1
        j = self.pairs[:, 1] - 1
        p_i, p_j = closest_points_on_segments(starts[i], ends[i], starts[j], ends[j])
        distance = np.linalg.norm(p_i - p_j, axis=1) - 2.0 * self.link_radius
        return distance, p_i, p_j

    def compute(
        self,
        M: npt.ArrayLike,
        link_jacobians: npt.ArrayLike,
        link_origins: npt.ArrayLike,
        link_ends: npt.ArrayLike,
        J_aug: npt.ArrayLike | None = None,
    ) -> SelfCollisionOutput:
        """τ_self, eq. (61).

        Args:
            M: Mass matrix of the joints [kg m²], shape (n, n).
            link_jacobians: World-aligned link-frame Jacobians, (n_links, 6, n).
            link_origins: Link frame origins [m], (n_links, 3).
            link_ends: Link far ends [m], (n_links, 3).
            J_aug: Stacked Jacobian of the primary tasks, shape (m, n); None or m = 0 for no
                projection.
        """
        M = np.asarray(M, dtype=float)
        n = M.shape[0]
        distance, p_i, p_j = self.distances(link_origins, link_ends)
        magnitude = self_collision_magnitude(distance, self.gains)
        separation = p_i - p_j
        length = np.linalg.norm(separation, axis=1)
        direction = np.where(
            length[:, None] > 1e-12, separation / np.maximum(length, 1e-12)[:, None], 0.0
        )
        force = magnitude[:, None] * direction
        links = np.concatenate([self.pairs[:, 0] - 1, self.pairs[:, 1] - 1])
        points = np.concatenate([p_i, p_j])
        forces = np.concatenate([force, -force])
        unprojected = link_wrench_torque(link_jacobians, link_origins, links, points, forces)
        torque = unprojected
        if J_aug is not None and np.asarray(J_aug).size:
            J = np.atleast_2d(np.asarray(J_aug, dtype=float))
            if J.shape[1] != n:
                raise InvalidParameterError("J_aug", J.shape, f"shape (m, {n})")
            if self.null_space == "dynamic":
                torque = null_space_projector(M, J, self.damping_threshold) @ unprojected
            else:
                pinv = dynamically_consistent_pinv(M, J, self.damping_threshold)
                torque = unprojected - pinv @ (J @ unprojected)
        return SelfCollisionOutput(torque, unprojected, distance, magnitude)
