"""The frozen configuration of the paper's controller, eq. (64): segments, tasks and gains.

Every term of :class:`~hrsm.control.paper_controller.PaperController` is configured by one
dataclass here, validated at construction (an :class:`~hrsm.errors.InvalidParameterError`
names the field); :class:`PaperControllerConfig` bundles them.

Each dataclass is also its scenario-file table (``[[controller.segments]]`` and its
``force`` and ``impedance``, ``[controller.transport]``, ``[controller.avoidance]``,
``[controller.self_collision]``, ``[controller.attitude]``): the field annotations carry the
file's constraints and :func:`~hrsm.tables.toml_table` how the table maps onto the
fields (the gains written flat in the table, ``link`` for ``sensor_link``). A target is
named in the file and resolved by the names the validation context carries
(:data:`Target`): the scenario file's obstacles and object. See :mod:`hrsm.tables`.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

from pydantic import Field, PlainValidator, Strict, ValidationInfo
from pydantic_core import PydanticCustomError

from hrsm.control.attitude import attitude_params
from hrsm.control.avoidance import obstacle_params, self_collision_params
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
    link_numbers,
)
from hrsm.control.object_control import AXIS_SUBSPACES_PAPER, object_params
from hrsm.control.projection import DEFAULT_DAMPING_THRESHOLD
from hrsm.control.trajectory import JointReference
from hrsm.errors import InvalidParameterError
from hrsm.model.world import Cylinder
from hrsm.tables import Flag, Joints, NonNegative, Positive, Real, Triple, named, toml_table
from hrsm.validation import finite, positive, vector3

__all__ = [
    "FORCE_LAWS",
    "IMPEDANCE_SENSING",
    "PROJECTOR_MASS",
    "SKIN_SENSING",
    "AttitudeConfig",
    "AvoidanceConfig",
    "ForceTaskConfig",
    "ObjectTransportConfig",
    "PaperControllerConfig",
    "SegmentConfig",
    "SelfCollisionConfig",
    "SkinDampingConfig",
    "Target",
    "scenario_segment",
]


#: The readings of τ_ext in eq. (23) (:attr:`SegmentConfig.impedance_sensing`).
IMPEDANCE_SENSING = ("force_link", "segment")

#: The force laws of a segment (:attr:`ForceTaskConfig.law`).
FORCE_LAWS = ("pi", "target_impedance")

#: What a skin damper senses, and the gap g_a [m] within which it acts
#: (:attr:`SkinDampingConfig.sensing`).
SKIN_SENSING = {"contact": 1e-3, "proximity": 1e-2}

#: Where the segments' projectors take their mass matrix
#: (:attr:`PaperControllerConfig.projector_mass`).
PROJECTOR_MASS = ("segment", "full")

#: Where an axis of the object transport acts: P_a or I − P_a (eq. 55).
Subspace = Literal["motion", "constraint"]


def _names(info: ValidationInfo) -> Mapping[str, Any]:
    context = info.context
    return context if isinstance(context, Mapping) else {}


#: A cylinder, named in a scenario file (an obstacle's or the object's ``name``): the
#: validation context's ``"cylinders"`` map names to cylinders.
Target = Annotated[Cylinder, PlainValidator(named("cylinders", "obstacle or object"))]


def _follow_object(table: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
    """A force task follows the object's observed pose when its target is the object."""
    table.setdefault("follow_object", table.get("target") == _names(info).get("object"))
    return table


