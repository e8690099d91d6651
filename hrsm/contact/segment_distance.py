"""Closed-form closest points of segments, capsules and cylinder sides (paper eq. (8)).

This is the slow, obvious reference the coal queries of :mod:`hrsm.contact.geometry` are
tested against, vectorised over pairs with numpy. Each link is a capsule around its axis
segment A1A2; the closest points of two axis segments are

    P_A = P_A1 + v_A0 (P_A2 − P_A1),   P_B = P_B1 + v_B0 (P_B2 − P_B1),   v_A0, v_B0 ∈ [0, 1]

minimising l_AB² = ‖P_A − P_B‖² (eq. (8)). The minimiser is found in closed form with the
parameters clamped to [0, 1] (Ericson, *Real-Time Collision Detection*, §5.1.9), which also
handles parallel segments (where the minimiser is not unique: one valid pair is returned).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from hrsm.errors import GeometryError, InvalidParameterError

__all__ = [
    "PARALLEL_TOLERANCE",
    "SegmentClosestPoints",
    "SurfaceDistance",
    "capsule_capsule_distance",
    "capsule_cylinder_side_distance",
    "closest_points_segments",
]

#: Relative tolerance on sin²(angle) below which two segments are treated as parallel.
PARALLEL_TOLERANCE = 1e-12


class SegmentClosestPoints(NamedTuple):
    """Closest points of pairs of segments (eq. (8)).

    Attributes:
        distance: l_AB in [m], shape (n,).
        point_a: P_A in [m], shape (n, 3).
        point_b: P_B in [m], shape (n, 3).
        s: v_A0, the parameter of P_A on A1A2, in [0, 1], shape (n,).
        t: v_B0, the parameter of P_B on B1B2, in [0, 1], shape (n,).
    """

    distance: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    s: np.ndarray
    t: np.ndarray


class SurfaceDistance(NamedTuple):
    """Signed distance and witness points of two solids.

    Attributes:
        distance: Signed distance in [m] (negative when penetrating), shape (n,).
        point_a: Witness point on the surface of A in [m], shape (n, 3).
        point_b: Witness point on the surface of B in [m], shape (n, 3).
        normal: Unit normal pointing from B into A (the direction B pushes A), shape (n, 3).
            ``point_a − point_b = distance · normal``.
        valid: Where the closed form applies, shape (n,) of bool. Always true for capsules;
            for a cylinder, true where the closest point on its axis is strictly interior, so
            that the contact is on its lateral surface.
    """

    distance: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    normal: np.ndarray
    valid: np.ndarray


def _points(name: str, value: npt.ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 1:
        array = array[np.newaxis, :]
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidParameterError(name, array.shape, "shape (3,) or (n, 3)")
    if not np.all(np.isfinite(array)):
        raise GeometryError(name, array.tolist(), "finite segment endpoints")
    return array


def _radius(name: str, value: npt.ArrayLike) -> np.ndarray:
    radius = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(radius)) or np.any(radius <= 0.0):
        raise InvalidParameterError(name, radius.tolist(), "finite radii > 0 [m]")
    return radius


def closest_points_segments(
    a1: npt.ArrayLike, a2: npt.ArrayLike, b1: npt.ArrayLike, b2: npt.ArrayLike
) -> SegmentClosestPoints:
    """Closest points of segments A1A2 and B1B2, vectorised over pairs. Paper eq. (8).

    Args:
        a1: Start points P_A1 in [m], shape (3,) or (n, 3).
        a2: End points P_A2 in [m], shape (3,) or (n, 3).
        b1: Start points P_B1 in [m], shape (3,) or (n, 3).
        b2: End points P_B2 in [m], shape (3,) or (n, 3).

    Returns:
        The closest points and their parameters, clamped to the segments. Degenerate
        (zero-length) segments are treated as points; parallel segments return one of the
        minimising pairs.

    Raises:
        GeometryError: An endpoint is not finite.
    """
    a1, a2 = _points("a1", a1), _points("a2", a2)
    b1, b2 = _points("b1", b1), _points("b2", b2)
    a1, a2, b1, b2 = np.broadcast_arrays(a1, a2, b1, b2)
    d1 = a2 - a1
    d2 = b2 - b1
    r = a1 - b1
    a = np.einsum("ij,ij->i", d1, d1)
    e = np.einsum("ij,ij->i", d2, d2)
    b = np.einsum("ij,ij->i", d1, d2)
    c = np.einsum("ij,ij->i", d1, r)
    f = np.einsum("ij,ij->i", d2, r)
    tiny = np.finfo(float).tiny
    a_point = a <= tiny
    e_point = e <= tiny
    a_safe = np.where(a_point, 1.0, a)
    e_safe = np.where(e_point, 1.0, e)
    denom = a * e - b * b
    parallel = denom <= PARALLEL_TOLERANCE * a * e
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(parallel, 0.0, np.clip((b * f - c * e) / np.where(parallel, 1.0, denom), 0, 1))
    t = (b * s + f) / e_safe
    # clamp t to [0, 1] and recompute s for the clamped t
    below = t < 0.0
    above = t > 1.0
    s = np.where(below, np.clip(-c / a_safe, 0.0, 1.0), s)
    s = np.where(above, np.clip((b - c) / a_safe, 0.0, 1.0), s)
    t = np.clip(t, 0.0, 1.0)
    # degenerate segments (points)
    both = a_point & e_point
    only_a = a_point & ~e_point
    only_b = e_point & ~a_point
    s = np.where(a_point, 0.0, s)
    t = np.where(both, 0.0, t)
    t = np.where(only_a, np.clip(f / e_safe, 0.0, 1.0), t)
    s = np.where(only_b, np.clip(-c / a_safe, 0.0, 1.0), s)
    t = np.where(only_b, 0.0, t)
    point_a = a1 + s[:, np.newaxis] * d1
    point_b = b1 + t[:, np.newaxis] * d2
    distance = np.linalg.norm(point_a - point_b, axis=1)
    return SegmentClosestPoints(distance, point_a, point_b, s, t)


def _surface(
    closest: SegmentClosestPoints,
    radius_a: np.ndarray,
    radius_b: np.ndarray,
    valid: np.ndarray,
) -> SurfaceDistance:
    offset = closest.point_a - closest.point_b
    length = closest.distance
    with np.errstate(divide="ignore", invalid="ignore"):
        normal = offset / length[:, np.newaxis]
    normal = np.where((length > 0.0)[:, np.newaxis], normal, np.nan)
    radius_a = np.broadcast_to(radius_a, length.shape)
    radius_b = np.broadcast_to(radius_b, length.shape)
    point_a = closest.point_a - radius_a[:, np.newaxis] * normal
    point_b = closest.point_b + radius_b[:, np.newaxis] * normal
    distance = length - radius_a - radius_b
    return SurfaceDistance(distance, point_a, point_b, normal, valid & (length > 0.0))


def capsule_capsule_distance(
    a1: npt.ArrayLike,
    a2: npt.ArrayLike,
    radius_a: npt.ArrayLike,
    b1: npt.ArrayLike,
    b2: npt.ArrayLike,
    radius_b: npt.ArrayLike,
) -> SurfaceDistance:
    """Signed distance of capsules around segments A1A2 and B1B2: l_AB − r_A − r_B. Eq. (8).

    Args:
        a1: Axis start of capsule A in [m], shape (3,) or (n, 3).
        a2: Axis end of capsule A in [m], shape (3,) or (n, 3).
        radius_a: r_A in [m], > 0, scalar or shape (n,).
        b1: Axis start of capsule B in [m], shape (3,) or (n, 3).
        b2: Axis end of capsule B in [m], shape (3,) or (n, 3).
        radius_b: r_B in [m], > 0, scalar or shape (n,).

    Returns:
        Distances, witness points and normals (from B into A). ``valid`` is false only where
        the axes intersect (l_AB = 0), where the normal is undefined (NaN).
    """
    radius_a = _radius("radius_a", radius_a)
    radius_b = _radius("radius_b", radius_b)
    closest = closest_points_segments(a1, a2, b1, b2)
    return _surface(closest, radius_a, radius_b, np.ones(closest.distance.shape, dtype=bool))


def capsule_cylinder_side_distance(
    a1: npt.ArrayLike,
    a2: npt.ArrayLike,
    radius_a: npt.ArrayLike,
    b1: npt.ArrayLike,
    b2: npt.ArrayLike,
    radius_b: npt.ArrayLike,
) -> SurfaceDistance:
    """Signed distance of capsule A to the lateral surface of the cylinder B with axis B1B2.

    Where the closest point of the two axis segments (eq. (8)) is strictly inside the
    cylinder's axis, the closest point of the cylinder is on its lateral surface and the
    distance is l_AB − r_A − r_B exactly (for shallow penetrations, the minimal translation is
    radial). Elsewhere (end faces, rims) ``valid`` is false and the values are meaningless.

    Args:
        a1: Axis start of capsule A in [m], shape (3,) or (n, 3).
        a2: Axis end of capsule A in [m], shape (3,) or (n, 3).
        radius_a: r_A in [m], > 0, scalar or shape (n,).
        b1: Centre of the cylinder's first end face in [m], shape (3,) or (n, 3).
        b2: Centre of the cylinder's second end face in [m], shape (3,) or (n, 3).
        radius_b: Cylinder radius r_B in [m], > 0, scalar or shape (n,).

    Returns:
        Distances, witness points, normals (from B into A) and the ``valid`` mask.
    """
    radius_a = _radius("radius_a", radius_a)
    radius_b = _radius("radius_b", radius_b)
    closest = closest_points_segments(a1, a2, b1, b2)
    interior = (closest.t > 0.0) & (closest.t < 1.0)
    return _surface(closest, radius_a, radius_b, interior)
