"""coal's capsule distances against the closed-form eq. (8) (segment-segment, clamped)."""

from __future__ import annotations

import coal
import numpy as np
import numpy.testing as npt
import pinocchio as pin
import pytest

from hrsm.contact import (
    DISTANCE_TOLERANCE,
    capsule_capsule_distance,
    capsule_cylinder_side_distance,
    closest_points_segments,
)
from hrsm.errors import GeometryError, InvalidParameterError

Z = np.array([0.0, 0.0, 1.0])


def _unit(rng: np.random.Generator, n: int) -> np.ndarray:
    vectors = rng.normal(size=(n, 3))
    return vectors / np.linalg.norm(vectors, axis=1, keepdims=True)


def _placement(centre: np.ndarray, direction: np.ndarray) -> coal.Transform3s:
    rotation = pin.Quaternion.FromTwoVectors(Z, direction).matrix()
    return coal.Transform3s(rotation, centre)


def _coal_distance(shape_a, centre_a, dir_a, shape_b, centre_b, dir_b):
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    request.gjk_tolerance = DISTANCE_TOLERANCE
    request.epa_tolerance = DISTANCE_TOLERANCE
    result = coal.DistanceResult()
    distance = coal.distance(
        shape_a, _placement(centre_a, dir_a), shape_b, _placement(centre_b, dir_b), request, result
    )
    return (
        distance,
        np.array(result.getNearestPoint1()),
        np.array(result.getNearestPoint2()),
        np.array(result.normal),
    )


def _capsule_pairs(rng: np.random.Generator) -> dict[str, np.ndarray]:
    """1200 capsule pairs: 600 general, 300 exactly (anti)parallel, 300 crossing closely."""
    n_general, n_parallel, n_crossing = 600, 300, 300
    n = n_general + n_parallel + n_crossing
    half_a = rng.uniform(0.05, 0.2, n)
    half_b = rng.uniform(0.05, 0.2, n)
    radius_a = rng.uniform(0.02, 0.08, n)
    radius_b = rng.uniform(0.02, 0.08, n)
    dir_a = _unit(rng, n)
    dir_b = _unit(rng, n)
    centre_a = rng.uniform(-0.15, 0.15, (n, 3))
    centre_b = np.zeros((n, 3))
    # parallel: same or opposite direction, offset sideways and along the axis
    par = slice(n_general, n_general + n_parallel)
    sign = rng.choice([-1.0, 1.0], n_parallel)
    dir_b[par] = sign[:, None] * dir_a[par]
    side = _unit(rng, n_parallel)
    side -= np.einsum("ij,ij->i", side, dir_a[par])[:, None] * dir_a[par]
    side /= np.linalg.norm(side, axis=1, keepdims=True)
    centre_a[par] = (
        side * rng.uniform(0.01, 0.2, n_parallel)[:, None]
        + dir_a[par] * rng.uniform(-0.4, 0.4, n_parallel)[:, None]
    )
    # crossing: B passes over A's interior at a small perpendicular offset (often penetrating)
    cro = slice(n_general + n_parallel, n)
    centre_a[cro] = 0.0
    perpendicular = np.cross(dir_a[cro], dir_b[cro])
    perpendicular /= np.linalg.norm(perpendicular, axis=1, keepdims=True)
    offset = rng.uniform(0.001, 0.15, n_crossing)
    along_a = rng.uniform(-0.5, 0.5, n_crossing) * half_a[cro]
    along_b = rng.uniform(-0.5, 0.5, n_crossing) * half_b[cro]
    centre_b[cro] = (
        along_a[:, None] * dir_a[cro]
        + offset[:, None] * perpendicular
        - along_b[:, None] * dir_b[cro]
    )
    return {
        "half_a": half_a,
        "half_b": half_b,
        "radius_a": radius_a,
        "radius_b": radius_b,
        "dir_a": dir_a,
        "dir_b": dir_b,
        "centre_a": centre_a,
        "centre_b": centre_b,
        "parallel": np.r_[
            np.zeros(n_general, bool), np.ones(n_parallel, bool), np.zeros(n_crossing, bool)
        ],
    }