def _impedance_sensing(table: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
    """``impedance.sensing`` of the file is :attr:`SegmentConfig.impedance_sensing`."""
    impedance = table.get("impedance")
    if isinstance(impedance, dict) and "sensing" in impedance:
        impedance = dict(impedance)
        table["impedance_sensing"] = impedance.pop("sensing")
        table["impedance"] = impedance
    return table


def _carried_object(table: dict[str, Any], info: ValidationInfo) -> dict[str, Any]:
    """The transport carries the file's object (it names no target)."""
    name = _names(info).get("object")
    if name is None:
        raise PydanticCustomError("no_object", "needs an [object] to carry")
    table["target"] = _names(info)["cylinders"][name]
    return table


# --------------------------------------------------------------------------------------------
# configuration
# --------------------------------------------------------------------------------------------
@toml_table(
    groups={"gains": ForceGains},
    required=("link", "target", "schedule", "kp", "ki", "damping"),
    reshape=_follow_object,
)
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
        approach_speed: v_a [m/s], or None (default: no bounded approach). Eq. (33) drives
            the force link towards the target before contact with the PI law's output
            F_d + K_fp F_e + K_fi ∫F_e, which with no contact (F_e = F_d) is 16 F_d; against
            K_damp its terminal speed is 16 F_d / K_damp (16 m/s for the paper's gains).
            With ``approach_speed`` the pre-contact drive runs (whatever
            ``PaperControllerConfig.force_before_contact`` says) with that output bounded
            by f_d − (f_d / v_a − k_n) v_n (k_n = n̂ᵀ K_damp,lin n̂, v_n = n̂ · ν the link's
            speed towards the target; the integral is held while bounded), so the normal
            wrench is f_d − (f_d / v_a) v_n: the link arrives along n̂ at v_a and, stopped
            on the surface, pushes with f_d, so its sensor crosses ``contact_threshold``.
            (A bound of k_n v_a alone, the terminal-speed reading, would push with only
            k_n v_a = 0.2 N at 2 cm/s on contact, below the threshold: the first contact is
            never declared.) This project's reading of eq. (33), for a target that is not
            where the plan put it: the plan can stop short of the target or run into it.
        approach_start: Time [s] from which the bounded approach drives the link (before
            it, and without ``approach_speed``, pure position control until the first
            contact). Default 0: eq. (33) from the start.
        law: ``"pi"`` (default): eq. (30), F_d + K_fp F_e + K_fi ∫F_e − K_damp ν.
            ``"target_impedance"``: not the paper's; a target impedance M_d ν̇_n + B_d ν_n =
            f_d − f_ext on the link's actual normal rate ν_n = n̂ · ν, realised through I − P
            as Aᵀ φ with φ = f_ext + (Λ / M_d)(f_d − f_ext − B_d ν_n) + K_fi ∫F_e, Λ =
            (A M̂⁻¹ Aᵀ)⁻¹ recomputed every tick from the projector's own quantities (the
            damped inverse). It replaces the PI law's proportional term (K_fp and K_damp
            are not used; K_fi and the integral bound are). Why: eq. (34)'s impedance
            cannot reach the force link's normal (docs/gentle-contact.md), and after a
            separation the PI law throws Λ back at the target with 16 F_d.
        target_inertia: M_d [kg], or None (default): M_d = Λ, so f_ext does not feed
            through and the sensor noise is not amplified.
        target_damping: B_d [N s/m], or None: B_d = ``target_damping_rate`` Λ.
        target_damping_rate: ζ = B_d / Λ [1/s] when ``target_damping`` is None. Default 20:
            the paper's B_H,d / M_H,d ratio; it caps the free approach at f_d / B_d.
    """

    sensor_link: Annotated[int, Strict(), Field(ge=1, validation_alias="link")]
    target: Target
    schedule: ForceSchedule
    gains: ForceGains = field(default_factory=ForceGains)
    follow_object: Flag = False
    contact_threshold: Positive = 1.0
    approach_speed: Positive | None = None
    approach_start: NonNegative = 0.0
    law: Literal["pi", "target_impedance"] = "pi"
    target_inertia: Positive | None = None
    target_damping: Positive | None = None
    target_damping_rate: Positive = 20.0

    def __post_init__(self) -> None:
        link_numbers("force.sensor_link", (self.sensor_link,), "link")
        if self.law not in FORCE_LAWS:
            raise InvalidParameterError("force.law", self.law, " or ".join(FORCE_LAWS))
        for name in ("target_inertia", "target_damping"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, positive(f"force.{name}", getattr(self, name)))
        object.__setattr__(
            self,
            "target_damping_rate",
            positive("force.target_damping_rate", self.target_damping_rate),
        )
        for name, kind in (("target", Cylinder), ("schedule", ForceSchedule)):
            if not isinstance(getattr(self, name), kind):
                raise InvalidParameterError(f"force.{name}", getattr(self, name), kind.__name__)
        if not isinstance(self.gains, ForceGains):
            raise InvalidParameterError("force.gains", self.gains, "a ForceGains")
        object.__setattr__(
            self, "contact_threshold", positive("force.contact_threshold", self.contact_threshold)
        )
        if self.approach_speed is not None:
            object.__setattr__(
                self, "approach_speed", positive("force.approach_speed", self.approach_speed)
            )
        start = finite("force.approach_start", self.approach_start)
        if start < 0.0:
            raise InvalidParameterError("force.approach_start", start, "a time >= 0 [s]")
        object.__setattr__(self, "approach_start", start)


@toml_table(required=("links", "damping"))
@dataclass(frozen=True)
class SkinDampingConfig:
    """Damping of the normal motion of a segment's links near the target (not the paper's).

        τ_skin = − Σ_k σ(g_k) B_k A_kᵀ (n̂_k · (v_k − v_target)),   σ(g) = clip(1 − g / g_a, 0, 1)

    g_k is link k's gap to the force task's target (axis distance minus both radii), n̂_k
    and A_k = n̂_kᵀ J_lin,k(p_c,k) its push direction and normal row on the segment's joints,
    v_k the velocity of its contact point and v_target that of the target's surface (the
    observed object's twist, zero for an obstacle). No stiffness and no force target, so
    the static grip is left alone; added to the segment's torque outside P. Why: the links
    other than the force link are damped by the joint PD only (≈ half their impact energy
    kept), and B_k ≫ m_k / T makes their impacts nearly plastic (docs/gentle-contact.md).

    Attributes:
        links: The damped links (1-based), each moved by the segment's joints.
        damping: B_k [N s/m], one value for every link.
        sensing: ``"contact"`` (default): on within g_a = 1 mm of touch, what a tactile
            skin or the contact sensors give. ``"proximity"``: within 1 cm, which assumes a
            proximity sensor on every damped link (it brakes the approach).
        window: g_a [m], or None: the sensing mode's (1 mm, 1 cm); at most that range.
    """

    links: Joints
    damping: Positive
    sensing: Literal["contact", "proximity"] = "contact"
    window: Positive | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "links", link_numbers("skin.links", self.links, "link"))
        object.__setattr__(self, "damping", positive("skin.damping", self.damping))
        if self.sensing not in SKIN_SENSING:
            raise InvalidParameterError("skin.sensing", self.sensing, " or ".join(SKIN_SENSING))
        reach = SKIN_SENSING[self.sensing]
        window = reach if self.window is None else positive("skin.window", self.window)
        if window > reach:
            raise InvalidParameterError(
                "skin.window", window, f"a gap <= {reach} m, what {self.sensing!r} sensing sees"
            )
        object.__setattr__(self, "window", float(window))


@toml_table(
    groups={"position": PositionGains},
    required=("name", "joints", "kp", "kd"),
    reshape=_impedance_sensing,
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
        impedance_sensing: What enters τ_ext of eq. (23). ``"force_link"`` (default): the
            force link's sensor alone, τ_ext = f_ext Aᵀ. ``"segment"``: every contact on the
            links of the impedance joints, as a tactile skin would measure it: each such
            link's sensor reading f_k (the scenario gives them all the force link's noise
            model) along its own estimated push direction n̂_k (link axis → target axis,
            as for the force link), τ_ext = Σ_k f_k n̂_kᵀ J_lin,k(p_c,k). Which one the
            paper means is open. For "segment": §4.5 defines F_ext over the whole segment
            ("Representing the contact force between the manipulator's first segment and
            the target by F_ext"), §4.1 puts the impedance "into the joints that come into
            contact with external objects", and Fig. 5 turns "the concentrated contact
            force in the workspace" into the joint-space active force. For "force_link":
            §6 has a single sensor ("We introduce noise to the link 14 normal force
            sensor") and eq. (23)'s (I − P) F_d − F_ext compares F_ext with the force
            link's F_d, which vanishes only if both are on the same link. The text
            supports "segment" for F_ext's definition and "force_link" for what the
            simulations could measure; the default keeps the project's earlier reading.
        skin: Skin damping of the segment's links near the force task's target (needs
            ``force``), or None (default).
    """

    joints: Joints
    position: PositionGains = field(default_factory=PositionGains)
    force: ForceTaskConfig | None = None
    impedance: ImpedanceGains | None = None
    name: Annotated[str, Strict(), Field(min_length=1)] = ""
    impedance_sensing: Literal["force_link", "segment"] = "force_link"
    skin: SkinDampingConfig | None = None

    def __post_init__(self) -> None:
        joints = link_numbers("segment.joints", self.joints)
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
        if self.skin is not None:
            if self.force is None:
                raise InvalidParameterError(
                    "segment.skin", self.skin.links, "None for a segment with no force task"
                )
            unmoved = [link for link in self.skin.links if link < min(joints)]
            if unmoved:
                raise InvalidParameterError(
                    "segment.skin.links", unmoved, f"links moved by the joints {joints}"
                )
        if not isinstance(self.name, str):
            raise InvalidParameterError("segment.name", self.name, "a string")
        if self.impedance_sensing not in IMPEDANCE_SENSING:
            raise InvalidParameterError(
                "segment.impedance.sensing", self.impedance_sensing, " or ".join(IMPEDANCE_SENSING)
            )


