"""Closed-form closest points of segments, capsules and cylinder sides (paper eq. (8)).

The slow, obvious reference the coal queries of :mod:`hrsm.contact.geometry` are tested
against. The routines live in :mod:`hrsm.geometry` (one floor below contact and control);
this module names the ones contact uses.
"""

from __future__ import annotations

from hrsm.geometry import (
    PARALLEL_TOLERANCE,
    SegmentClosestPoints,
    SurfaceDistance,
    capsule_capsule_distance,
    capsule_cylinder_side_distance,
    closest_points_segments,
)

__all__ = [
    "PARALLEL_TOLERANCE",
    "SegmentClosestPoints",
    "SurfaceDistance",
    "capsule_capsule_distance",
    "capsule_cylinder_side_distance",
    "closest_points_segments",
]
