"""Controllers: the paper's control laws (§4–5) and simple baselines.

The names here are the user-facing ones: the controllers, their configurations and gains,
the references they track, and :class:`~hrsm.control.state.ControlState` (the per-tick view of
the robot both the paper controller and the QP controller read). The laws live one per
module, each as a frozen ``Params``, a ``Work`` and one compiled step:
:mod:`~hrsm.control.hybrid` (the segments' hybrid law with its impedance, eqs. 22-34),
:mod:`~hrsm.control.projection` (P, J^#, eqs. 22, 37, 52-54),
:mod:`~hrsm.control.object_control` (eqs. 35-55), :mod:`~hrsm.control.avoidance`
(eqs. 56-61), :mod:`~hrsm.control.attitude` (eqs. 62-63); :mod:`~hrsm.control.gains` (§6),
:mod:`~hrsm.control.trajectory` (references, eq. 36), :mod:`~hrsm.control.force_schedule`
(F_d(t)). :mod:`~hrsm.control.paper_controller` (eq. 64) sums the terms of
:mod:`~hrsm.control.terms`, configured by :mod:`~hrsm.control.paper_config`; the task-priority
QP controller is :mod:`hrsm.control.qp`.
"""

from hrsm.control.basic import JointPDController, ZeroTorqueController
from hrsm.control.force_schedule import ForceSchedule
from hrsm.control.gains import (
    AttitudeGains,
    AvoidanceGains,
    ForceGains,
    ImpedanceGains,
    ObjectStabilisationGains,
    PositionGains,
    ScenarioGains,
    SelfCollisionGains,
    scenario2_gains,
)
from hrsm.control.paper_config import (
    AttitudeConfig,
    AvoidanceConfig,
    ForceTaskConfig,
    ObjectTransportConfig,
    PaperControllerConfig,
    SegmentConfig,
    SelfCollisionConfig,
    SkinDampingConfig,
    scenario_segment,
)
from hrsm.control.paper_controller import PaperController
from hrsm.control.state import ControlState
from hrsm.control.trajectory import (
    CartesianLine,
    JointReference,
    JointTrajectory,
    JointVelocityProfile,
    QuinticTimeScaling,
    Reference,
    VelocityBump,
)

__all__ = [
    "AttitudeConfig",
    "AttitudeGains",
    "AvoidanceConfig",
    "AvoidanceGains",
    "CartesianLine",
    "ControlState",
    "ForceGains",
    "ForceSchedule",
    "ForceTaskConfig",
    "ImpedanceGains",
    "JointPDController",
    "JointReference",
    "JointTrajectory",
    "JointVelocityProfile",
    "ObjectStabilisationGains",
    "ObjectTransportConfig",
    "PaperController",
    "PaperControllerConfig",
    "PositionGains",
    "QuinticTimeScaling",
    "Reference",
    "ScenarioGains",
    "SegmentConfig",
    "SelfCollisionConfig",
    "SelfCollisionGains",
    "SkinDampingConfig",
    "VelocityBump",
    "ZeroTorqueController",
    "scenario2_gains",
    "scenario_segment",
]
