"""Every script in ``examples/`` runs in quick mode and gives what its docstring promises.

A new example is tested by being added: it must get an entry in ``PROMISES`` (the test of a
file without one fails), and runs as a subprocess in a fresh folder with ``--quick``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"

#: file -> what it promises: ("stdout", a substring of its output) or ("file", a path it
#: writes, relative to its working folder)
PROMISES: dict[str, tuple[tuple[str, str], ...]] = {
    "contact_only.py": (("stdout", "measured (μ = 0)"),),
    "custom_controller.py": (("file", "custom_controller.png"),),
    "dynamics.py": (("stdout", "Pinocchio and Kane agree"),),
    "live_view.py": (
        ("stdout", "live view: open http://127.0.0.1:"),
        ("file", "runs/live_view/replay.html"),
    ),
    "scenario_from_python.py": (("stdout", "claim [met] Penetration below 5 mm"),),
    "sweep.py": (("file", "runs/sweep_example_quick/results.csv"),),
    "tune.py": (("file", "runs/tune_example_quick/best.toml"), ("stdout", "best trial")),
}
#: file -> arguments after ``--quick``
ARGUMENTS: dict[str, tuple[str, ...]] = {"live_view.py": ("--no-browser",)}
TIMEOUT = 300.0  # [s] per example: a bound on a hung run, not a speed assertion


def _processes_in(folder: Path) -> dict[int, str]:
    """The processes of this user working in ``folder``: pid -> command line."""
    found = {}
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            if Path(os.readlink(entry / "cwd")) == folder:
                command = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
                found[int(entry.name)] = command
        except OSError:  # gone, or another user's
            continue
    return found


def _stop_leftovers(folder: Path) -> dict[int, str]:
    """Wait up to 10 s for the processes working in ``folder`` to end; kill and return the rest.

    They can only have been started by the example under test (servers, Dask workers).
    """
    deadline = time.monotonic() + 10.0
    while (left := _processes_in(folder)) and time.monotonic() < deadline:
        time.sleep(0.2)
    for pid in left:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    return left


def test_every_promise_has_its_example() -> None:
    present = {path.name for path in EXAMPLES.glob("*.py")}
    assert set(PROMISES) <= present, f"entries without an example: {set(PROMISES) - present}"
    assert set(ARGUMENTS) <= set(PROMISES), "arguments for an example without promises"


@pytest.mark.parametrize("name", sorted(path.name for path in EXAMPLES.glob("*.py")))
def test_example_runs_quick(name: str, tmp_path: Path) -> None:
    assert name in PROMISES, f"examples/{name} has no entry in PROMISES of {__file__}"
    folder = tmp_path.resolve()
    env = {**os.environ, "MPLBACKEND": "Agg", "BROWSER": "true"}  # no display, no browser
    env.pop("HRSM_EXAMPLES_QUICK", None)  # the --quick flag is what is tested
    try:
        completed = subprocess.run(
            [sys.executable, str(EXAMPLES / name), "--quick", *ARGUMENTS.get(name, ())],
            cwd=folder,
            env=env,
            capture_output=True,
            text=True,
            timeout=TIMEOUT,
        )
    finally:
        left = _stop_leftovers(folder)
    assert not left, f"examples/{name} left processes running: {left}"
    assert completed.returncode == 0, (
        f"examples/{name} exited with {completed.returncode}:\n"
        f"{completed.stdout[-3000:]}\n{completed.stderr[-3000:]}"
    )
    for kind, promise in PROMISES[name]:
        if kind == "stdout":
            assert promise in completed.stdout, f"{promise!r} not printed:\n{completed.stdout}"
        else:
            assert (folder / promise).is_file(), f"{promise} not written:\n{completed.stdout}"
