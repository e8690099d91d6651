"""The conditions of the impedance study (issue 19): each a named set of scenario overrides.

A condition is what the plan did not expect: the target somewhere else, a faster wrap, a
heavier or lighter object. Every condition is applied to the same scenario file as the
sweep's ``[[cases]]`` (:mod:`hrsm.sweep.spec`), so a condition's points reproduce with
``hrsm run points/<id>/scenario.toml``.

Geometry (computed, not typed in): the *planned contact normal* of a link is the unit
vector from the target cylinder's axis to the link's midpoint in the planned configuration
at the end of the wrap (:func:`planned_contact_normal`; scenario 1: link 14 at t = 8 s,
scenario 2: link 24 at t = 5 s), perpendicular to the cylinder's axis. Target offsets move
the cylinder's centre:

* ``normal`` by ``-offset`` along that normal: a positive offset moves the target *away*
  from the link (a gap the plan does not close), a negative one *into* it (the plan pushes
  into the target);
* ``tangent`` along axis × normal (along the arm at the link, in the wrap's plane).

Choices made here (the issue gives the ranges, not the exact points):

* Scenario 1: normal offsets -2, -1, +1, +2, +3, +5 cm; tangent offsets -2, +2 cm; the wrap
  (the bumps that close it, planned over 1-8 s) in 4 s and 2 s instead of 7 s. Every
  condition runs with the bounded approach of the force law (``force.approach_speed`` 2 cm/s
  from the end of the planned wrap), without which a target that moved away is never
  touched (see :data:`hrsm.study.impedance.APPROACH`).
* Scenario 2: the object 1, 2 and 3 cm off along link 24's planned normal (away from it)
  and 2 cm towards it; its mass -30 % and +30 %.
* Training conditions of the tuned arm (the issue: nominal and two offsets): scenario 1
  nominal and the truss 2 cm closer and 2 cm farther along the normal; scenario 2 nominal and
  the object 2 cm off and 30 % lighter. Every other condition is held out.
"""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from hrsm.errors import InvalidParameterError
from hrsm.scenarios.loader import load_scenario, packaged_scenario_path

__all__ = [
    "GROUPS",
    "Condition",
    "planned_contact_normal",
    "scenario1_conditions",
    "scenario2_conditions",
    "study_conditions",
]

#: Condition groups, in the order the report shows them: (group, x-axis label of its figure).
GROUPS: dict[str, str] = {
    "nominal": "nominal",
    "normal": "target offset along the contact normal [cm] (+: away)",
    "tangent": "target offset along the arm [cm]",
    "wrap": "wrap duration [s] (planned: 7 s)",
    "object_offset": "object offset along the contact normal [cm] (+: away)",
    "object_mass": "object mass [% of 100 kg]",
}


@dataclass(frozen=True)
class Condition:
    """One condition of the study.

    Attributes:
        name: Identifier (a sweep case name), e.g. ``"normal_+2cm"``.
        label: What it is, in words.
        group: One of :data:`GROUPS`.
        value: Its position on the group's axis (cm, s or %); the nominal's is that
            axis's nominal value when plotted with a group.
        overrides: Scenario key -> value (empty for the nominal).
        training: Whether the tuned arm was tuned on it.
    """

    name: str
    label: str
    group: str
    value: float
    overrides: Mapping[str, Any] = field(default_factory=dict)
    training: bool = False

    def case(self) -> dict[str, Any]:
        """The sweep's ``[[cases]]`` table of this condition."""
        return {"name": self.name, **self.overrides}


@functools.cache
def _scenario(name: str) -> tuple[Any, dict[str, Any]]:
    path = packaged_scenario_path(name)
    return load_scenario(path), tomllib.loads(path.read_text(encoding="utf-8"))


def planned_contact_normal(scenario: str, link: int, target: str, t: float) -> np.ndarray:
    """Unit vector from ``target``'s axis to ``link``'s midpoint, planned, at time ``t``.

    Args:
        scenario: A shipped scenario name.
        link: The link (1-based).
        target: An obstacle's or the object's name.
        t: Time of the plan [s] (the end of the wrap).

    Returns:
        The normal, world frame, shape (3,), perpendicular to the target's axis.
    """
    from hrsm.scenarios.builder import build_scenario
    from hrsm.scenarios.context import BuildContext
    from hrsm.scenarios.references import build_joint_motion

    file, _ = _scenario(scenario)
    setup = build_scenario(file, scenario)
    robot = setup.world.robot
    angles = np.zeros(robot.n_links)
    for joint, degrees in file.initial.joint_angles_deg.items():
        angles[int(joint) - 1] = math.radians(degrees)
    reference = build_joint_motion(BuildContext(scenario), file.reference, angles)
    q_arm = robot.configuration(reference.evaluate(t).position, file.initial.base_quaternion)
    geometry = setup.contact_model.geometry
    geometry.update(setup.world.initial_configuration(q_arm))
    midpoint = geometry.capsule_segments_world()[link - 1].mean(axis=0)
    cylinders = {c.name: c for c in setup.world.obstacles}
    if setup.world.free_object is not None:
        cylinders[setup.world.free_object.cylinder.name] = setup.world.free_object.cylinder
    if target not in cylinders:
        raise InvalidParameterError("target", target, f"one of {sorted(cylinders)}")
    cylinder = cylinders[target]
    axis = np.asarray(cylinder.axis, dtype=float)
    axis = axis / np.linalg.norm(axis)
    radial = midpoint - np.asarray(cylinder.center, dtype=float)
    radial -= (radial @ axis) * axis
    return radial / np.linalg.norm(radial)


