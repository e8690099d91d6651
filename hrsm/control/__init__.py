"""Controllers: the paper's control laws (§4–5) and simple baselines."""

from hrsm.control.basic import JointPDController, ZeroTorqueController

__all__ = ["JointPDController", "ZeroTorqueController"]
