"""hrsm: model-based control and simulation of hyper-redundant space manipulators.

Implements Chihi, Ben Hassine, Hu, "Segmented Hybrid Impedance Control for Hyper-Redundant
Space Manipulators", Appl. Sci. 2025, 15(3), 1133, on Pinocchio (dynamics), coal (contact
geometry) and ProxSuite (QPs).
"""

from hrsm.errors import HrsmError, HrsmWarning, InvalidParameterError, InvalidStateError, UrdfError
from hrsm.model import Robot
from hrsm.params import (
    ArmParameters,
    BaseMotion,
    BaseParameters,
    ContactMaterial,
    LinkParameters,
    chain_arm,
    paper_arm,
)

__version__ = "0.1.0"

__all__ = [
    "ArmParameters",
    "BaseMotion",
    "BaseParameters",
    "ContactMaterial",
    "HrsmError",
    "HrsmWarning",
    "InvalidParameterError",
    "InvalidStateError",
    "LinkParameters",
    "Robot",
    "UrdfError",
    "__version__",
    "chain_arm",
    "paper_arm",
]
