"""Scenario files: the shipped ones carry the paper's values; bad files fail clearly."""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import pytest
from pydantic import Field, TypeAdapter, ValidationError

from hrsm.errors import ScenarioError
from hrsm.scenarios import (
    build_scenario,
    load_scenario,
    packaged_scenario_path,
    parse_scenario,
    wrap_bend_angle,
    wrap_center_world,
    wrap_inradius,
)
from hrsm.tables import Positive, toml_table

#: The paper's §6 values each shipped file must carry: force link, impedance joints, M_H,d
#: [kg], B_H,d [N s/m], and F_d(t) [N] at sample times [s].
PAPER = {
    "scenario1": (14, tuple(range(6, 16)), 100.0, 2000.0, {0.5: 10.0, 2.0: 10.0, 25.0: 10.0}),
    "scenario2": (
        24,
        tuple(range(14, 25)),
        400.0,
        5000.0,
        {0.5: 0.0, 1.49: 0.0, 1.5: 5.0, 9.99: 5.0, 10.0: 10.0, 25.0: 10.0},
    ),
}


@pytest.mark.parametrize("name", sorted(PAPER))
def test_shipped_files_carry_the_papers_gains(name: str) -> None:
    link, joints, inertia, damping, forces = PAPER[name]
    scenario = load_scenario(name)
    force_segment = next(s for s in scenario.controller.segments if s.force is not None)
    force = force_segment.force  # the file's table is the ForceTaskConfig
    assert force.sensor_link == link
    assert (force.gains.kp, force.gains.ki) == (15.0, 7.0)  # paper §6: K_fp, K_fi
    assert force.gains.damping == (10.0,) * 6  # K_damp
    assert (force_segment.position.kp, force_segment.position.kd) == (10.0, 16.0)  # K_p1, K_d1
    impedance = force_segment.impedance
    assert impedance.joints == joints
    assert (impedance.inertia, impedance.damping) == (inertia, damping)
    setup = build_scenario(scenario, name)
    assert setup.controller.config.segments[0] == force_segment
    schedule = force.schedule
    for t, expected in forces.items():
        assert schedule(t) == pytest.approx(expected), t


@pytest.mark.parametrize("name", ["scenario1", "scenario2"])
def test_target_sits_at_the_centre_of_the_planned_wrap(name: str) -> None:
    scenario = load_scenario(name)
    setup = build_scenario(scenario, name)
    robot = setup.world.robot
    target = scenario.obstacles[0] if name == "scenario1" else scenario.object
    bend = wrap_bend_angle(robot.arm.link.length, target.radius, robot.arm.link.capsule_radius)
    angles = np.zeros(24)
    first_bend = 7 if name == "scenario1" else 16
    last_bend = 14 if name == "scenario1" else 24
    angles[first_bend - 1 : last_bend] = bend
    q = robot.configuration(angles)
    centre = wrap_center_world(robot, q, first_bend + 2, wrap_inradius(robot.arm.link.length, bend))
    np.testing.assert_allclose(centre, target.center, atol=1e-6)
    planned = next(b for b in scenario.reference.bumps if first_bend in b.joints)
    preload = math.radians(planned.displacement_deg) - bend
    assert 0.0 < preload < math.radians(1.0), "the plan presses slightly into the target"


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "my.toml"
    path.write_text(text)
    return path


def _edited(old: str, new: str) -> str:
    text = packaged_scenario_path("scenario1").read_text()
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("duration = 20.0", "duration = -1.0", "simulation.duration"),
        ("duration = 20.0", "duraton = 20.0", "simulation.duraton"),
        ('base = "fixed"', 'base = "wobbly"', "model.base"),
        ("kp = 15.0", "kp = 0.0", "controller.segments[0].force.kp"),
        ('target = "truss"', 'target = "tree"', "controller.segments[0].force.target"),
        ('joints = "6-15"', 'joints = "15-6"', "controller.segments[0].impedance.joints"),
        ("radius = 0.25", "radius = 0.0", "obstacles[0].radius"),
        ("link = 14                # Paper", "link = 40                # Paper", "sensors[0].link"),
    ],
)
def test_bad_values_name_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    path = _write(tmp_path, _edited(old, new))
    with pytest.raises(ScenarioError) as info:
        scenario = load_scenario(path)
        build_scenario(scenario, str(path))
    assert key in str(info.value), str(info.value)
    assert str(path) in str(info.value)


def test_missing_key_and_syntax(tmp_path: Path) -> None:
    text = packaged_scenario_path("scenario1").read_text().replace("force_link = 14\n", "", 1)
    with pytest.raises(ScenarioError, match=r"metrics\.force_link: missing key"):
        parse_scenario(text, "x.toml")
    with pytest.raises(ScenarioError, match="TOML syntax"):
        parse_scenario("name = ", "x.toml")
    with pytest.raises(ScenarioError, match="cannot be read"):
        load_scenario(tmp_path / "absent.toml")


def _hrsm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hrsm", *args], capture_output=True, text=True, timeout=300
    )


def test_cli_bad_toml_is_one_line_without_traceback(tmp_path: Path) -> None:
    path = _write(tmp_path, _edited("duration = 20.0", 'duration = "long"'))
    result = _hrsm("run", str(path), "--quiet", "--out", str(tmp_path / "run"))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "simulation.duration" in lines[0], result.stderr
    assert "Traceback" not in result.stderr


def test_cli_help_for_run_and_compare() -> None:
    for command in ("run", "compare"):
        result = _hrsm(command, "--help")
        assert result.returncode == 0 and "--duration" in result.stdout


# --------------------------------------------------------------------------------------------
# the QP controller's section
# --------------------------------------------------------------------------------------------
def _edited2(old: str, new: str) -> str:
    text = packaged_scenario_path("scenario2").read_text()
    assert old in text, old
    return text.replace(old, new, 1)


