"""The wheel ships what an installed hrsm reads at run time; one version, printed and logged.

The wheel is built once per session from a copy of the files setuptools reads (so nothing is
written into the checkout and no stale ``build/`` can hide a missing file), without build
isolation and without network: the test extra brings setuptools.
"""

from __future__ import annotations

import email
import json
import os
import shutil
import subprocess
import sys
import tomllib
import zipfile
from importlib import metadata
from pathlib import Path

import numpy as np
import pytest
from packaging.version import Version

import hrsm
import hrsm.model.robot as robot_module
import hrsm.model.urdf as urdf_module
from hrsm.control import ZeroTorqueController
from hrsm.model import Robot, paper_urdf_path, write_paper_urdfs
from hrsm.model.world import World
from hrsm.params import chain_arm, paper_arm
from hrsm.scenarios import PACKAGED_SCENARIOS
from hrsm.sim import SimulationConfig, Simulator
from hrsm.viz.html import VIEWER_SCRIPT

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
VERSION = PYPROJECT["project"]["version"]
#: What setuptools reads to build the wheel (pyproject's readme, license-files, the package).
BUILD_INPUTS = ("pyproject.toml", "README.md", "LICENSE", "hrsm")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """The wheel built from the checkout, and pip's combined output."""
    try:
        setuptools = Version(metadata.version("setuptools"))
    except metadata.PackageNotFoundError:
        setuptools = Version("0")
    assert setuptools >= Version("77"), (
        f"setuptools {setuptools} cannot build hrsm (needs >= 77): reinstall the test extra"
    )
    source = tmp_path_factory.mktemp("source")
    for name in BUILD_INPUTS:
        path = ROOT / name
        if path.is_dir():
            shutil.copytree(path, source / name, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            shutil.copy2(path, source / name)
    out = tmp_path_factory.mktemp("wheel")
    command = [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation"]
    result = subprocess.run(
        [*command, "--no-index", "-w", str(out), str(source)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1"},
    )
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    wheels = sorted(out.glob("hrsm-*.whl"))
    assert len(wheels) == 1, f"expected one wheel in {out}, found {wheels}"
    return wheels[0], output


def _package_files() -> set[str]:
    """Every file of the ``hrsm`` package in the checkout, as wheel names."""
    return {
        path.relative_to(ROOT).as_posix()
        for path in (ROOT / "hrsm").rglob("*")
        if path.is_file()
        and "__pycache__" not in path.parts
        and not path.name.startswith(".")  # editor swap files, .DS_Store
        and not path.name.endswith(("~", ".pyc", ".orig", ".rej"))
    }


def test_wheel_holds_run_time_files(wheel: tuple[Path, str]) -> None:
    with zipfile.ZipFile(wheel[0]) as archive:
        names = set(archive.namelist())
    # what `hrsm run` and `hrsm compare` read: the scenario files; py.typed for type checkers
    run_time = {f"hrsm/scenarios/{name}.toml" for name in PACKAGED_SCENARIOS} | {"hrsm/py.typed"}
    assert run_time <= names, f"missing from the wheel: {sorted(run_time - names)}"
    # every module and data file of the package (a new subpackage or asset cannot be left out)
    missing = _package_files() - names
    assert not missing, f"files of hrsm/ missing from the wheel: {sorted(missing)}"
    dist_info = f"hrsm-{VERSION}.dist-info/"
    stray = sorted(n for n in names if not n.startswith(("hrsm/", dist_info)))
    assert not stray, f"the wheel ships files outside hrsm/: {stray}"


def test_wheel_metadata(wheel: tuple[Path, str]) -> None:
    path, output = wheel
    assert path.name.startswith(f"hrsm-{VERSION}-"), path.name
    dist_info = f"hrsm-{VERSION}.dist-info"
    with zipfile.ZipFile(path) as archive:
        metadata = email.message_from_bytes(archive.read(f"{dist_info}/METADATA"))
        entry_points = archive.read(f"{dist_info}/entry_points.txt").decode()
        license_text = archive.read(f"{dist_info}/licenses/LICENSE").decode()
    assert metadata["Version"] == VERSION
    assert metadata["License-Expression"] == "BSD-3-Clause"
    assert metadata.get_all("License-File") == ["LICENSE"]
    assert "Copyright (c)" in license_text and "hrsm developers" in license_text
    assert "hrsm = hrsm.cli:main" in entry_points
    # pip re-emits the build backend's warnings (e.g. setuptools' deprecations) as this
    assert "BuildBackendWarning" not in output, "setuptools printed a warning:\n" + output
    assert "deprecat" not in output.lower(), "setuptools printed a deprecation:\n" + output


def test_version_from_installed_metadata() -> None:
    assert hrsm.__version__ == VERSION, "installed metadata is stale: reinstall (make install)"
    result = subprocess.run(
        [sys.executable, "-m", "hrsm", "--version"], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == f"hrsm {VERSION}"


def test_run_json_records_version(tmp_path: Path) -> None:
    world = World(Robot.from_params(chain_arm(3)))
    simulator = Simulator(world, ZeroTorqueController(3), SimulationConfig())
    q0 = world.initial_configuration(world.robot.neutral())
    simulator.run(q0, duration=0.01, out_dir=tmp_path, progress=False)
    info = json.loads((tmp_path / "run.json").read_text(encoding="utf-8"))
    assert info["versions"]["hrsm"] == hrsm.__version__ == VERSION


def test_viewer_script_is_found() -> None:
    # `hrsm view` and replay.html read meshcat's bundled viewer from the meshcat package
    assert VIEWER_SCRIPT.is_file(), f"meshcat's viewer script is missing: {VIEWER_SCRIPT}"


def _committed(scenario: int) -> Path:
    return ROOT / "urdf" / f"hrsm_scenario{scenario}.urdf"


@pytest.mark.parametrize("scenario", [1, 2])
def test_paper_robot_reads_no_file(
    scenario: int, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Robot.paper builds the committed file's model without reading it (no urdf/ needed)."""
    expected = Robot.from_urdf(_committed(scenario), paper_arm(scenario), "attitude")

    def no_read(path: object) -> str:
        raise AssertionError(f"Robot.paper read {path}")

    monkeypatch.setattr(robot_module, "read_urdf_text", no_read)
    monkeypatch.setattr(urdf_module, "_SOURCE_ROOT", tmp_path / "site-packages")
    monkeypatch.chdir(tmp_path)
    robot = Robot.paper(scenario, "attitude")
    q = robot.random_configuration(np.random.default_rng(scenario))
    v = np.random.default_rng(scenario + 10).standard_normal(robot.nv)
    np.testing.assert_array_equal(robot.mass_matrix(q), expected.mass_matrix(q))
    np.testing.assert_array_equal(
        robot.forward_dynamics(q, v, np.ones(robot.nv)),
        expected.forward_dynamics(q, v, np.ones(robot.nv)),
    )


def test_urdf_default_folder(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    assert urdf_module.default_urdf_directory() == ROOT / "urdf", "a checkout writes its urdf/"
    # an installed copy: hrsm/ sits in site-packages, which has no pyproject.toml
    monkeypatch.setattr(urdf_module, "_SOURCE_ROOT", tmp_path / "site-packages")
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert paper_urdf_path(1) == work / "hrsm_scenario1.urdf"
    written = write_paper_urdfs()
    assert written == [work / "hrsm_scenario1.urdf", work / "hrsm_scenario2.urdf"]
    for scenario, path in enumerate(written, start=1):
        assert path.read_text(encoding="utf-8") == _committed(scenario).read_text(encoding="utf-8")
    assert not (tmp_path / "urdf").exists()
