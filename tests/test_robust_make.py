"""``make test`` sets up Chromium itself (the viz tests render in it): apt as root on Debian.

The Makefile's ``chromium`` step runs here against stub ``apt-get`` and ``id`` commands placed
first on PATH, with ``CHROMIUM_COMMANDS`` naming a browser that does not exist, so that nothing
is installed and the machine's own Chromium (if any) is not seen.
"""

from __future__ import annotations

import os
import stat
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
_MISSING = "no-such-browser-hrsm"
_MAKE_CHROMIUM = ("make", "--no-print-directory", "-C", str(ROOT), "chromium")


def _stub(folder: Path, name: str, body: str) -> None:
    path = folder / name
    path.write_text(f"#!/bin/sh\n{body}\n")
    path.chmod(path.stat().st_mode | stat.S_IXUSR)


def _make_chromium(tmp_path: Path, uid: int) -> tuple[subprocess.CompletedProcess[str], Path]:
    stubs = tmp_path / "bin"
    stubs.mkdir()
    calls = tmp_path / "apt-calls"
    _stub(stubs, "apt-get", f'echo "$@" >> {calls}')
    _stub(stubs, "id", f"echo {uid}")
    env = {**os.environ, "PATH": f"{stubs}:{os.environ['PATH']}"}
    result = subprocess.run(
        [*_MAKE_CHROMIUM, f"CHROMIUM_COMMANDS={_MISSING}"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    return result, calls


def test_make_test_runs_the_chromium_step_before_pytest() -> None:
    dry = subprocess.run(
        ["make", "-n", "--no-print-directory", "-C", str(ROOT), "test"],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    ).stdout
    lines = dry.splitlines()
    chromium = [i for i, line in enumerate(lines) if "chromium" in line]
    tests = [i for i, line in enumerate(lines) if "-m pytest" in line]
    assert chromium and tests and chromium[0] < tests[0], dry


def test_missing_chromium_is_installed_with_apt_as_root_on_debian(tmp_path: Path) -> None:
    if not Path("/etc/debian_version").exists():
        raise AssertionError("this check needs a Debian machine (the project's CI is Debian)")
    result, calls = _make_chromium(tmp_path, uid=0)
    assert result.returncode == 0, result.stderr
    assert calls.read_text().splitlines() == ["update -qq", "install -y -qq chromium"]
    assert "installing Debian's chromium" in result.stdout


def test_missing_chromium_without_root_prints_one_line_saying_what_to_install(
    tmp_path: Path,
) -> None:
    result, calls = _make_chromium(tmp_path, uid=1000)
    assert result.returncode == 0, result.stderr
    assert not calls.exists(), "apt-get must not run without root"
    lines = result.stdout.strip().splitlines()
    assert len(lines) == 1, result.stdout
    assert "Chromium is missing" in lines[0] and "apt-get install chromium" in lines[0]


def test_an_installed_chromium_is_left_alone(tmp_path: Path) -> None:
    result, calls = _make_chromium(tmp_path, uid=0)
    assert result.returncode == 0
    stubs = tmp_path / "bin"
    _stub(stubs, "fake-chromium", "exit 0")
    again = subprocess.run(
        [*_MAKE_CHROMIUM, "CHROMIUM_COMMANDS=fake-chromium"],
        env={**os.environ, "PATH": f"{stubs}:{os.environ['PATH']}"},
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert again.returncode == 0 and again.stdout == ""
    assert len(calls.read_text().splitlines()) == 2, "apt-get ran again with Chromium present"


def test_ci_runs_exactly_the_readme_command() -> None:
    script = (ROOT / ".ci" / "run").read_text()
    commands = [
        line.strip()
        for line in script.splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    assert commands[-1] == "make test"
    assert not any("apt-get" in command for command in commands), commands