@toml_table(
    groups={"gains": ObjectStabilisationGains},
    required=("goal", "t0", "t1", "candidate_links", "kp1", "kp2", "ks", "cd"),
    reshape=_carried_object,
)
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

    target: Target
    goal: Triple
    t0: NonNegative
    t1: Positive
    candidate_links: Joints
    contact_gap: Positive = 0.01
    gains: ObjectStabilisationGains = field(default_factory=ObjectStabilisationGains)
    mass_weighted: Flag = True
    axis_subspaces: tuple[Subspace, Subspace, Subspace] = AXIS_SUBSPACES_PAPER

    def __post_init__(self) -> None:
        if not isinstance(self.target, Cylinder):
            raise InvalidParameterError("object.target", self.target, "a Cylinder")
        object.__setattr__(self, "goal", vector3("object.goal", self.goal))
        t0, t1 = finite("object.t0", self.t0), finite("object.t1", self.t1)
        if t1 <= t0:
            raise InvalidParameterError("object.t1", t1, f"a time > t0 = {t0} [s]")
        object.__setattr__(self, "t0", t0)
        object.__setattr__(self, "t1", t1)
        candidates = link_numbers("object.candidate_links", self.candidate_links, "link")
        object.__setattr__(self, "candidate_links", candidates)
        object.__setattr__(self, "contact_gap", positive("object.contact_gap", self.contact_gap))
        object_params(self.gains, self.mass_weighted, self.axis_subspaces)


