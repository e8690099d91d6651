"""The scenario file format (TOML), validated with pydantic.

Every table rejects unknown keys; every key without a default must be present. Joint and
link lists are TOML arrays of integers or range strings such as ``"6-15"``. Angles in the
file are in degrees (``*_deg``), everything else is SI. See ``hrsm/scenarios/scenario1.toml``
for a commented example; a user copies a file, edits it and runs ``hrsm run my.toml``.
Tables with a ``kind`` (``[[controller.qp.tasks]]``) or a ``quantity`` (``[[claims]]``) are
discriminated unions: each kind is its own model, with only its own keys.

The paper controller's tables and the sensors are not mirrored here: they are validated
straight into their frozen configurations (``[[controller.segments]]`` is a
:class:`~hrsm.control.paper_config.SegmentConfig`, ``[[sensors]]`` a
:class:`~hrsm.sim.config.ForceSensorConfig`, ...), whose annotations are the schema. The
names those tables use (a force task's ``target``, the avoided ``obstacles``) are resolved
against the file's own ``[[obstacles]]`` and ``[object]`` (:func:`file_names`, passed as the
validation context).
"""

from __future__ import annotations

import copy
import math
import re
from collections.abc import Mapping, Sequence
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    AfterValidator,
    BaseModel,
    BeforeValidator,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)
from pydantic_core import PydanticCustomError

from hrsm.analysis.claims import Claim, parse_metric_path
from hrsm.analysis.metrics import METRIC_KEYS
from hrsm.contact.geometry import NARROW_PHASE
from hrsm.control.paper_config import (
    AttitudeConfig,
    AvoidanceConfig,
    ObjectTransportConfig,
    SegmentConfig,
    SelfCollisionConfig,
)
from hrsm.errors import HrsmError, InvalidParameterError, ScenarioError
from hrsm.model.world import Cylinder
from hrsm.scenarios.overrides import parse_key
from hrsm.sim.config import ForceSensorConfig, SimulationConfig
from hrsm.tables import NonNegative, Positive, Real, SchedulePairs, parse_joint_list

__all__ = [
    "BUILTIN_ARMS",
    "ArmsClaimSection",
    "BaseAttitudeTaskSection",
    "BumpSection",
    "ClaimSection",
    "CompareArmSection",
    "CompareSection",
    "ContactForceTaskSection",
    "ControllerSection",
    "CylinderSection",
    "ErrorClaimSection",
    "InitialSection",
    "JointTrajectoryTaskSection",
    "MetricsSection",
    "ModelSection",
    "ObjectSection",
    "ObjectTrajectoryTaskSection",
    "PostureTaskSection",
    "QPBarrierSection",
    "QPSection",
    "QPTaskSection",
    "ReferenceSection",
    "ScenarioFile",
    "SimulationSection",
    "ValueClaimSection",
    "file_names",
    "parse_joint_list",
]


JointList = Annotated[list[int], BeforeValidator(parse_joint_list)]
PositiveFloat = Positive
NonNegativeFloat = NonNegative
FiniteFloat = Real
Vector3 = Annotated[list[FiniteFloat], Field(min_length=3, max_length=3)]
Quaternion = Annotated[list[FiniteFloat], Field(min_length=4, max_length=4)]


#: F_d(t) as ``[[t_start, F_d], ...]`` [s, N], t_start increasing.
Schedule = SchedulePairs


class _Section(BaseModel):
    # strict: "15", "no" or true where a number or a bool belongs is an error naming the key
    # (pydantic's strict mode still accepts an int where a float belongs)
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class ModelSection(_Section):
    """The arm: joint-axis table and base motion."""

    axes: str = Field(description="'table1', 'table4' or one letter x/y/z per joint")
    base: Literal["fixed", "attitude"]


