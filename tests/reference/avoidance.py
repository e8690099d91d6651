"""Obstacle and self-collision avoidance, eqs. (56)-(61), in numpy: the compiled steps' reference.

:class:`ObstacleAvoidance` and :class:`SelfCollisionAvoidance` are the readable laws;
:func:`obstacle_step`, :func:`self_collision_step`, :func:`obstacle_queries` and
:func:`self_collision_queries` have the signatures of :mod:`hrsm.control.avoidance`'s
compiled functions (same Params and Work) and compute the same in array form.

**Obstacles** (eqs. 56-58). Each link is sampled on its axis at 1/4 and 3/4 of its length.
The distance of a sample p to a cylinder obstacle (taken as the capsule around its axis:
conservative near the caps) is d = ‖p − c(p)‖ − R_obstacle − r_link, c(p) the closest point of
the obstacle's axis. For every (link, obstacle) pair with d_min < d_safety + d_0, at the sample
achieving d_min,

    h = k_p1 (e^{k_p2 (d_safety + d_0 − d_min)} − 1),   f = h (p − c)/‖p − c‖          (56)-(57)
    τ_avoid = M Jᵀ f   (or Jᵀ f with ``mass_weighted=False``)                        (58)

pushing the link away from the obstacle (spec §5: the scrape's "p_closest − p_desired" is not
what the text describes).

**Self-collision** (eqs. 59-61). For each pair of links (i, j), the closest points p_i, p_j of
their axes give d = ‖p_i − p_j‖ − 2 r_link and

    h = k1 / (1 + e^{k2 (d − (d_safety + d_0))})                                      (59)
    f_i = h (p_i − p_j)/‖p_i − p_j‖ on link i at p_i, −f_i on link j at p_j           (60)
    τ_self = N (J_iᵀ f_i + J_jᵀ f_j)                                                 (61)

with N the null-space projector of the primary tasks' Jacobian J_aug: ``null_space="dynamic"``
(default) N = I − J_augᵀ (J_aug^#)ᵀ, so J_aug M⁻¹ τ_self = 0; ``"paper"`` the literal
I − J_aug^# J_aug (J_aug τ_self = 0, not dynamically consistent).

Forces at points map to torques by J_pᵀ f = J_k,linᵀ f + J_k,angᵀ ((p − o_k) × f) for link k
with origin o_k; ``compute_with`` takes that map (e.g.
:func:`tests.reference.state.point_forces_torque`) and the closest points of
``segment_queries`` computed elsewhere (batched). Units: [m], [N], [N m].
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.control.avoidance import (
    LINK_SAMPLE_FRACTIONS,
    ObstacleParams,
    ObstacleWork,
    SelfCollisionParams,
    SelfCollisionWork,
)
from hrsm.control.gains import AvoidanceGains, SelfCollisionGains
from hrsm.control.mass import MassSolver
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.errors import InvalidParameterError
from hrsm.geometry import closest_points_of_segment_stack
from hrsm.model.world import Cylinder
from hrsm.validation import all_finite, positive
from tests.reference.projection import (
    apply_constraint_projector,
    damped_spd_inverse,
    dynamically_consistent_pinv,
)

__all__ = [
    "LINK_SAMPLE_FRACTIONS",
    "ClosestPoints",
    "ObstacleAvoidance",
    "ObstacleAvoidanceOutput",
    "SelfCollisionAvoidance",
    "SelfCollisionOutput",
    "WrenchTorque",
    "link_wrench_torque",
    "obstacle_magnitude",
    "self_collision_magnitude",
]

#: Σ J_pᵀ f of forces on links: (0-based links (m,), points (m, 3), forces (m, 3)) -> (n,).
WrenchTorque = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]

#: Closest points (p_a, p_b) of a term's segment queries, each (m, 3), e.g. the (2, m, 3)
#: result of :func:`closest_points_of_segment_stack`.
ClosestPoints = np.ndarray | tuple[np.ndarray, np.ndarray]


_ONES3 = np.ones(3)


def _row_dot(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Row-wise dot products of (m, 3) arrays (broadcastable), shape (m,)."""
    return (x * y) @ _ONES3


def _matrix(M: npt.ArrayLike | MassSolver) -> np.ndarray:
    return M.matrix if isinstance(M, MassSolver) else np.asarray(M, dtype=float)


