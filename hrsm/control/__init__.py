"""Controllers: the paper's control laws (§4–5) and simple baselines.

One module per law: :mod:`~hrsm.control.trajectory` (references, eq. 36),
:mod:`~hrsm.control.projection` (P, J^#, eqs. 22, 37, 52-54), :mod:`~hrsm.control.hybrid`
(the segments' hybrid law with its impedance, eqs. 22-34),
:mod:`~hrsm.control.object_control` (eqs. 35-55), :mod:`~hrsm.control.avoidance`
(eqs. 56-61), :mod:`~hrsm.control.attitude` (eqs. 62-63), :mod:`~hrsm.control.gains` (§6),
:mod:`~hrsm.control.force_schedule` (F_d(t)). :mod:`~hrsm.control.paper_controller` (eq. 64)
sums the terms of :mod:`~hrsm.control.terms`, configured by :mod:`~hrsm.control.paper_config`.
Both it and the QP controller (:mod:`~hrsm.control.qp`) read the robot once per tick through
one :class:`~hrsm.control.state.ControlState`.
"""

from hrsm.control.attitude import attitude_error
from hrsm.control.avoidance import LINK_SAMPLE_FRACTIONS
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
    gain_matrix,
    gain_vector,
    index_array,
    scenario2_gains,
)
from hrsm.control.object_control import AXIS_SUBSPACES_PAPER
from hrsm.control.paper_controller import (
    AttitudeConfig,
    AvoidanceConfig,
    ForceTaskConfig,
    ObjectTransportConfig,
    PaperController,
    PaperControllerConfig,
    SegmentConfig,
    SelfCollisionConfig,
    scenario_segment,
)
from hrsm.control.projection import (
    DEFAULT_DAMPING_THRESHOLD,
    damped_spd_inverse,
    dynamically_consistent_pinv,
)
from hrsm.control.state import BASE_TORQUE_UNIT, ControlState
from hrsm.control.trajectory import (
    QUINTIC_PEAK_RATE,
    CartesianLine,
    JointReference,
    JointTrajectory,
    JointVelocityProfile,
    QuinticTimeScaling,
    Reference,
    VelocityBump,
)
from hrsm.geometry import closest_points_on_segments, quaternion_to_matrix

__all__ = [
    "AXIS_SUBSPACES_PAPER",
    "BASE_TORQUE_UNIT",
    "DEFAULT_DAMPING_THRESHOLD",
    "LINK_SAMPLE_FRACTIONS",
    "QUINTIC_PEAK_RATE",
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
    "VelocityBump",
    "ZeroTorqueController",
    "attitude_error",
    "closest_points_on_segments",
    "damped_spd_inverse",
    "dynamically_consistent_pinv",
    "gain_matrix",
    "gain_vector",
    "index_array",
    "quaternion_to_matrix",
    "scenario2_gains",
    "scenario_segment",
]