class SimulationSection(_Section):
    """``[simulation]``: the run's length and contact search; the rest is the simulator's.

    ``duration`` [s] and ``narrow_phase`` (how contact pairs are found: one of
    ``hrsm.contact.NARROW_PHASES``, the choice documented at
    :data:`hrsm.contact.geometry.NARROW_PHASE`) belong to the run; every other key is a field
    of :class:`~hrsm.sim.config.SimulationConfig` (time steps, limits, seed, integrator),
    validated into :attr:`config` (its sensors are the file's ``[[sensors]]``).
    """

    duration: PositiveFloat
    narrow_phase: Literal["coal", "closed_form_capsules", "closed_form"] = NARROW_PHASE
    config: SimulationConfig = SimulationConfig()

    @model_validator(mode="before")
    @classmethod
    def _simulator_keys(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        own = {"duration", "narrow_phase", "sensors"}  # sensors: unknown here, [[sensors]]
        return {
            **{k: v for k, v in data.items() if k in own},
            "config": {k: v for k, v in data.items() if k not in own},
        }


class CylinderSection(_Section):
    """A fixed cylinder: name, radius [m], length [m], centre [m], axis (world)."""

    name: str = Field(min_length=1)
    radius: PositiveFloat
    length: PositiveFloat
    center: Vector3
    axis: Vector3 = [0.0, 0.0, 1.0]

    def cylinder(self) -> Cylinder:
        """The :class:`~hrsm.model.world.Cylinder` this table describes."""
        x, y, z = self.center
        a, b, c = self.axis
        return Cylinder(self.name, self.radius, self.length, (x, y, z), (a, b, c))


class ObjectSection(CylinderSection):
    """The free-floating object: a solid cylinder of ``mass`` [kg]."""

    mass: PositiveFloat


class InitialSection(_Section):
    """Initial configuration: joint angles [deg] by joint number (others 0), base attitude."""

    joint_angles_deg: dict[str, FiniteFloat] = {}
    base_quaternion: Annotated[list[FiniteFloat], Field(min_length=4, max_length=4)] = [
        0.0,
        0.0,
        0.0,
        1.0,
    ]

    @field_validator("joint_angles_deg")
    @classmethod
    def _joint_keys(cls, value: dict[str, float]) -> dict[str, float]:
        for key in value:
            if not key.isdigit() or int(key) < 1:
                raise ValueError(f"joint key {key!r} is not a joint number >= 1")
        return value

    @field_validator("base_quaternion")
    @classmethod
    def _unit(cls, value: list[float]) -> list[float]:
        norm = math.sqrt(sum(x * x for x in value))
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"base_quaternion {value} has norm {norm:.6g}, not 1")
        return value


class BumpSection(_Section):
    """A smooth joint-velocity bump moving ``joints`` by ``displacement_deg`` over [t0, t1]."""

    t0: NonNegativeFloat
    t1: PositiveFloat
    joints: JointList
    displacement_deg: FiniteFloat | list[FiniteFloat]

    @model_validator(mode="after")
    def _order(self) -> BumpSection:
        if self.t1 <= self.t0:
            raise ValueError(f"t1 = {self.t1} must be after t0 = {self.t0}")
        if isinstance(self.displacement_deg, list) and len(self.displacement_deg) != len(
            self.joints
        ):
            raise ValueError(
                f"{len(self.displacement_deg)} displacements for {len(self.joints)} joints"
            )
        return self


class ReferenceSection(_Section):
    """The planned joint motion (paper Figs. 8, 17): bumps added to the initial angles."""

    bumps: list[BumpSection] = []


Gain = PositiveFloat | list[PositiveFloat]


class _QPTask(_Section):
    """What every ``[[controller.qp.tasks]]`` entry has: a name for ``levels``, a weight."""

    name: str = Field(min_length=1)
    weight: PositiveFloat = 1.0


class JointTrajectoryTaskSection(_QPTask):
    """``kind = "joint_trajectory"``: the file's ``[reference]`` on ``joints`` (default all).

    ``kp``, ``kd``: acceleration gains, the paper's K_p1, K_d1 of eq. (31) read as
    M (q̈_d + K_p e + K_d ė).
    """

    kind: Literal["joint_trajectory"]
    kp: Gain
    kd: Gain
    joints: JointList | None = None


