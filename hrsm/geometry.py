"""Geometry below contact and control: segments, capsules, closest points, rotations.

Closest points of two segments A1A2 and B1B2 (paper eq. (8)), by the one compiled
:func:`hrsm.primitives.segment_closest_parameters`:

    P_A = A1 + s (A2 − A1),   P_B = B1 + t (B2 − B1),   s, t ∈ [0, 1]

minimising ‖P_A − P_B‖², in closed form with the parameters clamped to [0, 1] (Ericson,
*Real-Time Collision Detection*, §5.1.9). Parallel segments (sin² of their angle below
:data:`PARALLEL_TOLERANCE`) return one of the minimising pairs. Four forms call it:
:func:`closest_points_segments` (checked input, with s, t and the distance; zero-length
segments are points), :func:`closest_points_of_segment_stack` (many pairs stacked as
[A1, A2, B1, B2], no checks), :func:`closest_points_of_segment_stack_into` (the same stack
into a preallocated output: the controller's per-tick form) and
:func:`closest_points_of_segment_pair` (one pair).

Quaternions are Pinocchio's [x, y, z, w] everywhere in hrsm; R maps the body frame to the world.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from hrsm.errors import GeometryError, InvalidParameterError, InvalidStateError
from hrsm.jit import njit
from hrsm.primitives import (
    PARALLEL_TOLERANCE,
    TINY,
    rotation_of_quaternion,
    segment_closest_parameters,
)

__all__ = [
    "PARALLEL_TOLERANCE",
    "SegmentClosestPoints",
    "SurfaceDistance",
    "axis_segment",
    "capsule_capsule_distance",
    "capsule_cylinder_side_distance",
    "closest_points_of_segment_pair",
    "closest_points_of_segment_stack",
    "closest_points_of_segment_stack_into",
    "closest_points_on_segments",
    "closest_points_segments",
    "cross",
    "cross_rows",
    "pose_axis_segment",
    "quaternion_to_matrix",
    "skew",
    "unit_quaternion",
]

_NEXT = np.array([1, 2, 0])  # the cyclic successors of the axes x, y, z
_AFTER_NEXT = np.array([2, 0, 1])


# --------------------------------------------------------------------------------------------
# vectors and rotations
# --------------------------------------------------------------------------------------------
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A × b of two 3-vectors, shape (3,) (``np.cross`` without its setup cost)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a × b of two (m, 3) arrays (the arithmetic of ``np.cross``, without its setup)."""
    return a[:, _NEXT] * b[:, _AFTER_NEXT] - a[:, _AFTER_NEXT] * b[:, _NEXT]


def skew(vector: npt.ArrayLike) -> np.ndarray:
    """The cross-product matrix [a]×, with [a]× b = a × b, shape (3, 3)."""
    x, y, z = np.asarray(vector, dtype=float).reshape(3)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def unit_quaternion(name: str, value: npt.ArrayLike) -> np.ndarray:
    """``value`` as a unit quaternion [x, y, z, w], shape (4,) (renormalised).

    Raises:
        InvalidStateError: Not four finite numbers, or a norm off 1 by more than 1e-6
            (the message names ``name``).
    """
    quaternion = np.asarray(value, dtype=float)
    values = quaternion.tolist() if quaternion.shape == (4,) else None
    if values is None or not all(map(math.isfinite, values)):
        raise InvalidStateError(name, quaternion.tolist(), "a quaternion [x, y, z, w]")
    x, y, z, w = values
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > 1e-6:
        raise InvalidStateError(name, quaternion.tolist(), f"a unit quaternion (norm {norm})")
    return quaternion / norm


def quaternion_to_matrix(quaternion: npt.ArrayLike) -> np.ndarray:
    """Rotation matrix (3, 3) of a unit quaternion [x, y, z, w]."""
    x, y, z, w = unit_quaternion("quaternion", quaternion)
    return pin.Quaternion(w, x, y, z).matrix()


def axis_segment(
    center: npt.ArrayLike, axis: npt.ArrayLike, length: float
) -> tuple[np.ndarray, np.ndarray]:
    """End points [m] of the segment of ``length`` [m] along unit ``axis`` about ``center``.

    Returns:
        (center − ½ length axis, center + ½ length axis), shape (3,) each.
    """
    half = 0.5 * length * np.asarray(axis, dtype=float)
    middle = np.asarray(center, dtype=float)
    return middle - half, middle + half


