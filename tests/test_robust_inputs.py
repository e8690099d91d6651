"""Bad input gets one clear error naming the field (issue 13): URDFs, scenario files, logs.

The 5000-link URDFs are loaded in a child process: before the fix, the C++ parser overflowed
its stack and the process died with a segmentation fault (exit 139), which would have taken
pytest with it.
"""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hrsm.cli import app
from hrsm.errors import HrsmError, InvalidStateError, ScenarioError, UrdfError
from hrsm.kane import KaneChain
from hrsm.model import Robot, generate_urdf, paper_urdf_path
from hrsm.params import chain_arm, paper_arm
from hrsm.scenarios import run_scenario
from hrsm.scenarios.loader import load_scenario, packaged_scenario_path, parse_scenario
from hrsm.sim.log import load_run

SCENARIO1 = packaged_scenario_path("scenario1").read_text()
SCENARIO2 = packaged_scenario_path("scenario2").read_text()
runner = CliRunner()


def _edited(text: str, old: str, new: str) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


# ------------------------------------------------------------------ URDF
_LOAD_IN_CHILD = """
import sys
from hrsm.errors import UrdfError
from hrsm.kane import KaneChain
from hrsm.model import Robot
from hrsm.params import chain_arm
path, loader = sys.argv[1], sys.argv[2]
try:
    if loader == "robot":
        Robot.from_urdf(path, chain_arm(5000))
    else:
        KaneChain.from_urdf(path, "fixed")
except UrdfError as error:
    print(f"UrdfError: {error}")
"""


