"""The witness pairs of the collision barriers: link capsules against obstacles and each other.

:class:`CapsulePairs` is the ``pairs`` callable of a
:class:`~hrsm.control.qp.constraints.DistanceBarrier`. Each tick it takes the link axis
segments of :meth:`ControlState.link_axes` and finds, in ONE vectorised call over every candidate
pair (:func:`hrsm.geometry.closest_points_of_segment_stack`), the closest points of

* each chosen link's axis and each fixed obstacle cylinder's axis (link–obstacle), and
* each link of ``group_a`` and each link of ``group_b`` (link–link; adjacent links, which
  touch at their joint by construction, are never paired).

The surface distance is d = ‖p_a − p_b‖ − r_a − r_b (capsule–capsule exact; capsule–cylinder
exact while the closest point is on the cylinder's side, which is where a link meets a long
obstacle). ``tests/test_qp_barrier_pairs.py`` holds these points and distances against coal's
``distance`` with its closest points. Pairs with d below ``influence`` become
:class:`~hrsm.control.qp.constraints.WitnessPair` values with the points on the axes and
``offset = r_a + r_b``, so the barrier's d, ḋ and J_rel are those of the surfaces.

Units: [m].
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from hrsm.control.qp.barrier_kernel import (
    PairsParams,
    PairsWork,
    capsule_distances_kernel,
    gather_witness_kernel,
    select_pairs_kernel,
)
from hrsm.control.qp.constraints import WitnessPair, WitnessRows
from hrsm.control.state import ControlState
from hrsm.errors import InvalidParameterError
from hrsm.jit import as_struct
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder
from hrsm.validation import positive

__all__ = ["CapsulePairs"]


class CapsulePairs:
    """``pairs(state) -> list[WitnessPair]`` of the pairs closer than ``influence``.

    Args:
        robot: The arm (capsule radius, link count).
        influence: Surface distance [m] below which a pair is returned, > 0.
        obstacle_links: Links (1-based) paired with every obstacle.
        obstacles: Fixed cylinders.
        group_a: Links (1-based) paired with every link of ``group_b`` (self-collision).
        group_b: See ``group_a``.
        chain_minima: Keep only the pairs whose distance is a local minimum along the chain
            (not larger than the same obstacle's distance to the neighbouring links, or, for
            link pairs, than that of the pairs one link over). Neighbouring links near one
            obstacle give nearly parallel rows that meet at their common joint, a degenerate
            set on which the solver crawls.

    Attributes:
        n_pairs: Number of candidate pairs checked each tick.
        last_distances: Surface distances of every candidate pair at the last call [m].
    """

    def __init__(
        self,
        robot: Robot,
        influence: float,
        *,
        obstacle_links: Sequence[int] = (),
        obstacles: Sequence[Cylinder] = (),
        group_a: Sequence[int] = (),
        group_b: Sequence[int] = (),
        chain_minima: bool = True,
    ) -> None:
        n = robot.n_links
        self.influence = positive("influence", influence)

        def links(name: str, values: Sequence[int]) -> np.ndarray:
            chosen = [int(v) for v in values]
            if any(not 1 <= v <= n for v in chosen) or len(set(chosen)) != len(chosen):
                raise InvalidParameterError(name, list(values), f"distinct link numbers 1..{n}")
            return np.asarray(chosen, dtype=int) - 1

        obstacle_links_ = links("obstacle_links", obstacle_links)
        for index, obstacle in enumerate(obstacles):
            if not isinstance(obstacle, Cylinder):
                raise InvalidParameterError(f"obstacles[{index}]", obstacle, "a Cylinder")
        if obstacles and not obstacle_links_.size:
            raise InvalidParameterError("obstacle_links", [], "links to pair with the obstacles")
        a, b = links("group_a", group_a), links("group_b", group_b)
        if (a.size == 0) != (b.size == 0):
            raise InvalidParameterError("group_a, group_b", (list(group_a), list(group_b)), "both")
        radius = float(robot.arm.link.capsule_radius)
        # link-obstacle pairs
        link_o = np.repeat(obstacle_links_, len(obstacles))
        obstacle_index = np.tile(np.arange(len(obstacles)), obstacle_links_.size)
        ends = np.array(
            [
                [
                    np.asarray(c.center) - 0.5 * c.length * np.asarray(c.axis),
                    np.asarray(c.center) + 0.5 * c.length * np.asarray(c.axis),
                ]
                for c in obstacles
            ]
        ).reshape(-1, 2, 3)
        self._obstacle_ends = ends[obstacle_index] if len(obstacles) else np.zeros((0, 2, 3))
        self._link_o = link_o
        self._offset_o = radius + np.array([obstacles[i].radius for i in obstacle_index])
        # link-link pairs, not adjacent, each unordered pair once
        pairs = sorted(
            {(min(i, j), max(i, j)) for i in a.tolist() for j in b.tolist() if abs(i - j) > 1}
        )
        self._link_a = np.array([p[0] for p in pairs], dtype=int)
        self._link_b = np.array([p[1] for p in pairs], dtype=int)
        self._offset_s = np.full(len(pairs), 2.0 * radius)
        self.n_pairs = link_o.size + len(pairs)
        self._queries = np.empty((4, self.n_pairs, 3))
        if link_o.size:
            self._queries[2, : link_o.size] = self._obstacle_ends[:, 0]
            self._queries[3, : link_o.size] = self._obstacle_ends[:, 1]
        self._offsets = np.concatenate([self._offset_o, self._offset_s])
        self._first = np.concatenate([link_o, self._link_a]).astype(np.int64)
        self._second = np.concatenate([np.zeros(link_o.size, int), self._link_b]).astype(np.int64)
        self._points = np.zeros((2, self.n_pairs, 3))  # the kernels' outputs, reused
        self._distances = np.full(self.n_pairs, np.inf)
        self._selected = np.zeros(self.n_pairs, dtype=np.int64)
        self.last_distances = self._distances
        self._no_rows = WitnessRows(
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 3)),
            np.zeros(0, dtype=np.int64),
            np.zeros((0, 3)),
            np.zeros((0, 3)),
            np.zeros(0),
        )
        for array in self._no_rows:
            array.flags.writeable = False
        self._joints: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # per link_joints
        # neighbours of each pair along the chain: (link ± 1, same obstacle) for link-obstacle
        # pairs, (i ± 1, j) and (i, j ± 1) for link-link pairs; -1 where there is none
        key = {
            ("o", int(k), int(o)): n
            for n, (k, o) in enumerate(zip(link_o, obstacle_index, strict=True))
        }
        start = link_o.size
        key.update({("s", i, j): start + n for n, (i, j) in enumerate(pairs)})
        neighbours = np.full((self.n_pairs, 4), -1, dtype=int)
        for n, (k, o) in enumerate(zip(link_o.tolist(), obstacle_index.tolist(), strict=True)):
            neighbours[n, :2] = [key.get(("o", k - 1, o), -1), key.get(("o", k + 1, o), -1)]
        for n, (i, j) in enumerate(pairs):
            candidates = [(i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)]
            neighbours[start + n] = [
                key.get(("s", min(a, b), max(a, b)), -1) if abs(a - b) > 1 else -1
                for a, b in candidates
            ]
        self.chain_minima = bool(chain_minima)
        self.params = PairsParams(
            self._first,
            self._second,
            int(link_o.size),
            self._offsets,
            neighbours.astype(np.int64),
            float(self.influence),
            self.chain_minima,
        )
        self.work = PairsWork(self._queries, self._points, self._distances, self._selected)
        self._params, self._work = as_struct(self.params), as_struct(self.work)

    def distances(self, state: ControlState) -> tuple[np.ndarray, np.ndarray]:
        """(closest points [p_a, p_b] on the axes, shape (2, m, 3); surface distances (m,)).

        One compiled call; both arrays are this object's, overwritten by the next call.
        """
        if self.n_pairs == 0:
            return np.zeros((2, 0, 3)), np.zeros(0)
        starts, ends = state.link_axes()
        capsule_distances_kernel(self._params, self._work, starts, ends)
        return self._points, self._distances

    def rows(self, state: ControlState) -> WitnessRows:
        """The witness pairs with surface distance below ``influence``, stacked."""
        self.distances(state)
        count = select_pairs_kernel(self._params, self._work) if self.n_pairs else 0
        if count == 0:
            return self._no_rows
        joints = state.link_joints
        if self._joints is None or self._joints[0] is not joints:
            joints_a = np.concatenate([joints[self._link_o], joints[self._link_a]])
            joints_b = np.concatenate([np.zeros(self._link_o.size, int), joints[self._link_b]])
            self._joints = (joints, joints_a.astype(np.int64), joints_b.astype(np.int64))
        _, joints_a, joints_b = self._joints
        rows = WitnessRows(
            np.empty(count, dtype=np.int64),
            np.empty((count, 3)),
            np.empty(count, dtype=np.int64),
            np.empty((count, 3)),
            np.empty((count, 3)),
            np.empty(count),
        )
        gather_witness_kernel(self._params, self._work, joints_a, joints_b, rows)
        return rows

    def __call__(self, state: ControlState) -> list[WitnessPair]:
        """The witness pairs with surface distance below ``influence``."""
        rows = self.rows(state)
        return [
            WitnessPair(int(ja), pa, int(jb), pb, n, float(o))
            for ja, pa, jb, pb, n, o in zip(*rows, strict=True)
        ]

    def __repr__(self) -> str:
        return f"CapsulePairs({self.n_pairs} pairs, influence {self.influence:g} m)"
