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

#: file -> (what it promises: a substring of its stdout, or a file it writes, relative to
#: its working folder; extra arguments)
PROMISES: dict[str, tuple[str, str, tuple[str, ...]]] = {
    "contact_only.py": ("stdout", "measured (μ = 0)", ()),
    "custom_controller.py": ("file", "custom_controller.png", ()),
    "dynamics.py": ("stdout", "Pinocchio and Kane agree", ()),
    "live_view.py": ("file", "runs/live_view/replay.html", ("--no-browser",)),
    "scenario_from_python.py": ("stdout", "claim [met] Penetration below 5 mm", ()),
    "sweep.py": ("file", "runs/sweep_example_quick/results.csv", ()),
}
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


def test_every_promise_has_its_example() -> None:
    present = {path.name for path in EXAMPLES.glob("*.py")}
    assert set(PROMISES) <= present, f"entries without an example: {set(PROMISES) - present}"


@pytest.mark.parametrize("name", sorted(path.name for path in EXAMPLES.glob("*.py")))
def test_example_runs_quick(name: str, tmp_path: Path) -> None:
    assert name in PROMISES, f"examples/{name} has no entry in PROMISES of {__file__}"
    kind, promise, extra = PROMISES[name]
    folder = tmp_path.resolve()
    env = {**os.environ, "MPLBACKEND": "Agg", "BROWSER": "true", "HRSM_EXAMPLES_QUICK": "1"}
    completed = subprocess.run(
        [sys.executable, str(EXAMPLES / name), "--quick", *extra],
        cwd=folder,
        env=env,
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert completed.returncode == 0, (
        f"examples/{name} exited with {completed.returncode}:\n"
        f"{completed.stdout[-3000:]}\n{completed.stderr[-3000:]}"
    )
    if kind == "stdout":
        assert promise in completed.stdout, f"{promise!r} not in the output:\n{completed.stdout}"
    else:
        assert (folder / promise).is_file(), f"{promise} not written:\n{completed.stdout}"
    deadline = time.monotonic() + 10.0  # the servers and workers it started are gone
    while (left := _processes_in(folder)) and time.monotonic() < deadline:
        time.sleep(0.2)
    for pid in left:  # started by the example: stop them before failing
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
    assert not left, f"examples/{name} left processes running: {left}"
