"""Every name a package exports exists, and the CLI's model commands work."""

from __future__ import annotations

import importlib
import pkgutil
import subprocess
import sys

import pytest

import hrsm


def _modules() -> list[str]:
    names = ["hrsm"]
    for info in pkgutil.walk_packages(hrsm.__path__, "hrsm."):
        names.append(info.name)
    return sorted(names)


@pytest.mark.parametrize("module_name", _modules())
def test_all_names_exist_and_are_sorted(module_name: str) -> None:
    module = importlib.import_module(module_name)
    exported = getattr(module, "__all__", None)
    if exported is None:
        assert module_name in {"hrsm.cli", "hrsm.__main__"}, f"{module_name} has no __all__"
        return
    missing = [name for name in exported if not hasattr(module, name)]
    assert not missing, f"{module_name}.__all__ names missing attributes: {missing}"
    assert list(exported) == sorted(exported, key=_isort_key), f"{module_name}.__all__ unsorted"


def _isort_key(name: str) -> tuple[int, str]:
    """Ruff's RUF022 order: CONSTANTS, then Classes, then functions."""
    if name.isupper():
        return (0, name)
    return (1 if name[0].isupper() else 2, name)


def _hrsm(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "hrsm", *args], capture_output=True, text=True, timeout=120
    )


def test_cli_urdf_check_and_info() -> None:
    result = _hrsm("urdf", "--check")
    assert result.returncode == 0, result.stderr
    result = _hrsm("info")
    assert result.returncode == 0, result.stderr
    assert "hrsm_scenario2 (attitude base): 24 links, nq = 28, nv = 27" in result.stdout


def test_cli_help_on_every_command() -> None:
    from hrsm.cli import app

    names = [
        command.name or command.callback.__name__.replace("_", "-")
        for command in app.registered_commands
    ]
    assert {"run", "compare", "sweep", "tune", "view"} <= set(names), names
    for command in ([], *([name] for name in names)):
        result = _hrsm(*command, "--help")
        assert result.returncode == 0 and "Usage" in result.stdout, command


def test_cli_unknown_command_fails() -> None:
    result = _hrsm("frobnicate")
    assert result.returncode != 0