def pose_axis_segment(pose: npt.ArrayLike, length: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`axis_segment` of a body's local z axis, pose [x, y, z, qx, qy, qz, qw] [m].

    The quaternion renormalised as :func:`unit_quaternion`, R's z column by
    :func:`hrsm.primitives.rotation_of_quaternion` (compiled, :func:`_pose_axis_kernel`).

    Raises:
        InvalidStateError: The pose is not 7 numbers, or its quaternion is not finite or its
            norm is off 1 by more than 1e-6 (the message names the quaternion).
    """
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (7,):
        raise InvalidStateError("pose", pose.tolist(), "[x, y, z, qx, qy, qz, qw]")
    start, end = np.empty(3), np.empty(3)
    if not _pose_axis_kernel(pose, float(length), start, end):
        unit_quaternion("quaternion", pose[3:7])  # raises, naming what is wrong
    return start, end


@njit(cache=True)
def _pose_axis_kernel(pose: np.ndarray, length: float, start: np.ndarray, end: np.ndarray):
    """The axis end points of :func:`pose_axis_segment` into start, end (3,); False: declined.

    Declined when the quaternion is not finite or its norm is off 1 by more than 1e-6.
    """
    x, y, z, w = pose[3], pose[4], pose[5], pose[6]
    if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(z) and math.isfinite(w)):
        return False
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if abs(norm - 1.0) > 1e-6:
        return False
    rotation = np.empty((3, 3))
    rotation_of_quaternion((x / norm, y / norm, z / norm, w / norm), rotation)
    scale = 0.5 * length
    for a in range(3):
        half = scale * rotation[a, 2]
        start[a] = pose[a] - half
        end[a] = pose[a] + half
    return True


# --------------------------------------------------------------------------------------------
# closest points of segments
# --------------------------------------------------------------------------------------------
class SegmentClosestPoints(NamedTuple):
    """Closest points of pairs of segments (eq. (8)).

    Attributes:
        distance: ‖P_A − P_B‖ [m], shape (n,).
        point_a: P_A [m], shape (n, 3).
        point_b: P_B [m], shape (n, 3).
        s: Parameter of P_A on A1A2, in [0, 1], shape (n,).
        t: Parameter of P_B on B1B2, in [0, 1], shape (n,).
    """

    distance: np.ndarray
    point_a: np.ndarray
    point_b: np.ndarray
    s: np.ndarray
    t: np.ndarray


def _points(name: str, value: npt.ArrayLike) -> np.ndarray:
    array = np.asarray(value, dtype=float)
    if array.ndim == 1:
        array = array[np.newaxis, :]
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidParameterError(name, array.shape, "shape (3,) or (n, 3)")
    if not np.all(np.isfinite(array)):
        raise GeometryError(name, array.tolist(), "finite segment endpoints")
    return array


def closest_points_segments(
    a1: npt.ArrayLike, a2: npt.ArrayLike, b1: npt.ArrayLike, b2: npt.ArrayLike
) -> SegmentClosestPoints:
    """Closest points of segments A1A2 and B1B2, vectorised over pairs. Paper eq. (8).

    Args:
        a1: Start points A1 [m], shape (3,) or (n, 3).
        a2: End points A2 [m], shape (3,) or (n, 3).
        b1: Start points B1 [m], shape (3,) or (n, 3).
        b2: End points B2 [m], shape (3,) or (n, 3).

    Returns:
        The closest points, their distance and parameters (module docstring).

    Raises:
        GeometryError: An endpoint is not finite.
    """
    a1, a2 = _points("a1", a1), _points("a2", a2)
    b1, b2 = _points("b1", b1), _points("b2", b2)
    ends = np.ascontiguousarray(np.stack(np.broadcast_arrays(a1, a2, b1, b2)))
    parameters = np.empty((ends.shape[1], 2))
    _closest_parameters_into(ends, parameters)
    s, t = parameters[:, 0], parameters[:, 1]
    point_a = ends[0] + s[:, np.newaxis] * (ends[1] - ends[0])
    point_b = ends[2] + t[:, np.newaxis] * (ends[3] - ends[2])
    offset = point_a - point_b
    distance = np.sqrt(np.einsum("ij,ij->i", offset, offset))
    return SegmentClosestPoints(distance, point_a, point_b, s, t)


@njit(cache=True)
def _closest_parameters_into(ends: np.ndarray, out: np.ndarray) -> None:
    """(s, t) of every pair of ``ends`` [A1, A2, B1, B2] (4, n, 3) into ``out`` (n, 2).

    :func:`hrsm.primitives.segment_closest_parameters`, with a point B (zero length) taking
    the clamped projection of B on A (the primitive keeps s = 0 there).
    """
    for k in range(ends.shape[1]):
        d1 = (
            ends[1, k, 0] - ends[0, k, 0],
            ends[1, k, 1] - ends[0, k, 1],
            ends[1, k, 2] - ends[0, k, 2],
        )
        d2 = (
            ends[3, k, 0] - ends[2, k, 0],
            ends[3, k, 1] - ends[2, k, 1],
            ends[3, k, 2] - ends[2, k, 2],
        )
        r = (
            ends[0, k, 0] - ends[2, k, 0],
            ends[0, k, 1] - ends[2, k, 1],
            ends[0, k, 2] - ends[2, k, 2],
        )
        s, t = segment_closest_parameters(d1, d2, r)
        a = d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2]
        e = d2[0] * d2[0] + d2[1] * d2[1] + d2[2] * d2[2]
        if e <= TINY < a:  # B is a point: its projection on A
            c = d1[0] * r[0] + d1[1] * r[1] + d1[2] * r[2]
            s, t = min(max(-c / a, 0.0), 1.0), 0.0
        out[k, 0], out[k, 1] = s, t


def closest_points_of_segment_stack(segments: npt.ArrayLike) -> np.ndarray:
    """Closest points of segment pairs stacked as [a0, a1, b0, b1] (shape checked only).

    :func:`closest_points_of_segment_stack_into` into a new array.

    Args:
        segments: [a0, a1, b0, b1], shape (4, m, 3) [m].

    Returns:
        [p_a, p_b], shape (2, m, 3).
    """
    Q = np.ascontiguousarray(segments, dtype=float)
    if Q.ndim != 3 or Q.shape[0] != 4 or Q.shape[2] != 3:
        raise InvalidParameterError("segments", Q.shape, "shape (4, m, 3): a0, a1, b0, b1")
    out = np.empty((2, Q.shape[1], 3))
    closest_points_of_segment_stack_into(Q, out)
    return out


@njit(cache=True)
def closest_points_of_segment_stack_into(segments: np.ndarray, out: np.ndarray) -> None:
    """Closest points of the stacked segment pairs into ``out``: the primitive, pair by pair.

    No checks and no allocation: the caller owns both arrays (shapes fixed at its
    construction).

    Args:
        segments: [a0, a1, b0, b1], shape (4, m, 3) [m], float64.
        out: Output [p_a, p_b], shape (2, m, 3) [m], float64.
    """
    for k in range(segments.shape[1]):
        a0x, a0y, a0z = segments[0, k, 0], segments[0, k, 1], segments[0, k, 2]
        b0x, b0y, b0z = segments[2, k, 0], segments[2, k, 1], segments[2, k, 2]
        d1x = segments[1, k, 0] - a0x
        d1y = segments[1, k, 1] - a0y
        d1z = segments[1, k, 2] - a0z
        d2x = segments[3, k, 0] - b0x
        d2y = segments[3, k, 1] - b0y
        d2z = segments[3, k, 2] - b0z
        s, t = segment_closest_parameters(
            (d1x, d1y, d1z), (d2x, d2y, d2z), (a0x - b0x, a0y - b0y, a0z - b0z)
        )
        out[0, k, 0] = a0x + s * d1x
        out[0, k, 1] = a0y + s * d1y
        out[0, k, 2] = a0z + s * d1z
        out[1, k, 0] = b0x + t * d2x
        out[1, k, 1] = b0y + t * d2y
        out[1, k, 2] = b0z + t * d2z


def closest_points_on_segments(
    a0: npt.ArrayLike, a1: npt.ArrayLike, b0: npt.ArrayLike, b1: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`closest_points_of_segment_stack` of broadcast end points, as (p_a, p_b).

    Args:
        a0: Start points of the first segments [m], shape (m, 3) (broadcastable).
        a1: End points of the first segments [m], shape (m, 3).
        b0: Start points of the second segments [m], shape (m, 3).
        b1: End points of the second segments [m], shape (m, 3).

    Returns:
        (p_a, p_b), each of shape (m, 3).
    """
    ends = [np.atleast_2d(np.asarray(x, dtype=float)) for x in (a0, a1, b0, b1)]
    if len({x.shape for x in ends}) > 1:
        ends = list(np.broadcast_arrays(*ends))
    p_a, p_b = closest_points_of_segment_stack(np.stack(ends))
    return p_a, p_b


def closest_points_of_segment_pair(
    a0: npt.ArrayLike, a1: npt.ArrayLike, b0: npt.ArrayLike, b1: npt.ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """Closest points of one pair of segments (no input checks): the primitive on floats.

    Args:
        a0: Start of the first segment [m], shape (3,).
        a1: End of the first segment [m], shape (3,).
        b0: Start of the second segment [m], shape (3,).
        b1: End of the second segment [m], shape (3,).

    Returns:
        (p_a, p_b), each of shape (3,).
    """
    a0x, a0y, a0z = np.asarray(a0, dtype=float).reshape(3).tolist()
    a1x, a1y, a1z = np.asarray(a1, dtype=float).reshape(3).tolist()
    b0x, b0y, b0z = np.asarray(b0, dtype=float).reshape(3).tolist()
    b1x, b1y, b1z = np.asarray(b1, dtype=float).reshape(3).tolist()
    d1x, d1y, d1z = a1x - a0x, a1y - a0y, a1z - a0z
    d2x, d2y, d2z = b1x - b0x, b1y - b0y, b1z - b0z
    s, t = segment_closest_parameters(
        (d1x, d1y, d1z), (d2x, d2y, d2z), (a0x - b0x, a0y - b0y, a0z - b0z)
    )
    return (
        np.array([a0x + s * d1x, a0y + s * d1y, a0z + s * d1z]),
        np.array([b0x + t * d2x, b0y + t * d2y, b0z + t * d2z]),
    )


# --------------------------------------------------------------------------------------------
# capsules and cylinder sides
# --------------------------------------------------------------------------------------------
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


def _radius(name: str, value: npt.ArrayLike) -> np.ndarray:
    radius = np.asarray(value, dtype=float)
    if not np.all(np.isfinite(radius)) or np.any(radius <= 0.0):
        raise InvalidParameterError(name, radius.tolist(), "finite radii > 0 [m]")
    return radius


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
