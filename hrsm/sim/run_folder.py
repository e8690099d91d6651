"""Run folders are written beside their destination and moved into place when finished.

Re-running into an existing folder must not mix two runs (a scenario-1 run into a scenario-2
folder kept ``object_wrench.png``; an interrupted run kept the previous run's "completed"
``metrics.json``). :class:`StagedRunFolder`:

    1. checks the destination before anything is simulated: it must be absent, an empty
       folder, or a folder hrsm wrote (it holds ``run.json`` or ``comparison.md`` and nothing
       but what runs and comparisons hold); a regular file, an unnamed path ("" or ".") or a
       folder with other files is refused with :class:`hrsm.errors.RunFolderError`;
    2. creates a fresh hidden folder ``.<name>.partial-XXXX`` beside it (same file system,
       so the final move is a rename), which fails at once if the place is not writable;
    3. :meth:`StagedRunFolder.commit` replaces the destination by the finished folder: the
       previous contents are removed as a whole, never merged. :meth:`discard` removes the
       partial folder and leaves the destination as it was.

A run interrupted by SIGINT or SIGTERM is committed too, marked ``interrupted`` in
``run.json`` and ``metrics.json`` (:func:`mark_interrupted`). A process killed outright
(SIGKILL) can leave a ``.<name>.partial-*`` folder behind; the destination is untouched.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from hrsm.errors import RunFolderError
from hrsm.sim.log import RUN_FILE, atomic_write

__all__ = [
    "HRSM_FOLDER_FILES",
    "HRSM_FOLDER_MARKERS",
    "StagedRunFolder",
    "check_run_destination",
    "mark_interrupted",
]

#: Files whose presence makes a folder one hrsm wrote (a run, or a comparison of two runs).
HRSM_FOLDER_MARKERS = (RUN_FILE, "comparison.md")
#: Everything else a run or comparison folder holds (besides hidden temporary files and the
#: run folders of a comparison; an arm of a file's own ``[compare]`` keeps its scenario.toml).
HRSM_FOLDER_FILES = frozenset(
    {
        *HRSM_FOLDER_MARKERS,
        "log.npz",
        "metrics.json",
        "report.md",
        "replay.html",
        "figures",
        "scenario.toml",
    }
)


def _foreign_entries(folder: Path, depth: int = 0) -> list[str] | None:
    """Entries of ``folder`` hrsm did not write; None if it holds no hrsm marker at all."""
    entries = [entry for entry in folder.iterdir() if not entry.name.startswith(".")]
    if not any(entry.name in HRSM_FOLDER_MARKERS for entry in entries):
        return None
    foreign = []
    for entry in entries:
        if entry.name in HRSM_FOLDER_FILES:
            continue
        inner = _foreign_entries(entry, depth + 1) if entry.is_dir() and depth == 0 else None
        if inner is None or inner:  # not a run folder of a comparison, or one with extras
            foreign.append(entry.name)
    return foreign


def check_run_destination(path: str | os.PathLike[str]) -> Path:
    """Return ``path`` as a Path if a run may be written there, else raise.

    Raises:
        RunFolderError: an empty name, a file, or an existing folder hrsm did not write.
    """
    text = os.fspath(path)
    destination = Path(text)
    if not text.strip() or destination.name in ("", ".", ".."):
        raise RunFolderError(
            text,
            "expected a folder name (an empty path or '.' would mean the current folder)",
        )
    if destination.exists() and not destination.is_dir():
        raise RunFolderError(text, "exists and is a file: expected a run folder")
    if destination.is_dir():
        try:
            empty = not any(destination.iterdir())
            foreign = None if empty else _foreign_entries(destination)
        except OSError as error:
            raise RunFolderError(text, f"cannot be listed ({error.strerror})") from None
        if not empty and foreign is None:
            raise RunFolderError(
                text,
                "exists and is not an hrsm run folder (no run.json or comparison.md): "
                "choose another folder or remove it",
            )
        if foreign:
            raise RunFolderError(
                text,
                f"holds files hrsm did not write ({', '.join(sorted(foreign)[:5])}): it would "
                "be replaced as a whole; choose another folder or move them",
            )
    return destination


class StagedRunFolder:
    """A fresh folder beside ``destination``, moved into place by :meth:`commit`.

    Args:
        destination: Where the finished run goes (checked by :func:`check_run_destination`).

    Attributes:
        destination: The final folder.
        path: The folder to write into until :meth:`commit`.

    Raises:
        RunFolderError: the destination is refused, or its parent cannot be created or
            written.
    """

    def __init__(self, destination: str | os.PathLike[str]) -> None:
        self.destination = check_run_destination(destination)
        parent = self.destination.parent
        try:
            parent.mkdir(parents=True, exist_ok=True)
            self.path = Path(
                tempfile.mkdtemp(prefix=f".{self.destination.name}.partial-", dir=parent)
            )
        except OSError as error:
            raise RunFolderError(
                str(destination), f"cannot be created ({error.strerror or error})"
            ) from None
        os.chmod(self.path, 0o755)  # mkdtemp creates 0700; a run folder is meant to be shared

    def commit(self) -> Path:
        """Replace the destination by the staged folder; return the destination."""
        old = None
        if self.destination.exists():
            old = Path(
                tempfile.mkdtemp(prefix=f".{self.destination.name}.old-", dir=self.path.parent)
            )
            os.replace(self.destination, old / self.destination.name)
        os.replace(self.path, self.destination)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return self.destination

    def discard(self) -> None:
        """Remove the staged folder; the destination stays as it was."""
        shutil.rmtree(self.path, ignore_errors=True)

    def rebase(self, path: Path) -> Path:
        """Where ``path`` (inside the staged folder) is after :meth:`commit`."""
        return self.destination / Path(path).relative_to(self.path)


def mark_interrupted(
    folder: Path, signal_name: str, time: float | None, metrics_file: str = "metrics.json"
) -> float | None:
    """Set ``status = "interrupted"`` in a run folder's run.json and metrics.json.

    Args:
        folder: The run folder.
        signal_name: ``"SIGINT"`` or ``"SIGTERM"``.
        time: Simulated time reached [s], or None when unknown.
        metrics_file: Name of the metrics file.

    Returns:
        The simulated time reached [s], or None when the folder holds no run (no run.json).
    """
    run_path = folder / RUN_FILE
    if not run_path.exists():
        return None
    run = _read_json(run_path)
    if time is None:
        time = run.get("simulated_time_s")
    run.update(status="interrupted", interrupted_by=signal_name)
    _write_json(run_path, run, sort_keys=True)
    metrics_path = folder / metrics_file
    metrics = _read_json(metrics_path) if metrics_path.exists() else {}
    metrics.update(
        status="interrupted",
        interrupted_by=signal_name,
        simulated_time_s=time,
        failure=f"interrupted by {signal_name}"
        + (f" at t = {time:.6f} s" if isinstance(time, float | int) else ""),
    )
    _write_json(metrics_path, metrics)
    return float(time) if isinstance(time, float | int) else float("nan")


def _read_json(path: Path) -> dict[str, Any]:
    data = json.loads(path.read_text(encoding="utf-8"))
    return data if isinstance(data, dict) else {}


def _write_json(path: Path, data: dict[str, Any], sort_keys: bool = False) -> None:
    text = json.dumps(data, indent=2, sort_keys=sort_keys, default=float).encode("utf-8")
    atomic_write(path, lambda stream: stream.write(text), ".json")