class ContactForceTaskSection(_QPTask):
    """``kind = "contact_force"``: eq. (23) along the contact normal on sensor ``link``.

    Against ``target``; ``schedule`` F_d(t), ``inertia`` M_d [kg] or ``"natural"`` (the arm's
    own inertia along the normal), ``damping`` B_d [N s/m], ``contact_threshold`` [N],
    ``joints`` (the leaning segment's joints that realise it, default all),
    ``filter_time_constant`` [s] of the sensor's low-pass; ``relative_links`` (a free target:
    the row is relative to these links' mean midpoint); ``force_kp``, ``force_ki``,
    ``force_damping``, ``integral_limit``: the force law of eq. (30) in the inverse dynamics
    (all three gains or none).
    """

    kind: Literal["contact_force"]
    link: int = Field(ge=1)
    target: str
    schedule: Schedule
    inertia: PositiveFloat | Literal["natural"]
    damping: PositiveFloat
    contact_threshold: PositiveFloat = 1.0
    filter_time_constant: NonNegativeFloat = 0.0
    joints: JointList | None = None
    relative_links: JointList | None = None
    force_kp: PositiveFloat | None = None
    force_ki: PositiveFloat | None = None
    force_damping: PositiveFloat | None = None
    integral_limit: PositiveFloat = 20.0

    @model_validator(mode="after")
    def _force_gains(self) -> ContactForceTaskSection:
        force = (self.force_kp, self.force_ki, self.force_damping)
        if any(v is not None for v in force) and any(v is None for v in force):
            raise ValueError("give all of force_kp, force_ki, force_damping, or none")
        return self


class ObjectTrajectoryTaskSection(_QPTask):
    """``kind = "object_trajectory"``: the gripping ``links`` carry the object to ``goal``.

    Over [``t0``, ``t1``] [s] on world ``axes``; ``kp``, ``kd``; ``start_time`` (default t0).
    """

    kind: Literal["object_trajectory"]
    links: JointList
    goal: Vector3
    t0: NonNegativeFloat
    t1: PositiveFloat
    kp: Gain
    kd: Gain
    start_time: NonNegativeFloat | None = None
    axes: list[Annotated[int, Field(ge=0, le=2)]] = [0, 1]

    @model_validator(mode="after")
    def _order(self) -> ObjectTrajectoryTaskSection:
        if self.t1 <= self.t0:
            raise ValueError(f"t1 = {self.t1} must be after t0 = {self.t0}")
        return self


class BaseAttitudeTaskSection(_QPTask):
    """``kind = "base_attitude"``: ``kp``, ``kd`` [1/s², 1/s] towards ``quaternion``."""

    kind: Literal["base_attitude"]
    kp: Gain
    kd: Gain
    quaternion: Quaternion = [0.0, 0.0, 0.0, 1.0]


class PostureTaskSection(_QPTask):
    """``kind = "posture"``: a regulariser towards the initial angles of ``joints``."""

    kind: Literal["posture"]
    kp: Gain
    kd: Gain
    joints: JointList | None = None


#: One task of the QP controller (``[[controller.qp.tasks]]``); ``kind`` selects its model.
QPTaskSection = Annotated[
    JointTrajectoryTaskSection
    | ContactForceTaskSection
    | ObjectTrajectoryTaskSection
    | BaseAttitudeTaskSection
    | PostureTaskSection,
    Field(discriminator="kind"),
]


class QPBarrierSection(_Section):
    """Collision barriers d̈ + k₁ ḋ + k₂ (d − d_safe) ≥ 0 (``[[controller.qp.barriers]]``).

    ``obstacles`` (names) against ``links``, or self-collision ``group_a`` against
    ``group_b``; pairs closer than ``influence`` [m] get a row (at most ``max_pairs``).
    """

    name: str = Field(min_length=1)
    obstacles: list[str] = []
    links: JointList | None = None
    group_a: JointList | None = None
    group_b: JointList | None = None
    safety_distance: PositiveFloat
    influence: PositiveFloat
    k1: NonNegativeFloat
    k2: NonNegativeFloat
    max_pairs: Annotated[int, Field(ge=1)] = 16
    soft_level: Annotated[int, Field(ge=0)] | None = None

    @model_validator(mode="after")
    def _pairs(self) -> QPBarrierSection:
        obstacle = bool(self.obstacles) or self.links is not None
        self_ = self.group_a is not None or self.group_b is not None
        if obstacle == self_:
            raise ValueError("give either obstacles and links, or group_a and group_b")
        if obstacle and (not self.obstacles or self.links is None):
            raise ValueError("an obstacle barrier needs both obstacles and links")
        if self_ and (self.group_a is None or self.group_b is None):
            raise ValueError("a self-collision barrier needs both group_a and group_b")
        if self.influence <= self.safety_distance:
            raise ValueError(
                f"influence {self.influence} must exceed safety_distance {self.safety_distance}"
            )
        return self


