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

from hrsm.control.attitude import AttitudePD
from hrsm.control.avoidance import ObstacleAvoidance, SelfCollisionAvoidance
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
    index_or_slice,
)
from hrsm.control.hybrid import ContactTask, SegmentHybridLaw
from hrsm.control.impedance import SegmentedImpedance
from hrsm.control.object_control import (
    AXIS_SUBSPACES_PAPER,
    ObjectPositionControl,
    estimate_object_position,
)
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD, MassSolver
from hrsm.control.state import ControlState
from hrsm.control.trajectory import CartesianLine, JointReference, Reference
from hrsm.errors import InvalidParameterError, InvalidStateError
from hrsm.geometry import (
    closest_points_of_segment_pair,
    closest_points_of_segment_stack,
)
from hrsm.interface import Command, Measurement
from hrsm.model.robot import Robot
from hrsm.model.world import Cylinder
from hrsm.params import BaseMotion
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
    # indexing, precomputed (slices where the joints are consecutive: views, no copies)
    at: np.ndarray | slice = field(default_factory=lambda: slice(0, 0))
    others: np.ndarray | slice = field(default_factory=lambda: slice(0, 0))
    has_others: bool = False
    block: tuple[Any, ...] = ()  # M[block] = M_ss
    coupling: tuple[Any, ...] = ()  # M[coupling] = M_so
    whole_arm: bool = False  # the segment is the whole arm: M_ss = M


@dataclass
class _Transport:
    closest_link: int
    offset_link: np.ndarray
    offset_world: np.ndarray
    line: CartesianLine


_ONES3 = np.ones(3)


def _sensor_reading(measurement: Measurement, link: int) -> float:
    """``measurement.sensor_force(link)`` (the first sensor on the link), looked up in a list."""
    links = measurement.sensor_links.tolist()
    if link in links:
        return float(measurement.sensor_forces[links.index(link)])
    return measurement.sensor_force(link)  # raises, naming the link


def _block(rows: np.ndarray | slice, columns: np.ndarray | slice) -> tuple[Any, ...]:
    """The index of M[rows × columns] (basic slicing when both are slices)."""
    if isinstance(rows, slice) and isinstance(columns, slice):
        return (rows, columns)
    n_rows = np.arange(rows.start, rows.stop) if isinstance(rows, slice) else rows
    n_columns = np.arange(columns.start, columns.stop) if isinstance(columns, slice) else columns
    return np.ix_(n_rows, n_columns)


