"""Run logs: preallocated channels, atomic ``log.npz`` + ``run.json``, and a loader.

A run folder holds:
    * ``log.npz``: one array per channel, first axis = log sample; plain numeric arrays
      readable with ``np.load(path, allow_pickle=False)``;
    * ``run.json``: parameters, seed, package versions, wall time, real-time factor, status.

Both are written atomically (a temporary file in the same folder, then ``os.replace``), so a
reader never sees half a file, even when a run is interrupted while saving.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from hrsm.errors import HrsmError, InvalidParameterError

__all__ = [
    "LOG_FILE",
    "RUN_FILE",
    "LogBuffer",
    "RunRecord",
    "atomic_write",
    "load_run",
    "package_versions",
]

#: Scalar types written into a scalar channel's row as they are.
_SCALARS = frozenset({float, int, bool, np.float64, np.bool_, np.int64})

LOG_FILE = "log.npz"
RUN_FILE = "run.json"


class LogBuffer:
    """Log of at most ``capacity`` samples; channels are created at their first sample.

    Memory grows with what was recorded, not with the capacity: each channel starts with
    :attr:`INITIAL_ROWS` rows and doubles when full (a run that diverges early, or a capacity
    computed for a long duration, costs only the samples taken). Rows are zero-filled: a
    channel that a sample omits keeps zeros in that row (the simulator omits the per-link
    contact channels of a contact-free state), as does a channel created after the first
    sample for the rows before it.

    A writer with a fixed float row of its own (the simulator's time, state, torques and
    readings in one array) may :meth:`pack` channels into it after the first sample: those
    channels become column views of one preallocated block, and each later sample copies the
    whole row into the block with one write (:meth:`record`'s ``row``) instead of one write
    per channel. What :meth:`arrays` returns is unchanged: the same names, in the same
    order, shapes, dtype (float) and values.

    Args:
        capacity: Maximum number of samples.
    """

    #: Rows allocated per channel at its first sample.
    INITIAL_ROWS = 1024

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise InvalidParameterError("log capacity", capacity, "an integer >= 1")
        self.capacity = int(capacity)
        self.count = 0
        self._channels: dict[str, np.ndarray] = {}
        self._shapes: dict[str, tuple[int, ...]] = {}  # each channel's row shape
        # the packed channels (see pack): the block (rows, row width) and name -> columns
        self._block: np.ndarray | None = None
        self._packed: dict[str, tuple[slice, tuple[int, ...]]] = {}

    @property
    def bytes_per_sample(self) -> int:
        """Bytes one sample takes across the channels created so far."""
        return sum(channel[0].nbytes for channel in self._channels.values())

    def _rows(self) -> int:
        """Rows allocated per channel (all channels have the same), 0 before any sample."""
        return len(next(iter(self._channels.values()))) if self._channels else 0

    def _grow(self) -> None:
        rows = min(self.capacity, 2 * self.count)
        packed = self._packed
        for name, channel in self._channels.items():
            if name in packed:
                continue
            grown = np.zeros((rows, *channel.shape[1:]), dtype=channel.dtype)
            grown[: self.count] = channel[: self.count]
            self._channels[name] = grown
        if self._block is not None:
            block = np.zeros((rows, self._block.shape[1]))
            block[: self.count] = self._block[: self.count]
            self._set_block(block)

    def _set_block(self, block: np.ndarray) -> None:
        """Make ``block`` the packed channels' storage: each one a column view of it."""
        self._block = block
        for name, (columns, shape) in self._packed.items():
            view = block[:, columns]
            self._channels[name] = view[:, 0] if shape == () else view

    def pack(self, width: int, columns: Mapping[str, slice]) -> frozenset[str]:
        """Store the float channels named in ``columns`` as columns of a row of ``width``.

        Called after the first sample (the channels exist, in their order). Each float
        channel ``name`` of scalars or of rows (n,) with as many values as ``columns[name]``
        selects becomes the view ``block[:, columns[name]]`` (a scalar channel its one
        column; the columns may overlap: a channel may be a part of another's); a name
        without a channel, or whose shape or dtype does not fit, is left as it is. From then on
        :meth:`record` with ``row`` (a float array of ``width``) writes the packed channels
        by one copy of that row; a sample must then omit them.

        Returns:
            The names packed (the ones a sample must omit when it passes ``row``).

        Raises:
            InvalidParameterError: before the first sample, or when already packed.
        """
        if self.count != 1 or self._block is not None:
            raise InvalidParameterError(
                "log pack", f"after {self.count} samples", "a log of exactly its first sample"
            )
        packed: dict[str, tuple[slice, tuple[int, ...]]] = {}
        for name, where in columns.items():
            channel = self._channels.get(name)
            if channel is None or channel.dtype != np.dtype(float) or channel.ndim > 2:
                continue
            start, stop, step = where.indices(width)
            if step != 1 or stop - start != channel[0].size:
                continue
            packed[name] = (slice(start, stop), channel.shape[1:])
        block = np.zeros((self._rows(), width))
        for name, (where, _) in packed.items():
            block[0, where] = self._channels[name][0].reshape(-1)
        self._packed = packed
        self._set_block(block)
        return frozenset(packed)

    def record(self, values: Mapping[str, Any], row: np.ndarray | None = None) -> None:
        """Append one sample: a mapping channel name -> scalar or fixed-shape array.

        An array of its channel's row shape, or a Python or numpy scalar for a scalar
        channel, is written straight into the row; any other value (a list, a new channel, a
        wrong shape) goes through :meth:`_write`, which converts it, creates its channel or
        raises naming it. ``row``: after :meth:`pack`, the float row whose columns hold the
        packed channels' values (copied in one write; ``values`` omits those channels).
        """
        row_index = self.count
        if row_index >= self.capacity:
            return
        channels = self._channels
        if channels and row_index >= len(next(iter(channels.values()))):
            self._grow()
        if row is not None and self._block is not None:
            self._block[row_index] = row
        shapes = self._shapes
        for name, value in values.items():
            kind = type(value)
            shape = value.shape if kind is np.ndarray else () if kind in _SCALARS else None
            if shape is not None and shape == shapes.get(name):
                channels[name][row_index] = value
            else:
                self._write(name, value)
        self.count = row_index + 1

    def _write(self, name: str, value: Any) -> None:
        """Write one value into row ``count`` of its channel, creating it at its first sample.

        Raises:
            InvalidParameterError: the value's shape differs from the channel's first sample.
        """
        array = np.asarray(value)
        channel = self._channels.get(name)
        if channel is None:
            dtype = bool if array.dtype == bool else float
            rows = self._rows() or min(self.capacity, self.INITIAL_ROWS)
            channel = np.zeros((rows, *array.shape), dtype=dtype)
            self._channels[name] = channel
            self._shapes[name] = array.shape
        elif channel.shape[1:] != array.shape:
            raise InvalidParameterError(
                f"log channel '{name}'",
                array.shape,
                f"the shape of its first sample {channel.shape[1:]}",
            )
        channel[self.count] = array

    def arrays(self) -> dict[str, np.ndarray]:
        """The recorded samples of every channel (views trimmed to ``count``)."""
        return {name: channel[: self.count] for name, channel in self._channels.items()}


def atomic_write(path: Path, write: Any, suffix: str = ".tmp") -> None:
    """Write ``path`` through ``write(stream)`` into a temporary file, then rename it (0644)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    try:
        with os.fdopen(handle, "wb") as stream:
            write(stream)
        os.chmod(temporary, 0o644)  # mkstemp creates 0600; a run folder is meant to be shared
        os.replace(temporary, path)
    except BaseException:
        if os.path.exists(temporary):
            os.unlink(temporary)
        raise


def package_versions() -> dict[str, str | None]:
    """Versions of the packages a run depends on (hrsm's is :data:`hrsm.__version__`)."""
    from hrsm import __version__

    versions: dict[str, str | None] = {"hrsm": __version__}
    for package in ("pin", "coal", "numpy", "proxsuite"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return versions


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None if np.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Path):
        return str(value)
    return value


@dataclass
class RunRecord:
    """A run read back from its folder.

    Attributes:
        path: The run folder.
        log: Channel name -> array (first axis = sample).
        info: The contents of ``run.json``.
    """

    path: Path
    log: dict[str, np.ndarray]
    info: dict[str, Any]

    @staticmethod
    def save(
        path: str | os.PathLike[str], log: Mapping[str, np.ndarray], info: Mapping[str, Any]
    ) -> Path:
        """Write ``log.npz`` and ``run.json`` into ``path`` atomically; return the folder."""
        folder = Path(path)
        arrays = {name: np.ascontiguousarray(array) for name, array in log.items()}
        atomic_write(
            folder / LOG_FILE, lambda stream: np.savez_compressed(stream, **arrays), ".npz"
        )
        text = json.dumps(_jsonable(dict(info)), indent=2, sort_keys=True).encode("utf-8")
        atomic_write(folder / RUN_FILE, lambda stream: stream.write(text), ".json")
        return folder


def load_run(path: str | os.PathLike[str]) -> RunRecord:
    """Read a run folder written by the simulator.

    Raises:
        HrsmError: if the folder, ``log.npz`` or ``run.json`` is missing or unreadable.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise HrsmError(f"{folder} is a file, not a run folder (a folder with log.npz, run.json)")
    if not folder.is_dir():
        raise HrsmError(f"run folder {folder} does not exist")
    log_path, info_path = folder / LOG_FILE, folder / RUN_FILE
    for required in (log_path, info_path):
        if not required.exists():
            raise HrsmError(
                f"run folder {folder} has no {required.name}: not a finished or saved run"
            )
    log = _read_npz(log_path)
    try:
        info = json.loads(info_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:  # UnicodeDecodeError and JSONDecodeError too
        raise HrsmError(f"{info_path} is unreadable: {error}") from None
    if not isinstance(info, dict):
        raise HrsmError(f"{info_path} holds a JSON {type(info).__name__}: expected an object")
    return RunRecord(folder, log, info)


_ZIP_MAGIC = (b"PK\x03\x04", b"PK\x05\x06")  # a member, or an empty archive


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every array of an ``.npz`` archive, or an :class:`HrsmError` saying it is not one."""
    try:
        with path.open("rb") as stream:
            magic = stream.read(4)
    except OSError as error:
        raise HrsmError(f"{path} cannot be read ({error.strerror})") from None
    if magic not in _ZIP_MAGIC:
        raise HrsmError(f"{path} is not a valid .npz archive (no zip header)")
    try:
        with np.load(path, allow_pickle=False) as archive:
            return {name: archive[name] for name in archive.files}
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as error:
        raise HrsmError(
            f"{path} is not a valid .npz archive (truncated or corrupt: {error})"
        ) from None
