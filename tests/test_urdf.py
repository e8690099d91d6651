"""Generated URDF: tables and files agree, two parsers agree, bad files are rejected."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import yourdfpy

from hrsm.errors import UrdfError
from hrsm.model import (
    Robot,
    build_pinocchio_model,
    check_paper_urdfs,
    generate_urdf,
    paper_urdf_path,
    read_urdf_text,
    validate_model,
    write_paper_urdfs,
)
from hrsm.params import chain_arm, paper_arm


def test_committed_urdfs_match_tables() -> None:
    assert check_paper_urdfs() == [], "urdf/ is stale: run `hrsm urdf`"


def test_check_detects_drift(tmp_path: Path) -> None:
    write_paper_urdfs(tmp_path)
    path = paper_urdf_path(1, tmp_path)
    path.write_text(path.read_text().replace('value="1.95"', 'value="1.96"', 1))
    problems = check_paper_urdfs(tmp_path)
    assert len(problems) == 1 and "hrsm_scenario1.urdf" in problems[0]
    assert "1.96" in problems[0], "the diff should show the drifted value"


@pytest.mark.parametrize("n_links", [12, 48, 192])
def test_any_link_count(n_links: int) -> None:
    robot = Robot.from_params(chain_arm(n_links))
    assert robot.nv == n_links and len(robot.geometry_model.geometryObjects) == n_links
    tip = robot.link_transforms_world(robot.neutral())[-1].translation
    np.testing.assert_allclose(tip, [0.0, 0.6 + 0.2 * (n_links - 1), 0.0], atol=1e-12)


@pytest.mark.parametrize("scenario", [1, 2])
def test_yourdfpy_and_pinocchio_agree(scenario: int, rng: np.random.Generator) -> None:
    path = paper_urdf_path(scenario)
    urdf = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
    robot = Robot.paper(scenario, "fixed")
    names = [f"joint_{j}" for j in range(1, 25)]
    assert list(urdf.actuated_joint_names) == names
    for _ in range(10):
        q = robot.random_configuration(rng)
        urdf.update_cfg(dict(zip(names, q, strict=True)))
        transforms = robot.link_transforms_world(q)
        for j in range(1, 25):
            expected = urdf.get_transform(f"link_{j}", "base")
            np.testing.assert_allclose(
                transforms[j - 1].homogeneous, expected, atol=1e-9, err_msg=f"link_{j} pose"
            )
        pin.framesForwardKinematics(robot.model, robot.data, q)
        np.testing.assert_allclose(
            robot.data.oMf[robot.tip_frame_id].homogeneous,
            urdf.get_transform("tip", "base"),
            atol=1e-9,
        )


def test_inertial_at_com_equals_table_about_joint() -> None:
    robot = Robot.paper(1)
    link = paper_arm(1).link
    inertia = robot.model.inertias[1]
    assert inertia.mass == pytest.approx(1.95, rel=1e-15)
    np.testing.assert_allclose(inertia.lever, link.com, atol=1e-15)
    c = link.com
    about_joint = inertia.inertia + link.mass * (c @ c * np.eye(3) - np.outer(c, c))
    np.testing.assert_allclose(about_joint, np.diag([0.0582, 0.0027, 0.056]), atol=1e-15)


def test_capsules_span_joint_to_joint() -> None:
    robot = Robot.paper(1)
    q = robot.neutral()
    robot.update(q)
    for j in (1, 10, 24):
        placement = robot.geometry_data.oMg[j - 1]
        half = robot.geometry_model.geometryObjects[j - 1].geometry.halfLength
        ends = [placement.act(np.array([0.0, 0.0, s * half])) for s in (-1.0, 1.0)]
        joints = [0.6 + 0.2 * (j - 1), 0.6 + 0.2 * j]
        np.testing.assert_allclose(sorted(e[1] for e in ends), joints, atol=1e-12)


# ------------------------------------------------------------------------- bad files
def _mutated(pattern: str, replacement: str) -> str:
    text = generate_urdf(paper_arm(1))
    mutated, count = re.subn(pattern, replacement, text, count=1)
    assert count == 1, f"pattern {pattern!r} not found"
    return mutated


@pytest.mark.parametrize(
    ("pattern", "replacement", "message"),
    [
        (r'<mass value="1.95"/>', '<mass value="nan"/>', "mass"),
        (r'<mass value="1.95"/>', '<mass value="heavy"/>', "mass"),
        (r'<mass value="1.95"/>', '<mass value="-1.95"/>', "mass -1.95"),
        (r'(?s)(<link name="link_1">\s*)<inertial>.*?</inertial>', r"\1", "mass 0"),
        (r'<axis xyz="1 0 0"/>', '<axis xyz="0 0 0"/>', "axis"),
        (r'ixx="0.0073153846153846125"', 'ixx="-0.1"', "non-physical inertia"),
        (r'ixx="0.0073153846153846125"', 'ixx="0.1"', "non-physical inertia"),
    ],
    ids=[
        "nan-mass",
        "unparsable-mass",
        "negative-mass",
        "missing-inertial",
        "zero-axis",
        "negative-inertia",
        "triangle-inequality",
    ],
)
def test_non_physical_urdf_rejected(pattern: str, replacement: str, message: str) -> None:
    text = _mutated(pattern, replacement)
    with pytest.raises(UrdfError, match=message):
        robot_model = build_pinocchio_model(text, "fixed", "bad.urdf")
        validate_model(robot_model, "bad.urdf", expected_axes=paper_arm(1).axes_array)


def test_wrong_axis_rejected() -> None:
    text = _mutated(r'<axis xyz="1 0 0"/>', '<axis xyz="0 1 0"/>')
    with pytest.raises(UrdfError, match="joint_1"):
        Robot(paper_arm(1), "fixed", text, "swapped.urdf")


@pytest.mark.parametrize(
    "header",
    [
        '<!DOCTYPE robot [<!ENTITY x SYSTEM "file:///etc/passwd">]>\n',
        '<!ENTITY lol "lol">\n',
        "<!doctype robot>\n",
    ],
)
def test_doctype_and_entity_rejected(header: str, tmp_path: Path) -> None:
    text = generate_urdf(paper_arm(1)).replace("<robot ", header + "<robot ", 1)
    path = tmp_path / "evil.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError, match=r"evil\.urdf"):
        read_urdf_text(path)
    with pytest.raises(UrdfError, match="not allowed"):
        build_pinocchio_model(text, "fixed")


def test_unparsable_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(UrdfError, match="cannot be read"):
        read_urdf_text(tmp_path / "absent.urdf")
    with pytest.raises(UrdfError, match="parser"):
        build_pinocchio_model("<robot name='x'><link name='a'>", "fixed")