class PaperController:
    """Eq. (64) for :class:`hrsm.sim.Simulator`: ``compute(measurement) -> Command``.

    Args:
        robot: The arm alone (its model gives M, h and the Jacobians; its data is not used).
        config: Segments, tasks and gains (:class:`PaperControllerConfig`).

    Cost: Pinocchio runs once per call (:class:`~hrsm.control.state.ControlState`), M is
    factorised once per distinct block (the whole-arm factorisation is shared by a whole-arm
    segment, the object control and the self-collision null space), the link axes are taken
    only when a term needs them and the forces of the avoidance terms are mapped to torques
    through the joints' world Jacobians, not one frame Jacobian per link.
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
        self._state = ControlState(robot)
        self._jv = robot.joint_v_indices.copy()
        self._jv_at = index_or_slice(self._jv)
        self._frames = list(robot.link_frame_ids)
        self._radius = float(robot.arm.link.capsule_radius)
        self._attitude_base = robot.base_motion is BaseMotion.ATTITUDE
        self._segments = self._build_segments(config)
        self._others = {
            segment.name: np.setdiff1d(np.arange(n), segment.local) for segment in self._segments
        }
        for segment in self._segments:
            others = self._others[segment.name]
            segment.at = index_or_slice(segment.local)
            segment.others = index_or_slice(others)
            segment.has_others = bool(others.size)
            segment.block = _block(segment.at, segment.at)
            segment.coupling = _block(segment.at, segment.others)
            segment.whole_arm = isinstance(segment.at, slice) and segment.at == slice(0, n)
        transport = config.object_transport
        if transport is not None and max(transport.candidate_links) > n:
            raise InvalidParameterError(
                "object.candidate_links", transport.candidate_links, f"links in 1..{n}"
            )
        self._candidates = (
            None if transport is None else np.asarray(transport.candidate_links, dtype=int) - 1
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
        # the terms that read every link's axis (the force tasks read only their link's)
        self._all_link_axes = (
            transport is not None or self._avoidance is not None or self._self_collision is not None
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
        signals["reference_v"] = np.zeros(self.n_links)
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
        kinematics = self._state
        kinematics.update(measurement)
        v = kinematics.v
        t = kinematics.time
        dt = 0.0 if self._previous_time is None else max(t - self._previous_time, 0.0)
        self._previous_time = t
        if self._all_link_axes:  # every term then reads the same (batched) link axes
            kinematics.link_axes()
        M, h = kinematics.M_joints, kinematics.h_joints
        reference = self.config.reference.evaluate(t)
        self._signals["reference_q"] = np.asarray(reference.position, dtype=float)
        self._signals["reference_v"] = np.asarray(reference.rate, dtype=float)
        angles = np.asarray(measurement.joint_angles, dtype=float)
        rates = np.asarray(measurement.joint_rates, dtype=float)

        torque = np.zeros(self.n_links)
        primary_rows: list[np.ndarray] = []
        segment_references = [
            Reference(
                reference.position[s.at],
                reference.rate[s.at],
                reference.acceleration[s.at],
            )
            for s in self._segments
        ]
        # The segments share one computed torque M q̈_cmd: each adds the inertial coupling of
        # the others' commanded accelerations (block-diagonal M alone destabilises the arm).
        command = np.zeros(self.n_links)
        for segment, segment_reference in zip(self._segments, segment_references, strict=True):
            command[segment.at] = segment.law.acceleration_command(
                angles[segment.at], rates[segment.at], segment_reference
            )
        for segment, segment_reference in zip(self._segments, segment_references, strict=True):
            at = segment.at
            coupling = M[segment.coupling] @ command[segment.others] if segment.has_others else None
            contact = None
            task = segment.config.force
            desired = measured = 0.0
            if task is not None:
                desired = task.schedule(t)
                measured = _sensor_reading(measurement, task.sensor_link)
                contact, row = self._contact_task(segment, task, measurement, desired, measured, v)
                primary_rows.append(row)
                if not segment.law.contact_active and measured > task.contact_threshold:
                    segment.law.activate()
                if not (self.config.force_before_contact or segment.law.contact_active):
                    contact = None
            if segment.whole_arm:
                mass: np.ndarray | MassSolver = kinematics.mass
            elif contact is None:  # no projector: the block alone
                mass = M[segment.block]
            else:
                mass = MassSolver(np.ascontiguousarray(M[segment.block]))
            output = segment.law.compute(
                mass, angles[at], rates[at], segment_reference, dt, h[at], contact, coupling
            )
            torque[at] += output.torque
            if task is not None:
                self._record_segment(segment, output.force, desired, measured)

        closest = self._closest_points(measurement)
        if self._object_control is not None:
            torque += self._object_torque(measurement, t, v, primary_rows, closest["object"])
        if self._avoidance is not None:
            starts, ends = kinematics.link_axes()
            avoid = self._avoidance.compute_with(
                kinematics.mass,
                kinematics.point_forces_torque,
                starts,
                ends,
                closest["avoidance"],
            )
            torque += avoid.torque
            self._signals["avoidance_min_distance"] = (
                float(avoid.distances.min()) if avoid.distances.size else np.inf
            )
        if self._self_collision is not None:
            starts, ends = kinematics.link_axes()
            J_aug = np.vstack(primary_rows) if primary_rows else None
            own = self._self_collision.compute_with(
                kinematics.mass,
                kinematics.point_forces_torque,
                starts,
                ends,
                J_aug,
                closest["self"],
            )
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
            base_torque, error = self._attitude.torque_and_error(quaternion, rate)
            self._signals["attitude_error"] = error
        return Command(torque, base_torque)

    # ------------------------------------------------------------------ pieces
    def _closest_points(self, measurement: Measurement) -> dict[str, np.ndarray]:
        """Closest points [p_a, p_b], (2, m, 3), of the object, avoidance and self queries.

        All in one vectorised :func:`closest_points_of_segment_stack` call (its cost is per call,
        not per pair): the candidate links against the object's axis (``"object"``), the link
        samples against the obstacles (``"avoidance"``), the self-collision pairs (``"self"``).
        """
        if not self._all_link_axes:
            return {}
        queries: dict[str, np.ndarray] = {}
        starts, ends = self._state.link_axes()
        candidates = self._candidates
        if self.config.object_transport is not None and candidates is not None:
            target = self.config.object_transport.target
            axis_start, axis_end = self._state.target_axis(target, True)
            query = np.empty((4, candidates.size, 3))
            query[0], query[1] = starts[candidates], ends[candidates]
            query[2], query[3] = axis_start, axis_end
            queries["object"] = query
        if self._avoidance is not None:
            queries["avoidance"] = self._avoidance.segment_queries(starts, ends)
        if self._self_collision is not None:
            queries["self"] = self._self_collision.segment_queries(starts, ends)
        points = closest_points_of_segment_stack(np.concatenate(list(queries.values()), axis=1))
        closest = {}
        begin = 0
        for name, query in queries.items():
            end = begin + query.shape[1]
            closest[name] = points[:, begin:end]
            begin = end
        return closest

    def _closest_on_link(
        self,
        link_start: np.ndarray,
        link_end: np.ndarray,
        axis_start: np.ndarray,
        axis_end: np.ndarray,
        fallback: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, float]:
        """(unit push direction, link-axis point, axis distance) of a link towards the axis."""
        p_link, p_axis = closest_points_of_segment_pair(link_start, link_end, axis_start, axis_end)
        offset = p_axis - p_link
        distance = float(np.sqrt(offset @ offset))
        if distance > 1e-9:
            direction = offset / distance
        elif np.sqrt(fallback @ fallback) > 0.5:
            direction = fallback
        else:  # on the axis, no history: any direction normal to the axis
            axis = axis_end - axis_start
            direction = np.cross(axis, [1.0, 0.0, 0.0])
            if np.linalg.norm(direction) < 1e-9 * np.linalg.norm(axis):
                direction = np.cross(axis, [0.0, 1.0, 0.0])
            direction = direction / np.linalg.norm(direction)
        return direction, p_link, distance

    def _contact_task(
        self,
        segment: _Segment,
        task: ForceTaskConfig,
        measurement: Measurement,
        desired: float,
        measured: float,
        v: np.ndarray,
    ) -> tuple[ContactTask, np.ndarray]:
        axis_start, axis_end = self._state.target_axis(task.target, task.follow_object)
        link_start, link_end = self._state.link_axis(task.sensor_link)
        direction, point_on_axis, _ = self._closest_on_link(
            link_start, link_end, axis_start, axis_end, segment.normal
        )
        segment.normal = direction
        point = point_on_axis + self._radius * direction
        frame = self._frames[task.sensor_link - 1]
        J_full = self._state.frame_point_jacobian(frame, point)
        velocity = J_full @ v
        J_arm = J_full[:, self._jv_at]
        contact = ContactTask(J_arm[:, segment.at], direction, desired, measured, velocity)
        return contact, direction @ J_arm[:3]

    def _record_segment(
        self, segment: _Segment, force: Any, desired: float, measured: float
    ) -> None:
        prefix = segment.name
        signals = self._signals
        signals[f"{prefix}_force_desired"] = desired
        signals[f"{prefix}_force_measured"] = measured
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
        primary_rows: list[np.ndarray],
        closest: np.ndarray,
    ) -> np.ndarray:
        """τ_Hybrid (eqs. 35-55); ``closest``: the candidate links' closest points to the axis."""
        transport = self.config.object_transport
        control = self._object_control
        candidates = self._candidates
        if transport is None or control is None or candidates is None:
            return np.zeros(self.n_links)
        kinematics = self._state
        axis_start, axis_end = kinematics.target_axis(transport.target, True)
        radius = transport.target.radius
        p_link, p_axis = closest
        separation = p_axis - p_link
        gaps = np.sqrt((separation * separation) @ _ONES3) - radius - self._radius
        in_contact = gaps < transport.contact_gap
        mask = np.zeros(self.n_links, dtype=bool)
        mask[candidates[in_contact]] = True
        self._signals["virtual_end_effector"] = mask
        if t < transport.t0:
            return np.zeros(self.n_links)
        data = kinematics.data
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
        placement = data.oMf[frame]
        point = placement.act(latched.offset_link)
        J_full = kinematics.frame_point_jacobian(frame, point)
        velocity = J_full[:3] @ v
        J_linear = J_full[:3, self._jv_at]
        desired = latched.line.evaluate(t)
        output = control.compute(
            kinematics.mass, J_linear, desired.position - point, desired.rate - velocity
        )
        primary_rows.append(J_linear)
        self._signals["object_closest_link"] = latched.closest_link
        self._signals["object_reference"] = desired.position + latched.offset_world
        self._signals["object_error"] = desired.position - point
        self._signals["object_estimate"] = estimate_object_position(
            placement, latched.offset_link, latched.offset_world
        )
        return output.torque