@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ('["joints", "carry"]]', '["joints", "carrry"]]', "controller.qp"),
        ('["joints", "carry"]]', '["joints"]]', "controller.qp"),
        (
            "damping = 5000.0              # Paper B_H,d, read",
            "# no damping",
            "controller.qp.tasks",
        ),
        ('obstacles = ["post"]\nlinks', 'obstacles = ["pole"]\nlinks', "controller.qp.barriers[0]"),
        ('kind = "object_trajectory"', 'kind = "teleport"', "controller.qp.tasks"),
        ("influence = 0.15", "influence = 0.01", "controller.qp.barriers"),
    ],
)
def test_bad_qp_values_name_the_key(tmp_path: Path, old: str, new: str, key: str) -> None:
    path = _write(tmp_path, _edited2(old, new))
    with pytest.raises(ScenarioError) as info:
        build_scenario(load_scenario(path), str(path), controller="qp")
    assert key in str(info.value), str(info.value)


def test_qp_controller_is_built_from_the_file() -> None:
    from hrsm.control.qp import (
        BaseAttitudeTask,
        ContactForceTask,
        DistanceBarrier,
        JointTrajectoryTask,
        ObjectTrajectoryTask,
        QPController,
    )

    setup = build_scenario(load_scenario("scenario2"), "scenario2", controller="qp")
    controller = setup.controller
    assert isinstance(controller, QPController) and setup.controller_kind == "qp"
    kinds = [[type(m) for m in level] for level in controller.levels]
    assert kinds == [
        [BaseAttitudeTask, ContactForceTask],
        [JointTrajectoryTask, ObjectTrajectoryTask],
    ]
    assert [m.name for level in controller.levels for m in level] == [
        "attitude",
        "grip",
        "joints",
        "carry",
    ]
    barriers = [c for c in controller.limits if isinstance(c, DistanceBarrier)]
    assert [b.d_safe for b in barriers] == [0.05, 0.03]
    # the metrics' force phases come from the QP's force task
    assert [p.target for p in setup.metrics.force_phases] == [0.0, 5.0, 10.0]


def test_qp_rejects_no_impedance_and_paper_needs_segments(tmp_path: Path) -> None:
    with pytest.raises(ScenarioError, match="--no-impedance"):
        build_scenario(load_scenario("scenario1"), "scenario1", controller="qp", impedance=False)
    text = packaged_scenario_path("scenario1").read_text()
    start = text.index("[controller.qp]")
    path = _write(tmp_path, text[:start].replace('kind = "paper"', 'kind = "qp"', 1))
    with pytest.raises(ScenarioError, match=r"controller.*\[controller\.qp\]"):
        load_scenario(path)
    path = _write(tmp_path, text[:start])
    with pytest.raises(ScenarioError, match=r"controller\.qp"):
        build_scenario(load_scenario(path), str(path), controller="qp")


def test_cli_rejects_an_unknown_controller(tmp_path: Path) -> None:
    result = _hrsm("run", "scenario1", "--controller", "mpc", "--out", str(tmp_path / "r"))
    assert result.returncode == 2 and "--controller" in result.stderr
    assert "Traceback" not in result.stderr


def test_narrow_phase_choices_are_the_contact_packages() -> None:
    import typing

    from hrsm.contact import NARROW_PHASE, NARROW_PHASES
    from hrsm.scenarios.schema import SimulationSection

    field = SimulationSection.model_fields["narrow_phase"]
    assert typing.get_args(field.annotation) == NARROW_PHASES
    assert field.default == NARROW_PHASE


# ------------------------------------------------------------------ one configuration tier
@toml_table()
@dataclass(frozen=True)
class _Gains:
    kp: Positive = 15.0
    limit: Annotated[Positive, Field(validation_alias="integral_limit")] = 20.0


@toml_table(groups={"gains": _Gains}, required=("link", "kp"))
@dataclass(frozen=True)
class _Task:
    sensor_link: Annotated[int, Field(ge=1, validation_alias="link")]
    gains: _Gains = _Gains()
    speed: Positive | None = None


def test_a_configuration_dataclass_is_its_own_table() -> None:
    """Flat gains fill the nested group, aliases name the file's keys, required keys hold."""
    adapter = TypeAdapter(_Task)
    task = adapter.validate_python({"link": 3, "kp": 2, "integral_limit": 4.0})
    assert task == _Task(sensor_link=3, gains=_Gains(kp=2.0, limit=4.0))
    for table, kind, loc in [
        ({"link": 3}, "missing_key", ()),
        ({"link": 3, "kp": 1.0, "gains": {}}, "unexpected_keyword_argument", ("kp",)),
        ({"link": 3, "kp": 1.0, "limit": 1.0}, "unexpected_keyword_argument", ("limit",)),
        ({"link": 3, "kp": "1"}, "float_type", ("gains", "kp")),
        ({"link": 0, "kp": 1.0}, "greater_than_equal", ("link",)),
    ]:
        with pytest.raises(ValidationError) as info:
            adapter.validate_python(table)
        first = info.value.errors()[0]
        assert (first["type"], first["loc"]) == (kind, loc), table


def test_parsed_tables_are_the_controllers_configs() -> None:
    scenario = load_scenario("scenario2")
    config = build_scenario(scenario, "scenario2").controller.config
    assert config.segments == tuple(scenario.controller.segments)
    assert config.object_transport == scenario.controller.transport
    assert config.avoidance == scenario.controller.avoidance
    assert config.self_collision == scenario.controller.self_collision
    assert config.attitude == scenario.controller.attitude
    force = config.segments[0].force
    assert force is not None and force.follow_object and force.target.name == scenario.object.name
