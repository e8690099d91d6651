"""The geometry floor: closest points of segments (four forms), rotations, skew."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import (
    axis_segment,
    closest_points_of_segment_pair,
    closest_points_of_segment_stack,
    closest_points_of_segment_stack_into,
    closest_points_on_segments,
    closest_points_segments,
    cross,
    cross_rows,
    pose_axis_segment,
    quaternion_to_matrix,
    skew,
)


def test_closest_points_match_brute_force(rng: np.random.Generator) -> None:
    grid = np.linspace(0.0, 1.0, 401)
    for case in range(20):
        a0, a1, b0 = rng.standard_normal((3, 3))
        b1 = b0 + (a1 - a0) * 0.7 if case % 5 == 0 else rng.standard_normal(3)  # some parallel
        p_a, p_b = closest_points_on_segments(a0[None], a1[None], b0[None], b1[None])
        on_a = a0 + grid[:, None] * (a1 - a0)
        on_b = b0 + grid[:, None] * (b1 - b0)
        brute = np.min(np.linalg.norm(on_a[:, None] - on_b[None], axis=-1))
        found = float(np.linalg.norm(p_a - p_b))
        assert found <= brute + 1e-12, f"case {case}: {found} > brute-force {brute}"
        resolution = (np.linalg.norm(a1 - a0) + np.linalg.norm(b1 - b0)) / (len(grid) - 1)
        assert found >= brute - resolution, f"case {case}: {found} far below brute {brute}"


def _segment_cases(rng: np.random.Generator) -> np.ndarray:
    """[a0, a1, b0, b1] of general, parallel, crossing and zero-length pairs, (4, m, 3)."""
    cases = [rng.standard_normal((4, 3)) for _ in range(30)]
    a0, a1, b0 = rng.standard_normal((3, 3))
    cases.append(np.array([a0, a1, b0, b0 + 0.7 * (a1 - a0)]))  # parallel
    cases.append(np.array([a0, a1, a0, a1]))  # the same segment
    cases.append(np.array([a0, a0, b0, b0 + a1]))  # a point and a segment
    cases.append(np.array([a0, a0, b0, b0]))  # two points
    cases.append(np.array([a0, a1, a0 + 0.5 * (a1 - a0) - b0, a0 + 0.5 * (a1 - a0) + b0]))
    return np.stack(cases, axis=1)


def test_stacked_scalar_and_reference_closest_points_agree(
    rng: np.random.Generator,
) -> None:
    queries = _segment_cases(rng)
    p_a, p_b = closest_points_on_segments(*queries)
    stacked = closest_points_of_segment_stack(queries)
    assert stacked.shape == (2, queries.shape[1], 3)
    assert np.allclose(stacked[0], p_a, atol=1e-14) and np.allclose(stacked[1], p_b, atol=1e-14)
    for k in range(queries.shape[1]):
        q_a, q_b = closest_points_of_segment_pair(*queries[:, k])
        assert np.allclose(q_a, p_a[k], atol=1e-13) and np.allclose(q_b, p_b[k], atol=1e-13), k
    reference = closest_points_segments(*queries)
    assert np.allclose(reference.point_a, p_a, atol=1e-13), "the checked reference form"
    assert np.allclose(reference.point_b, p_b, atol=1e-13), "the checked reference form"
    single = closest_points_on_segments(queries[0, 0], queries[1, 0], queries[2], queries[3])
    assert np.allclose(single[1][0], p_b[0], atol=1e-14), "broadcasting one first segment"
    with pytest.raises(InvalidParameterError, match="segments"):
        closest_points_of_segment_stack(queries[:3])


def test_compiled_stack_equals_the_array_form(rng: np.random.Generator) -> None:
    # the degenerate cases, and seeded link-like segments (unit scale, 0.1-1 m apart)
    links = rng.uniform(-1.0, 1.0, (4, 200, 3))
    for queries in (_segment_cases(rng), links):
        out = np.full((2, queries.shape[1], 3), np.nan)
        closest_points_of_segment_stack_into(queries, out)
        reference = closest_points_of_segment_stack(queries)
        assert np.max(np.abs(out - reference)) <= 1e-12
    empty = np.zeros((2, 0, 3))
    closest_points_of_segment_stack_into(np.zeros((4, 0, 3)), empty)  # no pairs: nothing


def test_skew_and_cross_are_the_cross_product(rng: np.random.Generator) -> None:
    a, b = rng.standard_normal((2, 3))
    assert np.allclose(skew(a) @ b, np.cross(a, b), atol=1e-15)
    assert np.allclose(cross(a, b), np.cross(a, b), atol=1e-15)
    rows_a, rows_b = rng.standard_normal((2, 7, 3))
    assert np.array_equal(cross_rows(rows_a, rows_b), np.cross(rows_a, rows_b))
    assert np.allclose(skew(a), pin.skew(a))


def test_quaternion_is_xyzw_and_checked(rng: np.random.Generator) -> None:
    angle = 0.3
    z_turn = [0.0, 0.0, np.sin(angle / 2), np.cos(angle / 2)]  # [x, y, z, w]
    R = quaternion_to_matrix(z_turn)
    assert np.allclose(R, pin.utils.rotate("z", angle), atol=1e-15)
    with pytest.raises(InvalidStateError, match="quaternion"):
        quaternion_to_matrix([0.0, 0.0, 0.0, 2.0])
    start, end = pose_axis_segment([1.0, 2.0, 3.0, *z_turn], 2.0)
    assert np.allclose(start, [1.0, 2.0, 2.0]) and np.allclose(end, [1.0, 2.0, 4.0])
    start, end = axis_segment([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], 1.0)
    assert np.allclose(start, [-0.5, 0.0, 0.0]) and np.allclose(end, [0.5, 0.0, 0.0])
