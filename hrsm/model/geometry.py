"""Contact geometry of the arm: one coal capsule per link, built in code.

Pinocchio's URDF parser drops ``<capsule>`` collision elements and yourdfpy rejects them, so
the capsules are made here from :class:`hrsm.params.LinkParameters`. Capsule j's axis is the
segment from joint j to joint j+1 (the segment A1A2 of the paper's eq. (8)); its radius is
``link.capsule_radius``.
"""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin

from hrsm.params import ArmParameters

__all__ = ["capsule_placement", "link_capsule_name", "link_capsules_geometry_model"]


def link_capsule_name(link: int) -> str:
    """Geometry-object name of link ``link`` (1-based, the paper's numbering)."""
    return f"link_{link}_capsule"


def capsule_placement(arm: ArmParameters) -> pin.SE3:
    """Placement of a link's capsule in the link frame.

    coal capsules run along their local z axis, centred on the origin; this turns z onto the
    joint-to-joint direction and centres the capsule halfway to the next joint.
    """
    next_joint = np.asarray(arm.link.next_joint_position)
    direction = next_joint / arm.link.length
    rotation = pin.Quaternion.FromTwoVectors(np.array([0.0, 0.0, 1.0]), direction).matrix()
    return pin.SE3(rotation, 0.5 * next_joint)


def link_capsules_geometry_model(
    arm: ArmParameters, model: pin.Model, link_frame_ids: list[int]
) -> pin.GeometryModel:
    """Build the capsules of all links.

    Args:
        arm: Parameters (radius, link length).
        model: The kinematic model the capsules attach to.
        link_frame_ids: Frame id of each link body frame, in link order (length n_links).

    Returns:
        A geometry model whose object j-1 is link j's capsule (no collision pairs yet: the
        contact module decides which pairs to test).
    """
    geometry_model = pin.GeometryModel()
    placement = capsule_placement(arm)
    half_length = 0.5 * arm.link.length
    for index, frame_id in enumerate(link_frame_ids):
        frame = model.frames[frame_id]
        shape = coal.Capsule(arm.link.capsule_radius, 2.0 * half_length)
        geometry = pin.GeometryObject(
            link_capsule_name(index + 1),
            frame.parentJoint,
            frame_id,
            frame.placement * placement,
            shape,
        )
        geometry.meshColor = np.array([0.85, 0.55, 0.1, 1.0])
        geometry_model.addGeometryObject(geometry)
    return geometry_model
