"""Geometry of a planar wrap: the joint angles that curl a run of links around a cylinder.

A run of links whose joints all turn about the same axis (scenario 1's joints 6–14, scenario
2's joints 14–24, all about z) bent by the same angle φ at each joint forms a regular polygon
of side L (the link length). Its inradius — the distance from the polygon's centre to each
link's midpoint — is r_in = L / (2 tan(φ/2)). A capsule of radius r wrapped around a cylinder
of radius ρ touches it at every link midpoint when r_in = ρ + r.
"""

from __future__ import annotations

import math

import numpy as np

from hrsm.errors import InvalidParameterError
from hrsm.model.robot import Robot

__all__ = ["wrap_bend_angle", "wrap_center_world", "wrap_inradius"]


def wrap_bend_angle(link_length: float, cylinder_radius: float, capsule_radius: float) -> float:
    """Bend angle φ [rad] per joint that makes the links touch a cylinder of ``cylinder_radius``.

    Args:
        link_length: Joint-to-joint length L [m].
        cylinder_radius: ρ [m].
        capsule_radius: r [m].
    """
    inradius = cylinder_radius + capsule_radius
    if link_length <= 0.0 or inradius <= 0.0:
        raise InvalidParameterError("link_length/cylinder_radius", (link_length, inradius), "> 0")
    return 2.0 * math.atan(link_length / (2.0 * inradius))


def wrap_inradius(link_length: float, bend_angle: float) -> float:
    """Inradius r_in = L / (2 tan(φ/2)) [m] of the polygon bent by φ [rad] per joint."""
    if not 0.0 < bend_angle < math.pi:
        raise InvalidParameterError("bend_angle", bend_angle, "an angle in (0, pi) rad")
    return link_length / (2.0 * math.tan(0.5 * bend_angle))


def wrap_center_world(robot: Robot, q: np.ndarray, link: int, inradius: float) -> np.ndarray:
    """Centre of the wrap polygon [m], world frame, from link ``link``'s midpoint.

    The centre lies ``inradius`` from the link's midpoint, on the side its (positively
    turning) next joint bends towards: along a × d, with a the next joint's axis and d the
    link's direction, both in the world.

    Args:
        robot: The arm.
        q: Its configuration (robot layout).
        link: A link of the wrapping run, not the last one (1-based).
        inradius: r_in [m].
    """
    if not 1 <= link < robot.n_links:
        raise InvalidParameterError("link", link, f"a link in 1..{robot.n_links - 1}")
    transforms = robot.link_transforms_world(q)
    start = transforms[link - 1].translation
    end = transforms[link].translation
    direction = (end - start) / np.linalg.norm(end - start)
    axis = transforms[link].rotation @ robot.arm.axes_array[link]
    inward = np.cross(axis, direction)
    return 0.5 * (start + end) + inradius * inward / np.linalg.norm(inward)