def _moved(center: Sequence[float], direction: np.ndarray, distance: float) -> list[float]:
    return [round(float(x), 12) for x in np.asarray(center, dtype=float) + distance * direction]


def _cm(offset: float) -> str:
    return f"{100 * offset:+g}cm"


#: The approach every scenario-1 condition runs with, and where the plan's wrap ends.
S1_WRAP_END = 8.0
S1_APPROACH_SPEED = 0.02


def scenario1_conditions() -> tuple[Condition, ...]:
    """Scenario 1's conditions (module docstring): nominal, normal, tangent, wrap duration."""
    _, data = _scenario("scenario1")
    centre = data["obstacles"][0]["center"]
    normal = planned_contact_normal("scenario1", 14, "truss", S1_WRAP_END)
    axis = np.asarray(data["obstacles"][0]["axis"], dtype=float)
    tangent = np.cross(axis / np.linalg.norm(axis), normal)
    key = "obstacles[0].center"
    conditions = [Condition("nominal", "as planned", "nominal", 0.0, {}, training=True)]
    for offset in (-0.02, -0.01, 0.01, 0.02, 0.03, 0.05):
        where = "farther from" if offset > 0 else "closer to"
        conditions.append(
            Condition(
                f"normal_{_cm(offset)}",
                f"truss {abs(100 * offset):g} cm {where} link 14 than planned",
                "normal",
                100 * offset,
                {key: _moved(centre, normal, -offset)},
                training=offset in (-0.02, 0.02),
            )
        )
    for offset in (-0.02, 0.02):
        conditions.append(
            Condition(
                f"tangent_{_cm(offset)}",
                f"truss {100 * offset:+g} cm along the arm at link 14",
                "tangent",
                100 * offset,
                {key: _moved(centre, tangent, offset)},
            )
        )
    bumps = data["reference"]["bumps"]
    closing = [i for i, b in enumerate(bumps) if b["t1"] == S1_WRAP_END]
    for duration in (4.0, 2.0):
        t0 = bumps[closing[0]]["t0"]
        overrides: dict[str, Any] = {f"reference.bumps[{i}].t1": t0 + duration for i in closing}
        overrides["controller.segments[0].force.approach_start"] = t0 + duration
        conditions.append(
            Condition(
                f"wrap_{duration:g}s",
                f"the wrap closed in {duration:g} s instead of {S1_WRAP_END - t0:g} s",
                "wrap",
                duration,
                overrides,
            )
        )
    return tuple(conditions)


def scenario2_conditions() -> tuple[Condition, ...]:
    """Scenario 2's conditions (module docstring): object offset and mass."""
    _, data = _scenario("scenario2")
    centre = data["object"]["center"]
    normal = planned_contact_normal("scenario2", 24, data["object"]["name"], 5.0)
    conditions = [Condition("nominal", "as planned", "nominal", 0.0, {}, training=True)]
    for offset in (-0.02, 0.01, 0.02, 0.03):
        where = "farther from" if offset > 0 else "closer to"
        conditions.append(
            Condition(
                f"object_{_cm(offset)}",
                f"object {abs(100 * offset):g} cm {where} link 24 than planned",
                "object_offset",
                100 * offset,
                {"object.center": _moved(centre, normal, -offset)},
                training=offset == 0.02,
            )
        )
    mass = float(data["object"]["mass"])
    for factor in (0.7, 1.3):
        conditions.append(
            Condition(
                f"mass_{round(100 * factor)}pct",
                f"object mass {round(100 * factor)} % of the planned {mass:g} kg",
                "object_mass",
                100 * factor,
                {"object.mass": mass * factor},
                training=factor == 0.7,
            )
        )
    return tuple(conditions)


def study_conditions(scenario: str) -> tuple[Condition, ...]:
    """The conditions of ``scenario`` ("scenario1" or "scenario2")."""
    if scenario == "scenario1":
        return scenario1_conditions()
    if scenario == "scenario2":
        return scenario2_conditions()
    raise InvalidParameterError("study.scenario", scenario, "'scenario1' or 'scenario2'")