@toml_table(
    groups={"gains": AvoidanceGains},
    required=("obstacles", "kp1", "kp2", "safety_distance", "margin"),
)
@dataclass(frozen=True)
class AvoidanceConfig:
    """Obstacle avoidance (eqs. 56-58).

    Attributes:
        obstacles: Fixed cylinders to avoid (not the target or the carried object).
        gains: k_p1, k_p2, d_safety, d_0.
        mass_weighted: τ = M Jᵀ f (paper) or Jᵀ f.
    """

    obstacles: Annotated[tuple[Target, ...], Field(min_length=1)]
    gains: AvoidanceGains = field(default_factory=AvoidanceGains)
    mass_weighted: Flag = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "obstacles", tuple(self.obstacles))
        obstacle_params(self.obstacles, self.gains, mass_weighted=self.mass_weighted)


@toml_table(
    groups={"gains": SelfCollisionGains},
    required=("group_a", "group_b", "k1", "k2", "safety_distance", "margin"),
)
@dataclass(frozen=True)
class SelfCollisionConfig:
    """Self-collision avoidance between two groups of links (eqs. 59-61).

    Attributes:
        group_a: E.g. the virtual end-effector's links (scenario 2: 15-24).
        group_b: E.g. the rest of the arm (1-14). Pairs (i, j) with |i − j| < 2 are skipped.
        gains: k1, k2, d_safety, d_0.
        null_space: ``"dynamic"`` (J_aug M⁻¹ τ_self = 0) or ``"paper"`` (J_aug τ_self = 0).
    """

    group_a: Joints
    group_b: Joints
    gains: SelfCollisionGains = field(default_factory=SelfCollisionGains)
    null_space: Literal["dynamic", "paper"] = "dynamic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "group_a", link_numbers("self.group_a", self.group_a, "link"))
        object.__setattr__(self, "group_b", link_numbers("self.group_b", self.group_b, "link"))
        if not self.pairs:
            raise InvalidParameterError(
                "self.group_b", self.group_b, "links non-adjacent to at least one of group_a"
            )
        self_collision_params(self.pairs, self.gains, null_space=self.null_space)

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


