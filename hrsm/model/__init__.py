"""The arm model: URDF generation, safe loading and validation, the Pinocchio-backed Robot."""

from hrsm.model.geometry import capsule_placement, link_capsule_name, link_capsules_geometry_model
from hrsm.model.loading import (
    BASE_JOINT_NAME,
    build_pinocchio_model,
    read_urdf_text,
    reject_unsafe_xml,
    validate_model,
)
from hrsm.model.robot import Robot, RobotSummary
from hrsm.model.serialize import arm_from_dict, cylinder_from_dict, world_from_run_info
from hrsm.model.urdf import (
    check_paper_urdfs,
    default_urdf_directory,
    generate_urdf,
    paper_urdf_path,
    write_paper_urdfs,
)
from hrsm.model.world import Cylinder, FreeObject, World

__all__ = [
    "BASE_JOINT_NAME",
    "Cylinder",
    "FreeObject",
    "Robot",
    "RobotSummary",
    "World",
    "arm_from_dict",
    "build_pinocchio_model",
    "capsule_placement",
    "check_paper_urdfs",
    "cylinder_from_dict",
    "default_urdf_directory",
    "generate_urdf",
    "link_capsule_name",
    "link_capsules_geometry_model",
    "paper_urdf_path",
    "read_urdf_text",
    "reject_unsafe_xml",
    "validate_model",
    "world_from_run_info",
    "write_paper_urdfs",
]