class QPSection(_Section):
    """The strict task-priority QP controller (``hrsm run --controller qp``).

    ``levels`` lists task names, highest priority first; every task is in one level.
    ``eps_abs``, ``eps_rel``, ``max_iter``, ``reset_penalties``: ProxSuite's settings,
    default those of :class:`hrsm.control.qp.SolverSettings`. ``solver``: every level's
    back-end, ``"proxsuite"`` (default) or ``"daqp"`` (the ``qp-daqp`` extra).
    """

    solver: Literal["proxsuite", "daqp"] = "proxsuite"
    mode: Literal["strict", "weighted"] = "strict"
    epsilon: NonNegativeFloat = 1e-4
    acceleration_limit: PositiveFloat | None = None
    base_acceleration_limit: PositiveFloat | None = None
    levels: list[Annotated[list[str], Field(min_length=1)]] = Field(min_length=1)
    tasks: list[QPTaskSection] = Field(min_length=1)
    barriers: list[QPBarrierSection] = []
    eps_abs: PositiveFloat | None = None
    eps_rel: NonNegativeFloat | None = None
    max_iter: Annotated[int, Field(ge=1)] | None = None
    reset_penalties: bool | None = None

    @model_validator(mode="after")
    def _levels(self) -> QPSection:
        names = [t.name for t in self.tasks]
        if len(set(names)) != len(names):
            raise ValueError(f"task names {names} repeat")
        placed = [name for level in self.levels for name in level]
        unknown = sorted(set(placed) - set(names))
        if unknown:
            raise ValueError(f"levels name unknown tasks {unknown} (tasks: {names})")
        if len(set(placed)) != len(placed):
            raise ValueError(f"a task appears in more than one level: {placed}")
        unplaced = [name for name in names if name not in placed]
        if unplaced:
            raise ValueError(f"tasks {unplaced} are in no level")
        for barrier in self.barriers:
            if barrier.soft_level is not None and barrier.soft_level >= len(self.levels):
                raise ValueError(
                    f"barrier {barrier.name!r}: soft_level {barrier.soft_level} but only "
                    f"{len(self.levels)} levels"
                )
        return self


ControllerKind = Literal["paper", "qp"]


class ControllerSection(_Section):
    """The controller and every gain: the paper's (eq. 64) and, optionally, the QP's.

    The paper controller's arms: ``force_control = false`` is position control only (the
    segments' PD through P = I, no force law, no impedance); ``impedance = false`` (or
    ``--no-impedance``) is hybrid motion/force without impedance (eq. 33 throughout);
    both true (the default) is the hybrid impedance controller (eq. 34 after contact).
    """

    kind: ControllerKind = "paper"
    impedance: bool = True
    force_control: bool = True
    force_before_contact: bool = False
    bias_compensation: bool = True
    corrected_position: bool = False
    projector_mass: Literal["segment", "full"] = "segment"
    log_decoupling: bool = False
    segments: list[SegmentConfig] = []
    transport: ObjectTransportConfig | None = None
    avoidance: AvoidanceConfig | None = None
    self_collision: SelfCollisionConfig | None = None
    attitude: AttitudeConfig | None = None
    qp: QPSection | None = None

    @model_validator(mode="after")
    def _kind(self) -> ControllerSection:
        if self.kind == "paper" and not self.segments:
            raise ValueError("the paper controller needs at least one [[controller.segments]]")
        if self.kind == "qp" and self.qp is None:
            raise ValueError("kind = 'qp' needs a [controller.qp] section")
        return self


