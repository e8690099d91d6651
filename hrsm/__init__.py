"""hrsm: model-based control and simulation of hyper-redundant space manipulators.

Implements Chihi, Ben Hassine, Hu, "Segmented Hybrid Impedance Control for Hyper-Redundant
Space Manipulators", Appl. Sci. 2025, 15(3), 1133, on Pinocchio (dynamics), coal (contact
geometry) and ProxSuite (QPs).
"""

from importlib import metadata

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

try:
    #: The version, in one place: ``[project] version`` in pyproject.toml, read from the
    #: installed metadata (an editable install has it too).
    __version__ = metadata.version("hrsm")
except metadata.PackageNotFoundError:  # imported from a source tree that was never installed
    __version__ = "0+unknown"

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