def _points(name: str, value: npt.ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3 or not all_finite(array):
        raise InvalidParameterError(name, array.shape, "finite points of shape (m, 3)")
    return array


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
        self._obstacle_rows = np.zeros(0, dtype=int)

    def segment_queries(self, link_starts: npt.ArrayLike, link_ends: npt.ArrayLike) -> np.ndarray:
        """The segment pairs whose closest points give the distances, [a0, a1, b0, b1].

        One pair per (link, sample, obstacle), in that order: the sample point as a segment of
        zero length (a0 = a1) and the obstacle's axis segment (b0, b1); shape
        (4, n_links · n_samples · n_obstacles, 3). Give their closest points
        (:func:`closest_points_of_segment_stack`, possibly batched with other queries) to
        :meth:`distances` or :meth:`compute_with`.
        """
        starts = _points("link_starts", link_starts)
        ends = _points("link_ends", link_ends)
        if ends.shape != starts.shape:
            raise InvalidParameterError("link_ends", ends.shape, f"shape {starts.shape}")
        return self.queries_of(starts, ends)

    def queries_of(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """:meth:`segment_queries` of link axes already checked: float (n_links, 3) each.

        The per-tick form (the controller's link axes have shapes fixed at its construction).
        """
        n_obs = len(self.obstacles)
        if n_obs == 0:
            return np.zeros((4, 0, 3))
        samples = (
            starts[:, None, :] + self.sample_fractions[None, :, None] * (ends - starts)[:, None, :]
        ).reshape(-1, 3)  # (n_links · n_samples, 3)
        obstacle = self._obstacle_index(samples.shape[0])
        queries = np.empty((4, obstacle.size, 3))
        queries[0] = samples if n_obs == 1 else np.repeat(samples, n_obs, axis=0)
        queries[1] = queries[0]
        queries[2] = self._axis_start[obstacle]
        queries[3] = self._axis_end[obstacle]
        return queries

    def _obstacle_index(self, n_points: int) -> np.ndarray:
        """The obstacle of each query row for n_points sample points (kept between calls)."""
        n_obs = len(self.obstacles)
        if self._obstacle_rows.size != n_points * n_obs:
            self._obstacle_rows = np.tile(np.arange(n_obs), n_points)
        return self._obstacle_rows

    def distances(
        self,
        link_starts: npt.ArrayLike,
        link_ends: npt.ArrayLike,
        closest: ClosestPoints | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """d_min, the sample point achieving it and the push-away direction per pair.

        Args:
            link_starts: Each link's joint position (world) [m], (n_links, 3).
            link_ends: Each link's far end (the next joint) [m], (n_links, 3).
            closest: The closest points of :meth:`segment_queries` if already computed.

        Returns:
            (distances (n_links, n_obs), points (n_links, n_obs, 3), directions (same)).
        """
        starts = _points("link_starts", link_starts)
        n_links, n_obs = starts.shape[0], len(self.obstacles)
        if n_obs == 0:
            _points("link_ends", link_ends)
        elif closest is None:
            closest = closest_points_of_segment_stack(self.segment_queries(starts, link_ends))
        return self.distances_of(n_links, closest)

    def distances_of(
        self, n_links: int, closest: ClosestPoints | None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`distances` of ``n_links`` links from the closest points of their queries.

        The per-tick form: no checks (``closest`` is ignored without obstacles).
        """
        n_obs = len(self.obstacles)
        if n_obs == 0 or closest is None:
            empty = np.zeros((n_links, 0))
            return empty, np.zeros((n_links, 0, 3)), np.zeros((n_links, 0, 3))
        n_samples = self.sample_fractions.size
        shape = (n_links, n_samples, n_obs, 3)
        samples, on_axis = closest[0].reshape(shape), closest[1].reshape(shape)
        offset = samples - on_axis  # from the obstacle's axis to the link
        norm = np.sqrt((offset * offset) @ _ONES3)
        gap = norm - self._radii[None, None, :] - self.link_radius
        best = np.argmin(gap, axis=1)  # (L, O)
        li, oi = np.arange(n_links)[:, None], np.arange(n_obs)[None, :]
        distances = gap[li, best, oi]
        points = samples[li, best, oi]
        vectors = offset[li, best, oi]
        lengths = norm[li, best, oi]
        directions = np.where(
            lengths[..., None] > 1e-12, vectors / np.maximum(lengths, 1e-12)[..., None], 0.0
        )
        return distances, points, directions

    def compute(
        self,
        M: npt.ArrayLike | MassSolver,
        link_jacobians: npt.ArrayLike,
        link_origins: npt.ArrayLike,
        link_ends: npt.ArrayLike,
    ) -> ObstacleAvoidanceOutput:
        """τ_avoid, eq. (58).

        Args:
            M: Mass matrix of the joints [kg m²], shape (n, n) (or its MassSolver).
            link_jacobians: World-aligned link-frame Jacobians, (n_links, 6, n).
            link_origins: Link frame origins = link start points [m], (n_links, 3).
            link_ends: Link far ends [m], (n_links, 3).
        """

        def wrench_torque(links: np.ndarray, points: np.ndarray, forces: np.ndarray) -> np.ndarray:
            return link_wrench_torque(link_jacobians, link_origins, links, points, forces)

        return self.compute_with(M, wrench_torque, link_origins, link_ends)

    def compute_with(
        self,
        M: npt.ArrayLike | MassSolver,
        wrench_torque: WrenchTorque,
        link_starts: npt.ArrayLike,
        link_ends: npt.ArrayLike,
        closest: ClosestPoints | None = None,
    ) -> ObstacleAvoidanceOutput:
        """τ_avoid, eq. (58), mapping the forces to torques with ``wrench_torque``.

        Args:
            M: Mass matrix of the joints [kg m²], shape (n, n) (or its MassSolver).
            wrench_torque: Σ J_pᵀ f of forces at points on links (e.g.
                :func:`tests.reference.state.point_forces_torque`); called
                only when some pair is within the activation distance.
            link_starts: Link start points (joints) [m], (n_links, 3).
            link_ends: Link far ends [m], (n_links, 3).
            closest: The closest points of :meth:`segment_queries` if already computed.
        """
        distances = self.distances(link_starts, link_ends, closest)
        return self._output(_matrix(M), wrench_torque, *distances)

    def _output(
        self,
        M: np.ndarray,
        wrench_torque: WrenchTorque,
        distances: np.ndarray,
        points: np.ndarray,
        directions: np.ndarray,
    ) -> ObstacleAvoidanceOutput:
        """Eqs. (56)-(58) from the pairs' distances, points and directions."""
        magnitudes = obstacle_magnitude(distances, self.gains)
        links, obstacles = np.nonzero(magnitudes > 0.0)
        torque = np.zeros(M.shape[0])
        if links.size:
            forces = magnitudes[links, obstacles, None] * directions[links, obstacles]
            torque = wrench_torque(links, points[links, obstacles], forces)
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
        self._first = self.pairs[:, 0] - 1
        self._second = self.pairs[:, 1] - 1
        self._links = np.concatenate((self._first, self._second))
        self._links.flags.writeable = False  # fixed: a mapping may cache what it derives
        self._largest_link = int(self.pairs.max())
        self._query_rows: tuple[int, np.ndarray] | None = None
        self.gains = SelfCollisionGains() if gains is None else gains
        if not isinstance(self.gains, SelfCollisionGains):
            raise InvalidParameterError("gains", self.gains, "a SelfCollisionGains")
        self.link_radius = positive("link_radius", link_radius)
        if null_space not in ("dynamic", "paper"):
            raise InvalidParameterError("null_space", null_space, "'dynamic' or 'paper'")
        self.null_space = null_space
        self.damping_threshold = damping_threshold

    def segment_queries(self, link_starts: npt.ArrayLike, link_ends: npt.ArrayLike) -> np.ndarray:
        """The segment pairs whose closest points give the distances, [a0, a1, b0, b1].

        One pair per link pair (i, j): link i's axis (a0, a1) and link j's (b0, b1); shape
        (4, n_pairs, 3). See :meth:`ObstacleAvoidance.segment_queries`.
        """
        starts = _points("link_starts", link_starts)
        ends = _points("link_ends", link_ends)
        n_links = starts.shape[0]
        if self._largest_link > n_links or ends.shape != starts.shape:
            raise InvalidParameterError(
                "pairs", self.pairs.tolist(), f"link numbers in 1..{starts.shape[0]}"
            )
        return self.queries_of(starts, ends)

    def queries_of(self, starts: np.ndarray, ends: np.ndarray) -> np.ndarray:
        """:meth:`segment_queries` of link axes already checked: float (n_links, 3) each.

        The per-tick form (the controller's link axes have shapes fixed at its construction).
        """
        n_links = starts.shape[0]
        # rows of [starts; ends]: start_i, end_i, start_j, end_j
        i, j = self._first, self._second
        if self._query_rows is None or self._query_rows[0] != n_links:
            self._query_rows = (n_links, np.stack((i, i + n_links, j, j + n_links)))
        return np.concatenate((starts, ends))[self._query_rows[1]]

    def distances(
        self,
        link_starts: npt.ArrayLike,
        link_ends: npt.ArrayLike,
        closest: ClosestPoints | None = None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(surface distance (n_pairs,), p_i (n_pairs, 3), p_j (n_pairs, 3)) of the pairs.

        ``closest``: the closest points of :meth:`segment_queries` if already computed.
        """
        distance, p_i, p_j, _, _ = self._geometry(link_starts, link_ends, closest)
        return distance, p_i, p_j

    def _geometry(
        self,
        link_starts: npt.ArrayLike,
        link_ends: npt.ArrayLike,
        closest: ClosestPoints | None,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(distance, p_i, p_j, p_i − p_j, ‖p_i − p_j‖) of the pairs."""
        if closest is None:
            closest = closest_points_of_segment_stack(self.segment_queries(link_starts, link_ends))
        p_i, p_j = closest
        separation = p_i - p_j
        length = np.sqrt(_row_dot(separation, separation))
        return length - 2.0 * self.link_radius, p_i, p_j, separation, length

    def compute(
        self,
        M: npt.ArrayLike | MassSolver,
        link_jacobians: npt.ArrayLike,
        link_origins: npt.ArrayLike,
        link_ends: npt.ArrayLike,
        J_aug: npt.ArrayLike | None = None,
    ) -> SelfCollisionOutput:
        """τ_self, eq. (61).

        Args:
            M: Mass matrix of the joints [kg m²], shape (n, n) (or its MassSolver).
            link_jacobians: World-aligned link-frame Jacobians, (n_links, 6, n).
            link_origins: Link frame origins [m], (n_links, 3).
            link_ends: Link far ends [m], (n_links, 3).
            J_aug: Stacked Jacobian of the primary tasks, shape (m, n); None or m = 0 for no
                projection.
        """

        def wrench_torque(links: np.ndarray, points: np.ndarray, forces: np.ndarray) -> np.ndarray:
            return link_wrench_torque(link_jacobians, link_origins, links, points, forces)

        return self.compute_with(M, wrench_torque, link_origins, link_ends, J_aug)

    def compute_with(
        self,
        M: npt.ArrayLike | MassSolver,
        wrench_torque: WrenchTorque,
        link_starts: npt.ArrayLike,
        link_ends: npt.ArrayLike,
        J_aug: npt.ArrayLike | None = None,
        closest: ClosestPoints | None = None,
    ) -> SelfCollisionOutput:
        """τ_self, eq. (61), mapping the forces to torques with ``wrench_torque``.

        Args:
            M: Mass matrix of the joints [kg m²], shape (n, n), or its MassSolver (shared
                with the primary tasks' projectors).
            wrench_torque: Σ J_pᵀ f of forces at points on links (see
                :meth:`ObstacleAvoidance.compute_with`).
            link_starts: Link start points (joints) [m], (n_links, 3).
            link_ends: Link far ends [m], (n_links, 3).
            J_aug: Stacked Jacobian of the primary tasks, shape (m, n); None or m = 0 for no
                projection.
            closest: The closest points of :meth:`segment_queries` if already computed.
        """
        n = _matrix(M).shape[0]
        distance, p_i, p_j, separation, length = self._geometry(link_starts, link_ends, closest)
        magnitude = self_collision_magnitude(distance, self.gains)
        direction = np.where(
            length[:, None] > 1e-12, separation / np.maximum(length, 1e-12)[:, None], 0.0
        )
        force = magnitude[:, None] * direction
        unprojected = wrench_torque(
            self._links, np.concatenate((p_i, p_j)), np.concatenate((force, -force))
        )
        torque = self._project(M, J_aug, unprojected, n)
        return SelfCollisionOutput(torque, unprojected, distance, magnitude)

    def _project(
        self,
        M: npt.ArrayLike | MassSolver,
        J_aug: npt.ArrayLike | None,
        unprojected: np.ndarray,
        n: int,
    ) -> np.ndarray:
        """N τ of eq. (61) with the configured null space (τ itself without J_aug)."""
        if J_aug is None or not np.asarray(J_aug).size:
            return unprojected
        J = np.atleast_2d(np.asarray(J_aug, dtype=float))
        if J.shape[1] != n:
            raise InvalidParameterError("J_aug", J.shape, f"shape (m, {n})")
        if self.null_space == "dynamic":
            return apply_constraint_projector(M, J, unprojected, self.damping_threshold)
        pinv = dynamically_consistent_pinv(M, J, self.damping_threshold)
        return unprojected - pinv @ (J @ unprojected)


# --------------------------------------------------------------------------------------------
# The compiled functions of hrsm.control.avoidance, in array form (same signatures)
# --------------------------------------------------------------------------------------------
def _joint_torque(wrench: np.ndarray, support: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """τ_j = Σ_k support[j, k] J_jᵀ w_k of link wrenches [f; p × f] (n_links, 6)."""
    return np.sum(support * (jacobian.T @ wrench.T), axis=1)


def _link_wrench(n_links: int, links: np.ndarray, points: np.ndarray, forces: np.ndarray):
    wrench = np.zeros((n_links, 6))
    np.add.at(wrench[:, :3], links, forces)
    np.add.at(wrench[:, 3:], links, np.cross(points, forces))
    return wrench


def obstacle_queries(params: ObstacleParams, starts, ends, out) -> None:
    """:func:`hrsm.control.avoidance.obstacle_queries`: samples against the obstacles' axes."""
    n_obs = params.radii.size
    samples = starts[:, None, :] + params.fractions[None, :, None] * (ends - starts)[:, None, :]
    samples = np.repeat(samples.reshape(-1, 3), n_obs, axis=0)
    obstacle = np.tile(np.arange(n_obs), samples.shape[0] // max(n_obs, 1))
    out[0] = out[1] = samples
    out[2], out[3] = params.axis_starts[obstacle], params.axis_ends[obstacle]


def obstacle_step(
    params: ObstacleParams, work: ObstacleWork, closest, support, jacobian, M
) -> float:
    """:func:`hrsm.control.avoidance.obstacle_step`, eqs. (56)-(58), in array form."""
    n_links, n_obs = work.distances.shape
    shape = (n_links, params.fractions.size, n_obs, 3)
    samples, on_axis = np.asarray(closest[0]).reshape(shape), np.asarray(closest[1]).reshape(shape)
    offset = samples - on_axis
    norm = np.sqrt((offset * offset) @ _ONES3)
    gap = norm - params.radii[None, None, :] - params.link_radius
    best = np.argmin(gap, axis=1) if n_obs else np.zeros((n_links, 0), dtype=int)
    li, oi = np.arange(n_links)[:, None], np.arange(n_obs)[None, :]
    work.distances[:] = gap[li, best, oi]
    work.points[:] = samples[li, best, oi]
    lengths = norm[li, best, oi][..., None]
    work.directions[:] = np.where(
        lengths > 1e-12, offset[li, best, oi] / np.maximum(lengths, 1e-12), 0.0
    )
    d, act = work.distances, params.activation
    work.magnitudes[:] = np.where(d < act, params.kp1 * np.expm1(params.kp2 * (act - d)), 0.0)
    forces = work.magnitudes[..., None] * work.directions
    links = np.repeat(np.arange(n_links), n_obs)
    wrench = _link_wrench(n_links, links, work.points.reshape(-1, 3), forces.reshape(-1, 3))
    torque = _joint_torque(wrench, support, jacobian)
    work.torque[:] = M @ torque if params.mass_weighted else torque
    return float(d.min()) if d.size else np.inf


def self_collision_queries(params: SelfCollisionParams, starts, ends, out) -> None:
    """:func:`hrsm.control.avoidance.self_collision_queries`: link i's axis against j's."""
    i, j = params.first, params.second
    out[0], out[1], out[2], out[3] = starts[i], ends[i], starts[j], ends[j]


def self_collision_step(
    params: SelfCollisionParams, work: SelfCollisionWork, closest, support, jacobian, L_inv, rows
) -> float:
    """:func:`hrsm.control.avoidance.self_collision_step`, eqs. (59)-(61), in array form."""
    p_i, p_j = np.asarray(closest[0]), np.asarray(closest[1])
    separation = p_i - p_j
    length = np.sqrt(_row_dot(separation, separation))
    work.distance[:] = length - 2.0 * params.link_radius
    work.magnitude[:] = (
        params.k1 * 0.5 * (1.0 - np.tanh(0.5 * params.k2 * (work.distance - params.threshold)))
    )
    direction = np.where(
        length[:, None] > 1e-12, separation / np.maximum(length, 1e-12)[:, None], 0.0
    )
    force = work.magnitude[:, None] * direction
    links = np.concatenate((params.first, params.second))
    wrench = _link_wrench(
        work.wrench.shape[0], links, np.concatenate((p_i, p_j)), np.concatenate((force, -force))
    )
    tau = work.unprojected
    tau[:] = _joint_torque(wrench, support, jacobian)
    if rows.shape[0] == 0:
        work.torque[:] = tau
    else:
        X = L_inv.T @ (L_inv @ rows.T)  # M⁻¹ J_augᵀ
        S = rows @ X
        if not np.all(np.isfinite(S)):
            return np.nan
        S_inv = damped_spd_inverse(S, params.damping_threshold)
        if params.dynamic:
            work.torque[:] = tau - rows.T @ (S_inv @ (X.T @ tau))
        else:
            work.torque[:] = tau - X @ (S_inv @ (rows @ tau))
    return float(work.distance.min())