@pytest.fixture(scope="module")
def urdf_5000_links(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("urdf") / "chain5000.urdf"
    path.write_text(generate_urdf(chain_arm(5000)))
    return path


@pytest.mark.parametrize("loader", ["robot", "kane"])
def test_a_5000_link_urdf_is_refused_without_crashing(urdf_5000_links: Path, loader: str) -> None:
    result = subprocess.run(
        [sys.executable, "-c", _LOAD_IN_CHILD, str(urdf_5000_links), loader],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, f"exit {result.returncode}: {result.stderr[-500:]}"
    assert "UrdfError" in result.stdout and "MAX_URDF_LINKS = 1000" in result.stdout


def test_kane_reads_a_binary_file_as_a_urdf_error(tmp_path: Path) -> None:
    path = tmp_path / "robot.urdf"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(UrdfError, match="not UTF-8"):
        KaneChain.from_urdf(path, "fixed")


_BAD_MAGNITUDES = [
    ('<mass value="1.95"/>', '<mass value="1e308"/>', "mass"),
    ('<origin xyz="0 0.6 0"', '<origin xyz="0 1e300 0"', "origin"),
    ('<origin xyz="0 0.16153846153846155 0"', '<origin xyz="0 0 -2e3"', "COM|origin"),
    ('<mass value="1.95"/>', '<mass value="2e6"/>', "mass"),
]


@pytest.mark.parametrize(
    ("old", "new", "what"), _BAD_MAGNITUDES, ids=["1e308kg", "1e300m", "com-2km", "2e6kg"]
)
def test_magnitudes_no_robot_has_are_refused_by_both_readers(
    tmp_path: Path, old: str, new: str, what: str
) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(_edited(paper_urdf_path(1).read_text(), old, new))
    with pytest.raises(UrdfError, match=f"({what}).*beyond what a robot has"):
        Robot.from_urdf(path, paper_arm(1))
    with pytest.raises(UrdfError, match=f"({what}).*beyond what a robot has"):
        KaneChain.from_urdf(path, "fixed")


def test_the_paper_urdfs_are_within_the_bounds() -> None:
    for scenario in (1, 2):
        Robot.from_urdf(paper_urdf_path(scenario), paper_arm(scenario))
        KaneChain.from_urdf(paper_urdf_path(scenario), "fixed")


# ------------------------------------------------------------------ scenario files
@pytest.mark.parametrize(
    ("old", "new", "key"),
    [
        ("impedance = true", 'impedance = "no"', "controller.impedance"),
        ("dt_ctrl = 0.001 ", 'dt_ctrl = "0.001" ', "simulation.dt_ctrl"),
        ("kp = 15.0 ", 'kp = "15" ', "controller.segments[0].force.kp"),
        ("duration = 20.0 ", "duration = true ", "simulation.duration"),
        ("seed = 1\n", 'seed = "7"\n', "simulation.seed"),
        ("seed = 1\n", "seed = -1\n", "simulation.seed"),
        ("kd = 16.0 ", "kd = nan ", "controller.segments[0].kd"),
    ],
    ids=[
        "bool-string",
        "float-string",
        "gain-string",
        "bool-duration",
        "seed-string",
        "seed-negative",
        "nan-gain",
    ],
)
def test_a_wrong_type_or_value_is_an_error_naming_the_key_only(
    old: str, new: str, key: str
) -> None:
    with pytest.raises(ScenarioError) as caught:
        parse_scenario(_edited(SCENARIO1, old, new), "my.toml")
    assert caught.value.key == key, str(caught.value)
    assert "constrained" not in str(caught.value) and "[and" not in str(caught.value)


def test_ints_are_still_accepted_where_floats_belong() -> None:
    text = _edited(SCENARIO1, "kd = 16.0 ", "kd = 16 ")
    text = _edited(text, "duration = 20.0 ", "duration = 20 ")
    scenario = parse_scenario(text)
    assert (
        scenario.controller.segments[0].position.kd == 16.0 and scenario.simulation.duration == 20.0
    )


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_binary_scenario_file_is_one_line(tmp_path: Path, command: str) -> None:
    path = tmp_path / "binary.toml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)))
    result = runner.invoke(app, [command, str(path), "--quiet", "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert "not a UTF-8 text file" in result.output and "Traceback" not in result.output
    with pytest.raises(ScenarioError, match="not a UTF-8"):
        load_scenario(path)


@pytest.mark.parametrize("command", ["run", "compare"])
def test_a_negative_seed_on_the_command_line_is_exit_2(tmp_path: Path, command: str) -> None:
    result = runner.invoke(
        app, [command, "scenario1", "--seed", "-1", "--quiet", "--out", str(tmp_path / "x")]
    )
    assert result.exit_code == 2, result.output
    assert "--seed" in result.output and "Traceback" not in result.output


def test_a_time_step_of_1e_300_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "tiny.toml"
    path.write_text(_edited(SCENARIO1, "dt_sim = 0.0005 ", "dt_sim = 1e-300 "))
    with pytest.raises(HrsmError, match="dt_sim") as caught:
        run_scenario(path, tmp_path / "out", progress=False, figures=False)
    assert "1e-06" in str(caught.value)


@pytest.mark.parametrize(
    ("text", "old", "new", "bodies"),
    [
        (SCENARIO1, "center = [-0.3, 1.7, 0.0]", "center = [0.0, 1.7, 0.0]", "'truss'"),
        (SCENARIO2, "center = [-0.35, 3.5, 0.0]", "center = [0.0, 2.5, 0.0]", "'object'"),
    ],
    ids=["scenario1-truss", "scenario2-object"],
)
def test_an_initial_overlap_is_refused_naming_the_bodies(
    tmp_path: Path, text: str, old: str, new: str, bodies: str
) -> None:
    path = tmp_path / "overlap.toml"
    path.write_text(_edited(text, old, new))
    with pytest.raises(HrsmError) as caught:
        run_scenario(path, tmp_path / "out", duration=0.01, progress=False, figures=False)
    message = str(caught.value)
    assert isinstance(caught.value, InvalidStateError | ScenarioError), message
    assert "link " in message and bodies in message and "max_penetration" in message
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------------------ run folders
@pytest.fixture(scope="module")
def saved_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("runs") / "run"
    run_scenario("scenario1", out, duration=0.01, progress=False, figures=False)
    return out


def _copy_with_log(saved_run: Path, target: Path, log: bytes) -> Path:
    target.mkdir()
    (target / "run.json").write_text((saved_run / "run.json").read_text())
    (target / "log.npz").write_bytes(log)
    return target


def test_a_truncated_log_is_not_a_valid_npz(saved_run: Path, tmp_path: Path) -> None:
    data = (saved_run / "log.npz").read_bytes()
    assert zipfile.is_zipfile(saved_run / "log.npz")
    folder = _copy_with_log(saved_run, tmp_path / "truncated", data[: len(data) // 2])
    with pytest.raises(HrsmError, match=r"not a valid \.npz"):
        load_run(folder)
    result = runner.invoke(app, ["view", str(folder), "--no-browser"])
    assert result.exit_code == 2 and "not a valid .npz" in result.output, result.output


def test_random_bytes_are_not_a_valid_npz(saved_run: Path, tmp_path: Path) -> None:
    noise = np.random.default_rng(13).bytes(4096)
    folder = _copy_with_log(saved_run, tmp_path / "random", noise)
    with pytest.raises(HrsmError, match=r"not a valid \.npz") as caught:
        load_run(folder)
    assert "pickled" not in str(caught.value)


def test_viewing_a_file_says_it_is_not_a_run_folder(saved_run: Path) -> None:
    result = runner.invoke(app, ["view", str(saved_run / "run.json"), "--no-browser"])
    assert result.exit_code == 2, result.output
    assert "not a run folder" in result.output and "does not exist" not in result.output