class MetricsSection(_Section):
    """What the metrics of ``metrics.json`` refer to (see hrsm/analysis/metrics.py)."""

    impedance_links: JointList
    force_link: int = Field(ge=1)
    tracking_interval: (
        Annotated[list[NonNegativeFloat], Field(min_length=2, max_length=2)] | None
    ) = None
    tracking_joints: JointList | None = None
    carrying_interval: (
        Annotated[list[NonNegativeFloat], Field(min_length=2, max_length=2)] | None
    ) = None
    grip_start: NonNegativeFloat | None = None
    obstacles: list[str] = []


# --------------------------------------------------------------------------------------------
# claims
# --------------------------------------------------------------------------------------------
#: The runs of the built-in comparisons: ``hrsm compare`` (no_impedance, impedance) and ``hrsm
#: compare --controllers`` (paper, qp). A file's ``[compare]`` adds its own two arms.
BUILTIN_ARMS = ("no_impedance", "impedance", "paper", "qp")


def _known_arms(value: str | list[str], info: ValidationInfo) -> str | list[str]:
    """A claim's arm(s): built-in ones or the file's ``[compare].arms`` (the context's)."""
    context = info.context if isinstance(info.context, Mapping) else {}
    known = (*BUILTIN_ARMS, *context.get("arms", ()))
    for name in (value,) if isinstance(value, str) else value:
        if name not in known:
            raise PydanticCustomError(
                "unknown_name",
                "no arm named {name}: expected one of {known} (a file's own arms are named "
                "in [compare].arms)",
                {"name": repr(name), "known": ", ".join(known)},
            )
    return value


#: The arm(s) a claim is checked on (:data:`BUILTIN_ARMS` or the file's ``[compare].arms``),
#: checked as a whole so that an unknown name is reported as such, not as a union member.
Arms = Annotated[str | Annotated[list[str], Field(min_length=1)], AfterValidator(_known_arms)]
#: The two arms of a ratio or a difference.
ArmPair = Annotated[list[str], Field(min_length=2, max_length=2), AfterValidator(_known_arms)]
Test = Literal["<", "<=", ">", ">=", "=="]


def _metric_path(value: str) -> str:
    try:
        root = parse_metric_path(value)[0]
    except InvalidParameterError as error:
        raise ValueError(str(error)) from None
    summaries = tuple(f"{kind}_" for kind in get_args(ControllerKind))
    if root not in METRIC_KEYS and not str(root).startswith(summaries):
        raise ValueError(
            f"{value!r} is not a metric of metrics.json ({', '.join(METRIC_KEYS)}, or a "
            f"controller summary's {'/'.join(s + '*' for s in summaries)})"
        )
    return value


#: A path into metrics.json, e.g. ``"max_penetration_m"`` or ``"force_phases[-1].mean_N"``.
MetricPath = Annotated[str, AfterValidator(_metric_path)]


class _Claim(_Section):
    """What every ``[[claims]]`` entry has (see :mod:`hrsm.analysis.claims`).

    ``label``: the claim in words; ``figure``: the paper's figure (or section) it comes from
    (absent: a bound of this project); ``test`` and ``bound``: quantity ``test`` bound, SI;
    ``evidence``: a format template of the measured evidence; ``scale``: factor applied to the
    evidence's values (1000: m -> mm).
    """

    label: str = Field(min_length=1)
    figure: str | None = None
    test: Test
    bound: FiniteFloat
    evidence: str = "{value:.4g}"
    scale: PositiveFloat = 1.0

    def claim(self) -> Claim:
        """The claim to evaluate (:func:`hrsm.analysis.claims.evaluate_claims`)."""
        raise NotImplementedError

    @model_validator(mode="after")
    def _valid(self) -> _Claim:
        try:
            self.claim()
        except InvalidParameterError as error:
            raise ValueError(str(error)) from None
        return self


def _arms(arm: str | Sequence[str]) -> tuple[str, ...]:
    return (arm,) if isinstance(arm, str) else tuple(arm)


