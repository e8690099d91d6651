"""The paper's complete controller, eq. (64), as one object configured by data.

    τ_all = U_b + Σ_segments [P (M (q̈_H + K_p1 (q_d − q) + K_d1 (q̇_H − q̇)))
                              + (I − P) (Jᵀ (F_d + K_fp F_e + K_fi ∫F_e − K_damp ν))]
            + τ_Hybrid + τ_avoid + τ_self                                              (64)

:class:`PaperController` implements ``compute(measurement) -> Command`` (and ``signals()``) for
:class:`hrsm.sim.Simulator`. Every term is optional and configured by
:class:`PaperControllerConfig`: the segments (which joints, their PD gains, an optional force
task and impedance), the object transport (eqs. 35-55), obstacle and self-collision avoidance
(eqs. 56-61) and the base attitude PD (eqs. 62-63).

What the controller reads, each control period (it never sees the true contact forces):
    * ``measurement.arm_q``, ``arm_v``: M(q), h(q, q̇) and the Jacobians at the measured state,
      from the Robot's model (an own ``pin.Data``, so the Robot's data is left untouched);
    * ``measurement.joint_angles``, ``joint_rates``: the PD errors;
    * ``measurement.sensor_force(link)``: f_ext of each force task (a normal-force magnitude);
    * ``measurement.object_pose``: the object's axis, when a task follows the object and the
      pose is observed (else the geometry given at construction);
    * ``measurement.base_quaternion``, ``base_rate``: the attitude PD;
    * ``measurement.time``: the references, F_d(t) and the integration step dt (the
      difference of consecutive times; dt = 0 at the first call).

Contact direction. The controller does not know the true contact point. For a force task it
uses the known target geometry: the closest points of the sensor link's axis segment and the
target cylinder's axis segment give the unit push direction n̂ (from the link towards the
target's axis) and the contact point p_c = (link-axis point) + r_link n̂ on the link's surface.
The Pfaffian constraint is A = n̂ᵀ J_lin(p_c), F_d = [f_d n̂; 0], F_ext = [f_ext n̂; 0].

First contact. A segment switches from eq. (33) to eq. (34) (its impedance is activated) the
first time its sensor reads more than ``ForceTaskConfig.contact_threshold``; the switch is
latched. With ``PaperControllerConfig.impedance = False`` the impedance is never built: that
is the paper's comparison case, eq. (33) throughout.

Joint-space model. The laws are written on the arm's joints: M is the joint block M_θθ of
the Robot's mass matrix and Jacobians keep their joint columns. For the attitude-free base,
the base rotation enters only through the measured state (placements, ν) and the base torque
U_b; the arm terms treat the base as held by its attitude controller.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from hrsm.control.attitude import AttitudePD, attitude_error, quaternion_to_matrix
from hrsm.control.avoidance import (
    ObstacleAvoidance,
    SelfCollisionAvoidance,
    closest_points_on_segments,
)
from hrsm.control.gains import (
    AttitudeGains,
    AvoidanceGains,
    ForceGains,
    ForceSchedule,
    ImpedanceGains,
    ObjectStabilisationGains,
    PositionGains,
    ScenarioGains,
    SelfCollisionGains,
)
from hrsm.control.hybrid import ContactTask, SegmentHybridLaw, contact_jacobian_world
from hrsm.control.impedance import SegmentedImpedance
from hrsm.control.object_control import (
    AXIS_SUBSPACES_PAPER,
    ObjectPositionControl,
    estimate_object_position,
)
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.control.trajectory import CartesianLine, JointReference, Reference
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder
from hrsm.params import BaseMotion
from hrsm.sim.interface import Command, Measurement
from hrsm.validation import finite, positive, vector3

__all__ = [
    "AttitudeConfig",
    "AvoidanceConfig",
    "ForceTaskConfig",
    "ObjectTransportConfig",
    "PaperController",
    "PaperControllerConfig",
    "SegmentConfig",
    "SelfCollisionConfig",
    "scenario_segment",
]


def _link_numbers(field_name: str, links: Sequence[int]) -> tuple[int, ...]:
    values = tuple(links)
    allowed = "distinct link/joint numbers >= 1"
    if not values or len(set(values)) != len(values):
        raise InvalidParameterError(field_name, values, allowed)
    for value in values:
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise InvalidParameterError(field_name, values, allowed)
    return tuple(int(v) for v in values)


# --------------------------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ForceTaskConfig:
    """A segment's normal-force task on one link (eqs. 28-30).

    Attributes:
        sensor_link: The link whose normal force is regulated; it must carry a sensor
            (``measurement.sensor_force(sensor_link)``). Scenario 1: 14; scenario 2: 24.
        target: The cylinder pushed on (truss or object), with its pose at construction.
        schedule: F_d(t) [N].
        gains: K_fp, K_fi, K_damp, anti-windup.
        follow_object: Take the target's axis from ``measurement.object_pose`` when it is
            observed (a free object); else the pose in ``target``.
        contact_threshold: Sensor reading [N] above which the segment's first contact is
            declared (eq. 33 → 34). Chosen 1 N by default: 10 % of the paper's F_d, several
            standard deviations of a plausible sensor noise.
    """

    sensor_link: int
    target: Cylinder
    schedule: ForceSchedule
    gains: ForceGains = field(default_factory=ForceGains)
    follow_object: bool = False
    contact_threshold: float = 1.0

    def __post_init__(self) -> None:
        _link_numbers("force.sensor_link", (self.sensor_link,))
        for name, kind in (("target", Cylinder), ("schedule", ForceSchedule)):
            if not isinstance(getattr(self, name), kind):
                raise InvalidParameterError(f"force.{name}", getattr(self, name), kind.__name__)
        if not isinstance(self.gains, ForceGains):
            raise InvalidParameterError("force.gains", self.gains, "a ForceGains")
        object.__setattr__(
            self, "contact_threshold", positive("force.contact_threshold", self.contact_threshold)
        )


@dataclass(frozen=True)
class SegmentConfig:
    """One segment of the arm.

    Attributes:
        joints: The segment's joints (1-based). Segments must partition 1..n_links.
        position: K_p1, K_d1 (one value or one per segment joint). Paper: 10 and 16.
        force: Its force task, or None for pure position control (P = I).
        impedance: Hybrid impedance on a subset of its joints (needs ``force``), or None.
        name: Prefix of its logged signals (default ``seg<k>``).
    """

    joints: tuple[int, ...]
    position: PositionGains = field(default_factory=PositionGains)
    force: ForceTaskConfig | None = None
    impedance: ImpedanceGains | None = None
    name: str = ""

    def __post_init__(self) -> None:
        joints = _link_numbers("segment.joints", self.joints)
        object.__setattr__(self, "joints", joints)
        self.position.vectors(len(joints))
        if self.impedance is not None:
            if self.force is None:
                raise InvalidParameterError(
                    "segment.impedance", self.impedance.joints, "None for a segment with no force"
                )
            outside = sorted(set(self.impedance.joints) - set(joints))
            if outside:
                raise InvalidParameterError(
                    "segment.impedance.joints", outside, f"joints of the segment {joints}"
                )
        if self.force is not None and self.force.sensor_link < min(joints):
            raise InvalidParameterError(
                "segment.force.sensor_link",
                self.force.sensor_link,
                f"a link moved by the segment's joints (>= {min(joints)})",
            )
        if not isinstance(self.name, str):
            raise InvalidParameterError("segment.name", self.name, "a string")


@dataclass(frozen=True)
class ObjectTransportConfig:
    """Carry the object along a straight line through the virtual end-effector (eqs. 35-55).

    At the first control period with t >= t0 the controller latches C_j, the candidate link
    closest to the object among those whose estimated gap is below ``contact_gap`` (the
    closest candidate if none is), the contact point p_offset in C_j's frame and the offset d
    to the object's centre (eq. 35). C_j's contact point then follows
    p_b,d(t) = p_b,i + s(t) (p_b,f − p_b,i) (eq. 36) with p_b,f − p_b,i = goal − p_O(t0).

    Attributes:
        target: The object's cylinder and its pose at construction (used when
            ``measurement.object_pose`` is not observed).
        goal: Desired object centre at t1 in the world [m], shape (3,).
        t0, t1: Transport interval [s].
        candidate_links: Links that may form the virtual end-effector (scenario 2: 15-24).
        contact_gap: Estimated surface gap [m] below which a candidate counts as in contact.
            Chosen 1 cm: a few times the penetration of a 10 N Hertz contact (≈ 1 mm).
        gains: Stabilisation gains.
        mass_weighted: τ_a = M Jᵀ f_a (paper) or Jᵀ f_a.
        axis_subspaces: P_a or I − P_a per axis; default eq. (55) as printed.
    """

    target: Cylinder
    goal: tuple[float, float, float]
    t0: float
    t1: float
    candidate_links: tuple[int, ...]
    contact_gap: float = 0.01
    gains: ObjectStabilisationGains = field(default_factory=ObjectStabilisationGains)
    mass_weighted: bool = True
    axis_subspaces: tuple[str, str, str] = AXIS_SUBSPACES_PAPER

    def __post_init__(self) -> None:
        if not isinstance(self.target, Cylinder):
            raise InvalidParameterError("object.target", self.target, "a Cylinder")
        object.__setattr__(self, "goal", vector3("object.goal", self.goal))
        t0, t1 = finite("object.t0", self.t0), finite("object.t1", self.t1)
        if t1 <= t0:
            raise InvalidParameterError("object.t1", t1, f"a time > t0 = {t0} [s]")
        object.__setattr__(self, "t0", t0)
        object.__setattr__(self, "t1", t1)
        object.__setattr__(
            self, "candidate_links", _link_numbers("object.candidate_links", self.candidate_links)
        )
        object.__setattr__(self, "contact_gap", positive("object.contact_gap", self.contact_gap))
        ObjectPositionControl(self.gains, self.mass_weighted, self.axis_subspaces)


@dataclass(frozen=True)
class AvoidanceConfig:
    """Obstacle avoidance (eqs. 56-58).

    Attributes:
        obstacles: Fixed cylinders to avoid (not the target or the carried object).
        gains: k_p1, k_p2, d_safety, d_0.
        mass_weighted: τ = M Jᵀ f (paper) or Jᵀ f.
    """

    obstacles: tuple[Cylinder, ...]
    gains: AvoidanceGains = field(default_factory=AvoidanceGains)
    mass_weighted: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        ObstacleAvoidance(self.obstacles, self.gains, mass_weighted=self.mass_weighted)


@dataclass(frozen=True)
class SelfCollisionConfig:
    """Self-collision avoidance between two groups of links (eqs. 59-61).

    Attributes:
        group_a: E.g. the virtual end-effector's links (scenario 2: 15-24).
        group_b: E.g. the rest of the arm (1-14). Pairs (i, j) with |i − j| < 2 are skipped.
        gains: k1, k2, d_safety, d_0.
        null_space: ``"dynamic"`` (J_aug M⁻¹ τ_self = 0) or ``"paper"`` (J_aug τ_self = 0).
    """

    group_a: tuple[int, ...]
    group_b: tuple[int, ...]
    gains: SelfCollisionGains = field(default_factory=SelfCollisionGains)
    null_space: str = "dynamic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "group_a", _link_numbers("self.group_a", self.group_a))
        object.__setattr__(self, "group_b", _link_numbers("self.group_b", self.group_b))
        if not self.pairs:
            raise InvalidParameterError(
                "self.group_b", self.group_b, "links non-adjacent to at least one of group_a"
            )
        SelfCollisionAvoidance(self.pairs, self.gains, null_space=self.null_space)

    @property
    def pairs(self) -> tuple[tuple[int, int], ...]:
        """The link pairs (i in group_a, j in group_b, |i − j| >= 2), without duplicates."""
        seen: set[tuple[int, int]] = set()
        pairs = []
        for i in self.group_a:
            for j in self.group_b:
                key = (min(i, j), max(i, j))
                if abs(i - j) >= 2 and key not in seen:
                    seen.add(key)
                    pairs.append((i, j))
        return tuple(pairs)


@dataclass(frozen=True)
class AttitudeConfig:
    """Base attitude PD (eqs. 62-63); ignored for a fixed base.

    Attributes:
        gains: K_p, K_d per base axis.
        target: Desired base attitude [x, y, z, w].
        error: ``"rotation_vector"`` or ``"quaternion"``.
    """

    gains: AttitudeGains = field(default_factory=AttitudeGains)
    target: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    error: str = "rotation_vector"

    def __post_init__(self) -> None:
        pd = AttitudePD(self.gains, self.target, self.error)
        object.__setattr__(self, "target", tuple(float(x) for x in pd.target))


@dataclass(frozen=True)
class PaperControllerConfig:
    """Everything :class:`PaperController` needs, as data.

    Attributes:
        reference: The planned joint motion (q_d, q̇_d, q̈_d) of all n_links joints (e.g. a
            :class:`~hrsm.control.trajectory.JointVelocityProfile`).
        segments: The segments; their joints partition 1..n_links.
        impedance: False: never build the impedance (the paper's comparison case, eq. 33).
        object_transport: Eqs. (35)-(55), or None.
        avoidance: Eqs. (56)-(58), or None.
        self_collision: Eqs. (59)-(61), or None.
        attitude: Eqs. (62)-(63), or None (U_b = 0).
        bias_compensation: Add h(q, q̇) to τ_position (see :mod:`hrsm.control.hybrid`).
        corrected_position: Use q_d + Δq in the stiffness term (eq. 14) instead of q_d (34).
        force_before_contact: Run the force law before the first contact (eq. 33, the
            paper); False holds pure position control until the first contact.
        damping_threshold: Regularisation of every projector.
    """

    reference: JointReference
    segments: tuple[SegmentConfig, ...]
    impedance: bool = True
    object_transport: ObjectTransportConfig | None = None
    avoidance: AvoidanceConfig | None = None
    self_collision: SelfCollisionConfig | None = None
    attitude: AttitudeConfig | None = None
    bias_compensation: bool = True
    corrected_position: bool = False
    force_before_contact: bool = True
    damping_threshold: float = DEFAULT_DAMPING_THRESHOLD

    def __post_init__(self) -> None:
        if not callable(getattr(self.reference, "evaluate", None)):
            raise InvalidParameterError(
                "reference", self.reference, "a JointReference with evaluate(t)"
            )
        segments = tuple(self.segments)
        if not segments:
            raise InvalidParameterError("segments", segments, "at least one SegmentConfig")
        for index, segment in enumerate(segments):
            if not isinstance(segment, SegmentConfig):
                raise InvalidParameterError(f"segments[{index}]", segment, "a SegmentConfig")
        object.__setattr__(self, "segments", segments)
        positive("damping_threshold", self.damping_threshold)


def scenario_segment(
    joints: Sequence[int],
    gains: ScenarioGains,
    target: Cylinder,
    follow_object: bool = False,
    name: str = "",
) -> SegmentConfig:
    """A segment carrying a scenario's force task (on ``gains.force_link``) and impedance."""
    return SegmentConfig(
        joints=tuple(joints),
        position=gains.position,
        force=ForceTaskConfig(
            sensor_link=gains.force_link,
            target=target,
            schedule=gains.force_schedule,
            gains=gains.force,
            follow_object=follow_object,
        ),
        impedance=gains.impedance,
        name=name,
    )


# --------------------------------------------------------------------------------------------
# the controller
# --------------------------------------------------------------------------------------------
@dataclass
class _Segment:
    config: SegmentConfig
    name: str
    local: np.ndarray  # 0-based joint positions in the arm's joint vector
    law: SegmentHybridLaw
    impedance_size: int
    normal: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass
class _Transport:
    closest_link: int
    offset_link: np.ndarray
    offset_world: np.ndarray
    line: CartesianLine


class PaperController:
    """Eq. (64) for :class:`hrsm.sim.Simulator`: ``compute(measurement) -> Command``.

    Args:
        robot: The arm alone (its model gives M, h and the Jacobians; its data is not used).
        config: Segments, tasks and gains (:class:`PaperControllerConfig`).
    """

    def __init__(self, robot: Robot, config: PaperControllerConfig) -> None:
        if not isinstance(robot, Robot):
            raise InvalidParameterError("robot", type(robot).__name__, "an hrsm Robot")
        if not isinstance(config, PaperControllerConfig):
            raise InvalidParameterError("config", type(config).__name__, "PaperControllerConfig")
        self.robot = robot
        self.config = config
        n = robot.n_links
        self.n_links = n
        reference_size = getattr(config.reference, "n_joints", None)
        if reference_size is not None and reference_size != n:
            raise InvalidParameterError(
                "reference.n_joints", reference_size, f"{n} (one per joint of the arm)"
            )
        self._model = robot.model
        self._data = robot.model.createData()
        self._jv = robot.joint_v_indices.copy()
        self._frames = list(robot.link_frame_ids)
        self._next_joint = np.asarray(robot.arm.link.next_joint_position, dtype=float)
        self._radius = float(robot.arm.link.capsule_radius)
        self._attitude_base = robot.base_motion is BaseMotion.ATTITUDE
        self._segments = self._build_segments(config)
        self._others = {
            segment.name: np.setdiff1d(np.arange(n), segment.local) for segment in self._segments
        }
        transport = config.object_transport
        if transport is not None and max(transport.candidate_links) > n:
            raise InvalidParameterError(
                "object.candidate_links", transport.candidate_links, f"links in 1..{n}"
            )
        self._object_control = (
            None
            if transport is None
            else ObjectPositionControl(
                transport.gains,
                transport.mass_weighted,
                transport.axis_subspaces,
                config.damping_threshold,
            )
        )
        self._avoidance = (
            None
            if config.avoidance is None
            else ObstacleAvoidance(
                config.avoidance.obstacles,
                config.avoidance.gains,
                self._radius,
                config.avoidance.mass_weighted,
            )
        )
        self._self_collision = None
        if config.self_collision is not None:
            pairs = config.self_collision.pairs
            if max(max(p) for p in pairs) > n:
                raise InvalidParameterError("self.groups", pairs, f"links in 1..{n}")
            self._self_collision = SelfCollisionAvoidance(
                pairs,
                config.self_collision.gains,
                self._radius,
                config.self_collision.null_space,
                config.damping_threshold,
            )
        self._attitude = (
            None
            if config.attitude is None
            else AttitudePD(config.attitude.gains, config.attitude.target, config.attitude.error)
        )
        self._previous_time: float | None = None
        self._transport: _Transport | None = None
        self._signals: dict[str, Any] = {}
        self._init_signals()

    # ------------------------------------------------------------------ construction helpers
    def _build_segments(self, config: PaperControllerConfig) -> list[_Segment]:
        n = self.n_links
        owner: dict[int, int] = {}
        segments = []
        for index, segment in enumerate(config.segments):
            for joint in segment.joints:
                if joint > n:
                    raise InvalidParameterError(
                        f"segments[{index}].joints", segment.joints, f"joints in 1..{n}"
                    )
                if joint in owner:
                    raise InvalidParameterError(
                        f"segments[{index}].joints",
                        segment.joints,
                        f"joints not already in segments[{owner[joint]}] (joint {joint})",
                    )
                owner[joint] = index
            if segment.force is not None and segment.force.sensor_link > n:
                raise InvalidParameterError(
                    f"segments[{index}].force.sensor_link",
                    segment.force.sensor_link,
                    f"a link in 1..{n}",
                )
            local = np.asarray(segment.joints, dtype=int) - 1
            impedance = None
            size = 0
            if config.impedance and segment.impedance is not None:
                positions = [segment.joints.index(j) for j in segment.impedance.joints]
                size = len(positions)
                impedance = SegmentedImpedance(
                    segment.impedance.inertia, segment.impedance.damping, local.size, positions
                )
            law = SegmentHybridLaw(
                local.size,
                segment.position,
                None if segment.force is None else segment.force.gains,
                impedance,
                corrected_position=config.corrected_position,
                bias_compensation=config.bias_compensation,
                damping_threshold=config.damping_threshold,
            )
            name = segment.name or f"seg{index + 1}"
            segments.append(_Segment(segment, name, local, law, size))
        missing = sorted(set(range(1, n + 1)) - set(owner))
        if missing:
            raise InvalidParameterError(
                "segments",
                [s.joints for s in config.segments],
                f"a partition of 1..{n} (joints {missing} are in no segment)",
            )
        names = [s.name for s in segments]
        if len(set(names)) != len(names):
            raise InvalidParameterError("segments.name", names, "distinct names")
        return segments

    def _init_signals(self) -> None:
        signals: dict[str, Any] = {}
        for segment in self._segments:
            if segment.config.force is not None:
                prefix = segment.name
                signals[f"{prefix}_force_desired"] = 0.0
                signals[f"{prefix}_force_measured"] = 0.0
                signals[f"{prefix}_force_integral"] = 0.0
                signals[f"{prefix}_contact_active"] = False
                signals[f"{prefix}_normal"] = np.zeros(3)
                if segment.impedance_size:
                    signals[f"{prefix}_impedance_dq"] = np.zeros(segment.impedance_size)
                    signals[f"{prefix}_impedance_dq_rate"] = np.zeros(segment.impedance_size)
        if self.config.object_transport is not None:
            signals["object_closest_link"] = 0
            signals["object_reference"] = np.zeros(3)
            signals["object_error"] = np.zeros(3)
            signals["object_estimate"] = np.zeros(3)
            signals["virtual_end_effector"] = np.zeros(self.n_links, dtype=bool)
        if self._avoidance is not None:
            signals["avoidance_min_distance"] = np.inf
        if self._self_collision is not None:
            signals["self_min_distance"] = np.inf
        if self._attitude is not None:
            signals["attitude_error"] = np.zeros(3)
        signals["reference_q"] = np.zeros(self.n_links)
        self._signals = signals

    # ------------------------------------------------------------------ public
    def reset(self) -> None:
        """Back to the initial state: no contact, zero integrals and impedance, no latch."""
        for segment in self._segments:
            segment.law.reset()
            segment.normal = np.zeros(3)
        self._previous_time = None
        self._transport = None
        self._init_signals()

    def signals(self) -> dict[str, Any]:
        """Values of fixed shape to log (copies).

        Per force segment: F_d, F_ext, ∫F_e, the contact flag, n̂ and the impedance state
        (Δq, Δq̇); the object reference, error and estimate; the smallest avoidance
        distances; the attitude error; the joint reference q_d and q̇_d.
        """
        return {
            key: value.copy() if isinstance(value, np.ndarray) else value
            for key, value in self._signals.items()
        }

    def compute(self, measurement: Measurement) -> Command:
        """τ_all of eq. (64) and U_b at the measured state."""
        robot = self.robot
        q = np.asarray(measurement.arm_q, dtype=float)
        v = np.asarray(measurement.arm_v, dtype=float)
        if q.shape != (robot.nq,) or v.shape != (robot.nv,):
            raise InvalidStateError(
                "measurement.arm_q/arm_v", (q.shape, v.shape), f"({robot.nq},), ({robot.nv},)"
            )
        t = float(measurement.time)
        dt = 0.0 if self._previous_time is None else max(t - self._previous_time, 0.0)
        self._previous_time = t
        model, data = self._model, self._data
        jv = self._jv
        M_full = pin.crba(model, data, q)
        M_full = np.triu(M_full) + np.triu(M_full, 1).T
        M = M_full[np.ix_(jv, jv)]
        h = pin.rnea(model, data, q, v, np.zeros(model.nv))[jv]
        pin.forwardKinematics(model, data, q, v)
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        starts, ends = self._link_axes()
        reference = self.config.reference.evaluate(t)
        self._signals["reference_q"] = np.asarray(reference.position, dtype=float)
        self._signals["reference_v"] = np.asarray(reference.rate, dtype=float)
        angles = np.asarray(measurement.joint_angles, dtype=float)
        rates = np.asarray(measurement.joint_rates, dtype=float)

        torque = np.zeros(self.n_links)
        primary_rows: list[np.ndarray] = []
        segment_references = [
            Reference(
                reference.position[s.local],
                reference.rate[s.local],
                reference.acceleration[s.local],
            )
            for s in self._segments
        ]
        # The segments share one computed torque M q̈_cmd: each adds the inertial coupling of
        # the others' commanded accelerations (block-diagonal M alone destabilises the arm).
        command = np.zeros(self.n_links)
        for segment, segment_reference in zip(self._segments, segment_references, strict=True):
            command[segment.local] = segment.law.acceleration_command(
                angles[segment.local], rates[segment.local], segment_reference
            )
        for segment, segment_reference in zip(self._segments, segment_references, strict=True):
            local = segment.local
            others = self._others[segment.name]
            coupling = M[np.ix_(local, others)] @ command[others] if others.size else None
            contact = None
            task = segment.config.force
            if task is not None:
                contact, row = self._contact_task(segment, task, measurement, t, v, starts, ends)
                primary_rows.append(row)
                if not segment.law.contact_active and contact.measured > task.contact_threshold:
                    segment.law.activate()
                if not (self.config.force_before_contact or segment.law.contact_active):
                    contact = None
            output = segment.law.compute(
                M[np.ix_(local, local)],
                angles[local],
                rates[local],
                segment_reference,
                dt,
                h[local],
                contact,
                coupling,
            )
            torque[local] += output.torque
            if task is not None:
                self._record_segment(segment, output.force, task, t, measurement)

        if self._object_control is not None:
            torque += self._object_torque(measurement, t, v, M, starts, ends, primary_rows)
        link_jacobians = None
        if self._avoidance is not None or self._self_collision is not None:
            link_jacobians = np.stack(
                [
                    pin.getFrameJacobian(model, data, frame, pin.LOCAL_WORLD_ALIGNED)[:, jv]
                    for frame in self._frames
                ]
            )
        if self._avoidance is not None:
            avoid = self._avoidance.compute(M, link_jacobians, starts, ends)
            torque += avoid.torque
            self._signals["avoidance_min_distance"] = (
                float(avoid.distances.min()) if avoid.distances.size else np.inf
            )
        if self._self_collision is not None:
            J_aug = np.vstack(primary_rows) if primary_rows else None
            own = self._self_collision.compute(M, link_jacobians, starts, ends, J_aug)
            torque += own.torque
            self._signals["self_min_distance"] = float(own.distances.min())
        base_torque = np.zeros(3)
        if self._attitude is not None and self._attitude_base:
            quaternion = measurement.base_quaternion
            rate = measurement.base_rate
            if quaternion is None or rate is None:
                raise InvalidStateError(
                    "measurement.base_quaternion", None, "a base attitude for the attitude PD"
                )
            base_torque = self._attitude.compute(quaternion, rate)
            self._signals["attitude_error"] = attitude_error(
                quaternion, self._attitude.target, self._attitude.error
            )
        return Command(torque, base_torque)

    # ------------------------------------------------------------------ pieces
    def _link_axes(self) -> tuple[np.ndarray, np.ndarray]:
        """World start (joint) and end (next joint) of every link's axis, (n_links, 3) each."""
        data = self._data
        starts = np.array([data.oMf[f].translation for f in self._frames])
        ends = np.array([data.oMf[f].act(self._next_joint) for f in self._frames])
        return starts, ends

    def _target_axis(
        self, cylinder: Cylinder, follow: bool, measurement: Measurement
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """Axis end points [m] and radius of the target (observed pose when followed)."""
        center = np.asarray(cylinder.center)
        axis = np.asarray(cylinder.axis)
        pose = measurement.object_pose
        if follow and pose is not None:
            center = np.asarray(pose[:3], dtype=float)
            axis = quaternion_to_matrix(pose[3:7])[:, 2]
        half = 0.5 * cylinder.length * axis
        return center - half, center + half, cylinder.radius

    def _closest_on_link(
        self,
        link: int,
        axis_start: np.ndarray,
        axis_end: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
        fallback: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """(unit push direction, link-axis point, axis distance) of link towards the axis."""
        k = link - 1
        p_link, p_axis = closest_points_on_segments(
            starts[k : k + 1], ends[k : k + 1], axis_start[None], axis_end[None]
        )
        offset = p_axis[0] - p_link[0]
        distance = float(np.linalg.norm(offset))
        if distance > 1e-9:
            direction = offset / distance
        elif np.linalg.norm(fallback) > 0.5:
            direction = fallback
        else:  # on the axis, no history: any direction normal to the axis
            axis = axis_end - axis_start
            direction = np.cross(axis, [1.0, 0.0, 0.0])
            if np.linalg.norm(direction) < 1e-9 * np.linalg.norm(axis):
                direction = np.cross(axis, [0.0, 1.0, 0.0])
            direction = direction / np.linalg.norm(direction)
        return direction, p_link[0], distance

    def _contact_task(
        self,
        segment: _Segment,
        task: ForceTaskConfig,
        measurement: Measurement,
        t: float,
        v: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
    ) -> tuple[ContactTask, np.ndarray]:
        axis_start, axis_end, _ = self._target_axis(task.target, task.follow_object, measurement)
        direction, point_on_axis, _ = self._closest_on_link(
            task.sensor_link, axis_start, axis_end, starts, ends, segment.normal
        )
        segment.normal = direction
        point = point_on_axis + self._radius * direction
        frame = self._frames[task.sensor_link - 1]
        J_full = contact_jacobian_world(self._model, self._data, frame, point)
        velocity = J_full @ v
        J_arm = J_full[:, self._jv]
        contact = ContactTask(
            J_arm[:, segment.local],
            direction,
            task.schedule(t),
            measurement.sensor_force(task.sensor_link),
            velocity,
        )
        return contact, direction @ J_arm[:3]

    def _record_segment(
        self,
        segment: _Segment,
        force: Any,
        task: ForceTaskConfig,
        t: float,
        measurement: Measurement,
    ) -> None:
        prefix = segment.name
        signals = self._signals
        signals[f"{prefix}_force_desired"] = task.schedule(t)
        signals[f"{prefix}_force_measured"] = measurement.sensor_force(task.sensor_link)
        signals[f"{prefix}_force_integral"] = 0.0 if force is None else force.integral
        signals[f"{prefix}_contact_active"] = segment.law.contact_active
        signals[f"{prefix}_normal"] = segment.normal.copy()
        impedance = segment.law.impedance
        if impedance is not None:
            dq, dq_rate = impedance.state
            signals[f"{prefix}_impedance_dq"] = dq
            signals[f"{prefix}_impedance_dq_rate"] = dq_rate

    def _object_torque(
        self,
        measurement: Measurement,
        t: float,
        v: np.ndarray,
        M: np.ndarray,
        starts: np.ndarray,
        ends: np.ndarray,
        primary_rows: list[np.ndarray],
    ) -> np.ndarray:
        transport = self.config.object_transport
        control = self._object_control
        if transport is None or control is None:
            return np.zeros(self.n_links)
        axis_start, axis_end, radius = self._target_axis(transport.target, True, measurement)
        candidates = np.asarray(transport.candidate_links, dtype=int) - 1
        p_link, p_axis = closest_points_on_segments(
            starts[candidates],
            ends[candidates],
            np.broadcast_to(axis_start, (candidates.size, 3)),
            np.broadcast_to(axis_end, (candidates.size, 3)),
        )
        gaps = np.linalg.norm(p_axis - p_link, axis=1) - radius - self._radius
        in_contact = gaps < transport.contact_gap
        mask = np.zeros(self.n_links, dtype=bool)
        mask[candidates[in_contact]] = True
        self._signals["virtual_end_effector"] = mask
        if t < transport.t0:
            return np.zeros(self.n_links)
        data = self._data
        if self._transport is None:
            pool = np.flatnonzero(in_contact) if np.any(in_contact) else np.arange(gaps.size)
            best = int(pool[np.argmin(gaps[pool])])
            link = int(candidates[best]) + 1
            offset = p_axis[best] - p_link[best]
            direction = offset / max(float(np.linalg.norm(offset)), 1e-12)
            point = p_link[best] + self._radius * direction
            frame = self._frames[link - 1]
            offset_link = data.oMf[frame].actInv(point)
            center = 0.5 * (axis_start + axis_end)
            offset_world = center - point
            goal_point = point + (np.asarray(transport.goal) - center)
            start_time = max(transport.t0, t)
            end_time = max(transport.t1, start_time + 1e-3)
            self._transport = _Transport(
                link,
                np.asarray(offset_link),
                offset_world,
                CartesianLine(point, goal_point, start_time, end_time),
            )
        latched = self._transport
        frame = self._frames[latched.closest_link - 1]
        point = data.oMf[frame].act(latched.offset_link)
        J_full = contact_jacobian_world(self._model, data, frame, point)
        velocity = J_full[:3] @ v
        J_linear = J_full[:3, self._jv]
        desired = latched.line.evaluate(t)
        output = control.compute(M, J_linear, desired.position - point, desired.rate - velocity)
        primary_rows.append(J_linear)
        self._signals["object_closest_link"] = latched.closest_link
        self._signals["object_reference"] = desired.position + latched.offset_world
        self._signals["object_error"] = desired.position - point
        self._signals["object_estimate"] = estimate_object_position(
            data.oMf[frame], latched.offset_link, latched.offset_world
        )
        return output.torque
