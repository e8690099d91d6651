"""Hertz contact stiffness K of the Flores normal force (paper §3.2, Table 3).

For two bodies of elastic moduli E1, E2, Poisson ratios ν1, ν2 and curvature radii R1, R2 at
the contact:

    1/E* = (1 − ν1²)/E1 + (1 − ν2²)/E2,    R* = (1/R1 + 1/R2)⁻¹,    K = (4/3) E* √R*

which is the stiffness of f_n = K δ^n for the Hertz exponent n = 1.5 (eq. (9)).
"""

from __future__ import annotations

import dataclasses
import math

from hrsm.errors import InvalidParameterError
from hrsm.params import ContactMaterial

__all__ = ["effective_radius", "hertz_stiffness", "self_contact_material"]


def _radius(name: str, value: object) -> float:
    try:
        radius = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InvalidParameterError(name, value, "a number > 0 [m] (inf for a flat face)") from None
    if math.isnan(radius) or radius <= 0.0:
        raise InvalidParameterError(name, value, "a number > 0 [m] (inf for a flat face)")
    return radius


def effective_radius(radius_a: float, radius_b: float) -> float:
    """Effective curvature radius R* = (1/R1 + 1/R2)⁻¹ in [m].

    Args:
        radius_a: Curvature radius R1 of the first body at the contact in [m], > 0; ``inf``
            for a flat face.
        radius_b: Curvature radius R2 of the second body in [m], > 0; ``inf`` for a flat face.

    Returns:
        R* in [m], finite unless both radii are infinite (rejected).

    Raises:
        InvalidParameterError: A radius is NaN, zero or negative, or both are infinite.
    """
    r1 = _radius("radius_a", radius_a)
    r2 = _radius("radius_b", radius_b)
    if math.isinf(r1) and math.isinf(r2):
        raise InvalidParameterError(
            "radius_a, radius_b", (r1, r2), "at least one finite radius (two flat faces)"
        )
    return 1.0 / (1.0 / r1 + 1.0 / r2)


def hertz_stiffness(material: ContactMaterial, radius_a: float, radius_b: float) -> float:
    """Hertz stiffness K = (4/3) E* √R* in [N/m^1.5] for the Flores force (eqs. (9)-(10)).

    E* is ``material.effective_modulus`` (robot surface against target surface, Table 3);
    for robot-robot contacts pass :func:`self_contact_material` of it.

    Args:
        material: The contact materials (Table 3).
        radius_a: Curvature radius of the robot body at the contact in [m], > 0 (the capsule
            radius of a link).
        radius_b: Curvature radius of the other body in [m], > 0; ``math.inf`` for a flat face
            (a cylinder's end face).

    Returns:
        K in [N/m^1.5] (the unit of K δ^n with n = 1.5).

    Raises:
        InvalidParameterError: A radius is NaN, zero or negative, or both are infinite; the
            message names ``radius_a`` or ``radius_b``.
    """
    return 4.0 / 3.0 * material.effective_modulus * math.sqrt(effective_radius(radius_a, radius_b))


def self_contact_material(material: ContactMaterial) -> ContactMaterial:
    """The material of a robot-robot (link-link) contact: the robot surface on both sides.

    Table 3 gives the robot surface (hard rubber) and the target (aluminium); two links touch
    rubber on rubber, so the target's E2 and ν2 are replaced with the robot's.
    """
    return dataclasses.replace(
        material,
        target_elastic_modulus=material.robot_elastic_modulus,
        target_poisson_ratio=material.robot_poisson_ratio,
    )