class ValueClaimSection(_Claim):
    """``quantity = "value"``: bound one arm's ``metric`` (a list: each must pass).

    ``arm``: the run(s) it is checked on, e.g. ``["impedance", "qp"]``.
    """

    quantity: Literal["value"]
    arm: Arms
    metric: MetricPath | Annotated[list[MetricPath], Field(min_length=1)]

    def claim(self) -> Claim:
        """The claim to evaluate."""
        metrics = (self.metric,) if isinstance(self.metric, str) else tuple(self.metric)
        return Claim(
            self.label,
            metrics,
            self.test,
            self.bound,
            self.quantity,
            _arms(self.arm),
            evidence=self.evidence,
            scale=self.scale,
            figure=self.figure,
        )


class ErrorClaimSection(_Claim):
    """``quantity = "error"`` or ``"relative_error"``: |metric − reference| (/ |reference|).

    ``reference``: a metric of the same run, e.g. ``"force_phases[-1].target_N"``.
    """

    quantity: Literal["error", "relative_error"]
    arm: Arms
    metric: MetricPath
    reference: MetricPath

    def claim(self) -> Claim:
        """The claim to evaluate."""
        return Claim(
            self.label,
            (self.metric,),
            self.test,
            self.bound,
            self.quantity,
            _arms(self.arm),
            self.reference,
            self.evidence,
            self.scale,
            self.figure,
        )


class ArmsClaimSection(_Claim):
    """``quantity = "ratio"`` or ``"difference"``: ``metric`` of ``arms[0]`` over/minus ``arms[1]``.

    ``evidence`` names the arms, e.g. ``"{impedance} vs {no_impedance} (ratio {ratio:.2f})"``.
    """

    quantity: Literal["ratio", "difference"]
    arms: ArmPair
    metric: MetricPath
    evidence: str

    def claim(self) -> Claim:
        """The claim to evaluate."""
        return Claim(
            self.label,
            (self.metric,),
            self.test,
            self.bound,
            self.quantity,
            tuple(self.arms),
            evidence=self.evidence,
            scale=self.scale,
            figure=self.figure,
        )


#: One ``[[claims]]`` entry; ``quantity`` selects its model.
ClaimSection = Annotated[
    ValueClaimSection | ErrorClaimSection | ArmsClaimSection, Field(discriminator="quantity")
]


# --------------------------------------------------------------------------------------------
# the file's own comparison
# --------------------------------------------------------------------------------------------
_ARM_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
#: Names an arm cannot have: the comparison folder's own entries.
_RESERVED_ARM_NAMES = ("figures",)


def _arm_name(value: str) -> str:
    if not _ARM_NAME.fullmatch(value) or value in _RESERVED_ARM_NAMES:
        raise ValueError(
            f"arm name {value!r}: expected letters, digits and '_', not starting with a digit "
            f"(it names the run's folder and a claim's evidence field), not "
            f"{', '.join(map(repr, _RESERVED_ARM_NAMES))}"
        )
    return value


#: A ``[compare]`` arm's name: a folder name and a Python identifier (``{hybrid}`` in evidence).
ArmName = Annotated[str, AfterValidator(_arm_name)]


def _scenario_key(key: str) -> str:
    try:
        path = parse_key(key, "[compare]")
    except ScenarioError as error:
        raise ValueError(f"{key!r}: {error.problem}") from None
    if path[0] in ("compare", "claims"):
        raise ValueError(f"{key!r}: an arm changes the scenario, not [compare] or [[claims]]")
    return key


#: A dotted scenario key (:func:`hrsm.scenarios.overrides.parse_key`).
ScenarioKey = Annotated[str, AfterValidator(_scenario_key)]


class CompareArmSection(_Section):
    """``[compare.<arm>]``: what this arm changes in the file (absent or empty: the file).

    ``unset``: dotted keys whose table entry is removed (each must be in the file); ``set``:
    dotted key -> value, the sweep's syntax (``"controller.segments[0].force.law" = "pi"``).
    The arm's scenario is the file with its ``unset`` then its ``set`` applied.
    """

    set: dict[ScenarioKey, Any] = {}
    unset: list[ScenarioKey] = []