def test_capsule_capsule_matches_closed_form_eq8() -> None:
    rng = np.random.default_rng(8)
    pairs = _capsule_pairs(rng)
    a1 = pairs["centre_a"] - pairs["half_a"][:, None] * pairs["dir_a"]
    a2 = pairs["centre_a"] + pairs["half_a"][:, None] * pairs["dir_a"]
    b1 = pairs["centre_b"] - pairs["half_b"][:, None] * pairs["dir_b"]
    b2 = pairs["centre_b"] + pairs["half_b"][:, None] * pairs["dir_b"]
    closed = capsule_capsule_distance(a1, a2, pairs["radius_a"], b1, b2, pairs["radius_b"])
    assert closed.valid.all(), "random pairs must not have intersecting axes"
    n = len(closed.distance)
    assert n >= 1000
    coal_distance = np.empty(n)
    coal_a = np.empty((n, 3))
    coal_b = np.empty((n, 3))
    coal_normal = np.empty((n, 3))
    for k in range(n):
        capsule_a = coal.Capsule(pairs["radius_a"][k], 2.0 * pairs["half_a"][k])
        capsule_b = coal.Capsule(pairs["radius_b"][k], 2.0 * pairs["half_b"][k])
        coal_distance[k], coal_a[k], coal_b[k], coal_normal[k] = _coal_distance(
            capsule_a,
            pairs["centre_a"][k],
            pairs["dir_a"][k],
            capsule_b,
            pairs["centre_b"][k],
            pairs["dir_b"][k],
        )
    penetrating = closed.distance < 0.0
    assert 100 < penetrating.sum() < n - 100, "the sample must mix separated and penetrating pairs"
    npt.assert_allclose(
        coal_distance, closed.distance, rtol=0, atol=1e-7, err_msg="capsule-capsule distance"
    )
    # coal's normal points from A to B, the closed form's from B into A
    npt.assert_allclose(-coal_normal, closed.normal, rtol=0, atol=1e-7, err_msg="normal")
    unique = ~pairs["parallel"]
    npt.assert_allclose(
        coal_a[unique], closed.point_a[unique], rtol=0, atol=1e-7, err_msg="witness point on A"
    )
    npt.assert_allclose(
        coal_b[unique], closed.point_b[unique], rtol=0, atol=1e-7, err_msg="witness point on B"
    )
    # parallel axes: the witness points are not unique, but must be a valid closest pair
    par = pairs["parallel"]
    npt.assert_allclose(
        coal_a[par] - coal_b[par],
        closed.distance[par, None] * closed.normal[par],
        rtol=0,
        atol=1e-7,
        err_msg="parallel capsules: witness points must be distance * normal apart",
    )
    on_a = closest_points_segments(coal_a[par], coal_a[par], a1[par], a2[par]).distance
    npt.assert_allclose(on_a, pairs["radius_a"][par], atol=1e-7, err_msg="point on A's surface")


def test_capsule_cylinder_side_matches_closed_form() -> None:
    rng = np.random.default_rng(9)
    n = 1300
    radius_b = rng.uniform(0.2, 0.6, n)
    half_b = rng.uniform(0.5, 1.0, n)
    radius_a = rng.uniform(0.03, 0.08, n)
    half_a = rng.uniform(0.05, 0.15, n)
    dir_a = _unit(rng, n)
    # the cylinder stands on the z axis; the capsule's closest axis point sits at a random
    # height well inside the side, at a random gap (negative: penetrating by < r_A)
    height = rng.uniform(-1.0, 1.0, n) * (half_b - 0.3)
    angle = rng.uniform(0.0, 2.0 * np.pi, n)
    radial = np.c_[np.cos(angle), np.sin(angle), np.zeros(n)]
    gap = rng.uniform(-0.9, 1.0, n) * radius_a
    # make the capsule's axis tangent-ish: remove its radial component so the closest point
    # of its axis to the cylinder's axis is its centre
    dir_a -= np.einsum("ij,ij->i", dir_a, radial)[:, None] * radial
    dir_a /= np.linalg.norm(dir_a, axis=1, keepdims=True)
    centre_a = radial * (radius_b + radius_a + gap)[:, None] + np.c_[0 * height, 0 * height, height]
    a1 = centre_a - half_a[:, None] * dir_a
    a2 = centre_a + half_a[:, None] * dir_a
    b1 = np.c_[np.zeros(n), np.zeros(n), -half_b]
    b2 = np.c_[np.zeros(n), np.zeros(n), half_b]
    closed = capsule_cylinder_side_distance(a1, a2, radius_a, b1, b2, radius_b)
    valid = closed.valid
    assert valid.sum() >= 1000, f"only {valid.sum()} lateral contacts in the sample"
    indices = np.flatnonzero(valid)
    coal_distance = np.empty(len(indices))
    coal_a = np.empty((len(indices), 3))
    coal_b = np.empty((len(indices), 3))
    coal_normal = np.empty((len(indices), 3))
    for row, k in enumerate(indices):
        coal_distance[row], coal_a[row], coal_b[row], coal_normal[row] = _coal_distance(
            coal.Capsule(radius_a[k], 2.0 * half_a[k]),
            centre_a[k],
            dir_a[k],
            coal.Cylinder(radius_b[k], 2.0 * half_b[k]),
            np.zeros(3),
            Z,
        )
    distance = closed.distance[indices]
    assert (distance < 0).sum() > 200, "the sample must include penetrations"
    npt.assert_allclose(coal_distance, distance, rtol=0, atol=1e-7, err_msg="capsule-cylinder")
    npt.assert_allclose(-coal_normal, closed.normal[indices], rtol=0, atol=1e-5, err_msg="normal")
    # coal's witness points are a valid closest pair: on the two surfaces, distance * normal
    # apart (to 1e-7 m) ...
    npt.assert_allclose(
        coal_a - coal_b, distance[:, None] * -coal_normal, atol=1e-7, err_msg="witness offset"
    )
    npt.assert_allclose(
        np.hypot(coal_b[:, 0], coal_b[:, 1]), radius_b[indices], atol=1e-7, err_msg="on cylinder"
    )
    on_a = closest_points_segments(coal_a, coal_a, a1[indices], a2[indices]).distance
    npt.assert_allclose(on_a, radius_a[indices], atol=1e-7, err_msg="witness point on capsule")
    # ... and they are the closed form's points, except along the tangent where the distance
    # is quadratic in the offset, so a 1e-9 m distance tolerance leaves sqrt(2 R 1e-9) ~ 3e-5 m
    # of slack; for axes within 18 deg of parallel the closest points are not unique at all.
    well_posed = np.abs(dir_a[indices, 2]) < 0.95
    assert well_posed.sum() > 500
    npt.assert_allclose(
        coal_a[well_posed],
        closed.point_a[indices][well_posed],
        atol=1e-4,
        err_msg="witness point on the capsule",
    )
    npt.assert_allclose(
        coal_b[well_posed],
        closed.point_b[indices][well_posed],
        atol=1e-4,
        err_msg="witness point on the cylinder",
    )