@toml_table(groups={"gains": AttitudeGains}, required=("kp", "kd"))
@dataclass(frozen=True)
class AttitudeConfig:
    """Base attitude PD (eqs. 62-63); ignored for a fixed base.

    Attributes:
        gains: K_p, K_d per base axis.
        target: Desired base attitude [x, y, z, w].
        error: ``"rotation_vector"`` or ``"quaternion"``.
    """

    gains: AttitudeGains = field(default_factory=AttitudeGains)
    target: tuple[Real, Real, Real, Real] = (0.0, 0.0, 0.0, 1.0)
    error: Literal["rotation_vector", "quaternion"] = "rotation_vector"

    def __post_init__(self) -> None:
        pd = attitude_params(self.gains, self.target, self.error)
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
        force_control: False: the segments run their PD through P = I only: no force law,
            no projector, no impedance (the study's arm (a), position control only; the
            force tasks still read their sensors and latch the first contact for the
            signals). True (default): eqs. (33)-(34).
        projector_mass: ``"segment"`` (default, the paper's eq. 22): P and Λ from the
            segment's block M̂. ``"full"``: from the whole arm's M with A padded with zeros
            (at most one force task), P applied to the whole arm's motion torque
            M q̈_cmd (+ h): the force link's normal is then decoupled from every joint's
            motion branch, which the block projector leaves coupled with gain 1 − ρ
            (ρ = Λ_block A (M⁻¹)_ss Aᵀ ≈ 1.6 at scenario 1's contact).
        log_decoupling: Log each force task's Λ [kg] and ρ (``<name>_effective_mass``,
            ``<name>_decoupling_ratio``); off by default (a full solve per tick).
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
    force_control: bool = True
    projector_mass: Literal["segment", "full"] = "segment"
    log_decoupling: bool = False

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
        if self.projector_mass not in PROJECTOR_MASS:
            raise InvalidParameterError(
                "projector_mass", self.projector_mass, " or ".join(PROJECTOR_MASS)
            )
        forces = [s.joints for s in segments if s.force is not None]
        if self.projector_mass == "full" and len(forces) > 1:
            raise InvalidParameterError(
                "projector_mass", self.projector_mass, f"'segment' with {len(forces)} force tasks"
            )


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