class CompareSection(_Section):
    """``[compare]``: the file's own two arms for ``hrsm compare`` (instead of no/with impedance).

    ``arms``: two distinct names, in the comparison's order ((a) first); the file's claims
    name them. ``[compare.<arm>]`` (optional, one per arm): :class:`CompareArmSection`, read
    into :attr:`tables`.
    """

    arms: Annotated[list[ArmName], Field(min_length=2, max_length=2)]
    tables: dict[str, CompareArmSection] = {}

    @model_validator(mode="before")
    @classmethod
    def _arm_tables(cls, data: Any) -> Any:
        if not isinstance(data, dict):
            return data
        tables = {k: v for k, v in data.items() if k != "arms"}
        return {**({"arms": data["arms"]} if "arms" in data else {}), "tables": tables}

    @model_validator(mode="after")
    def _arms(self) -> CompareSection:
        if self.arms[0] == self.arms[1]:
            raise ValueError(f"arms {self.arms}: expected two different names")
        strays = [name for name in self.tables if name not in self.arms]
        if strays:
            raise ValueError(
                f"[compare.{strays[0]}] is not one of the arms {self.arms}: name each table "
                "after an arm of 'arms'"
            )
        return self

    def changes(self, arm: str) -> CompareArmSection:
        """What ``arm`` changes in the file (nothing when it has no table)."""
        return self.tables.get(arm, CompareArmSection())


class ScenarioFile(_Section):
    """A whole scenario."""

    name: str = Field(min_length=1)
    description: str = ""
    model: ModelSection
    simulation: SimulationSection
    obstacles: list[CylinderSection] = []
    object: ObjectSection | None = None
    initial: InitialSection = InitialSection()
    sensors: list[ForceSensorConfig] = []
    reference: ReferenceSection = ReferenceSection()
    controller: ControllerSection
    metrics: MetricsSection
    choices: list[str] = Field(
        default=[], description="Modelling choices of this scenario, listed in report.md"
    )
    compare: CompareSection | None = Field(
        default=None, description="The file's own two arms for hrsm compare"
    )
    claims: list[ClaimSection] = Field(
        default=[], description="The claims hrsm compare checks, in comparison.md's order"
    )

    _data: dict[str, Any] = PrivateAttr(default_factory=dict)

    @classmethod
    def model_validate(  # type: ignore[override]
        cls, obj: Any, *, context: Any = None, **options: Any
    ) -> ScenarioFile:
        """Validate a scenario's data, its names resolved by :func:`file_names` by default."""
        scenario = super().model_validate(
            obj, context=file_names(obj) if context is None else context, **options
        )
        scenario._data = copy.deepcopy(obj) if isinstance(obj, dict) else {}
        return scenario

    @property
    def data(self) -> dict[str, Any]:
        """The data the file was validated from, as read (a copy)."""
        return copy.deepcopy(self._data)


def file_names(data: object) -> dict[str, Any]:
    """The names a scenario's tables use: ``cylinders`` (name -> Cylinder), ``object``, ``arms``.

    Read from the data's ``[[obstacles]]``, ``[object]`` and ``[compare].arms`` (the arms its
    claims may name besides :data:`BUILTIN_ARMS`); an entry that is not valid is left out (the
    file's validation reports it, before any name that used it).
    """
    tables = data if isinstance(data, Mapping) else {}
    compare = tables.get("compare")
    arms = compare.get("arms") if isinstance(compare, Mapping) else None
    own_arms = tuple(a for a in arms if isinstance(a, str)) if isinstance(arms, list) else ()
    entries: list[tuple[type[CylinderSection], object]] = [
        (CylinderSection, entry) for entry in tables.get("obstacles", None) or ()
    ]
    free = tables.get("object")
    if free is not None:
        entries.append((ObjectSection, free))
    cylinders: dict[str, Cylinder] = {}
    for kind, entry in entries:
        try:
            cylinder = kind.model_validate(entry).cylinder()
        except (ValidationError, HrsmError):
            continue
        cylinders[cylinder.name] = cylinder
    name = free.get("name") if isinstance(free, Mapping) else None
    return {
        "cylinders": cylinders,
        "object": name if name in cylinders else None,
        "arms": own_arms,
    }