def test_closed_form_special_cases() -> None:
    # crossing perpendicular segments 0.1 apart, closest points at their middles
    closest = closest_points_segments([-1, 0, 0], [1, 0, 0], [0, -1, 0.1], [0, 1, 0.1])
    npt.assert_allclose(closest.distance, [0.1], err_msg="perpendicular crossing")
    npt.assert_allclose(closest.s, [0.5])
    npt.assert_allclose(closest.t, [0.5])
    # collinear, disjoint: clamped to the facing endpoints
    closest = closest_points_segments([0, 0, 0], [1, 0, 0], [3, 0, 0], [2, 0, 0])
    npt.assert_allclose(closest.distance, [1.0], err_msg="collinear disjoint segments")
    npt.assert_allclose(closest.point_a, [[1, 0, 0]])
    npt.assert_allclose(closest.point_b, [[2, 0, 0]])
    # parallel overlapping: any pair at the right distance
    closest = closest_points_segments([0, 0, 0], [1, 0, 0], [0.5, 0.3, 0], [1.5, 0.3, 0])
    npt.assert_allclose(closest.distance, [0.3], err_msg="parallel overlapping segments")
    # a degenerate (point) segment
    closest = closest_points_segments([0, 0, 1], [0, 0, 1], [-1, 0, 0], [1, 0, 0])
    npt.assert_allclose(closest.distance, [1.0], err_msg="point against segment")
    # intersecting axes: the normal is undefined and flagged invalid, never NaN distances
    surface = capsule_capsule_distance([-1, 0, 0], [1, 0, 0], 0.05, [0, -1, 0], [0, 1, 0], 0.05)
    assert not surface.valid[0], "intersecting axes must be flagged"
    npt.assert_allclose(surface.distance, [-0.1])


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"radius_a": 0.0}, "radius_a"),
        ({"radius_b": -0.1}, "radius_b"),
        ({"radius_a": np.nan}, "radius_a"),
    ],
)
def test_closed_form_rejects_bad_radii(kwargs: dict, field: str) -> None:
    args = {"a1": [0, 0, 0], "a2": [1, 0, 0], "radius_a": 0.05}
    args.update({"b1": [0, 1, 0], "b2": [1, 1, 0], "radius_b": 0.05})
    args.update(kwargs)
    with pytest.raises(InvalidParameterError, match=field):
        capsule_capsule_distance(**args)


def test_closed_form_rejects_nan_endpoints() -> None:
    with pytest.raises(GeometryError, match="b2"):
        closest_points_segments([0, 0, 0], [1, 0, 0], [0, 1, 0], [np.nan, 1, 0])
