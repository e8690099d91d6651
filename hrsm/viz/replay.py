"""Frames of a saved run: the world rebuilt from ``run.json``, poses from ``log.npz``.

A run folder (see :mod:`hrsm.sim.log`) is turned into a :class:`Replay`: the
:class:`~hrsm.viz.scene.Scene` of its world and :class:`ReplayFrames`, the in-memory record of
what every frame shows (placement of each moving node, which force arrows are visible, each
link's colour). Frames are log samples picked at ``frame_rate`` (default 30 per simulated
second), so a long, finely logged run stays a reasonable size.

Log channels read: ``time`` (T,) [s] and ``q`` (T, nq) (required); ``link_in_contact``
(T, n_links), ``link_contact_point`` (T, n_links, 3) [m] and ``link_contact_force``
(T, n_links, 3) [N], world frame (optional: without them the arm is drawn without contacts;
without points and forces, contact only recolours links).

The replay animation is one meshcat ``set_animation`` command whose keyframe times and values
are float32 arrays (msgpack extension 0x17, decoded by the viewer as ``Float32Array``); time
is simulated time, so the viewer plays it in real time and its time slider scrubs it.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import umsgpack

from hrsm.errors import HrsmError, InvalidParameterError
from hrsm.model.serialize import world_from_run_info
from hrsm.model.world import World
from hrsm.sim.log import RunRecord, load_run
from hrsm.viz.scene import (
    DEFAULT_FORCE_SCALE,
    LINK_COLOR,
    ContactFrame,
    Scene,
    SceneCommand,
    ScenePose,
)

__all__ = [
    "DEFAULT_FRAME_RATE",
    "LONGEST_ARROW",
    "Replay",
    "ReplayError",
    "ReplayFrames",
    "load_replay",
    "select_samples",
    "world_from_info",
]

#: Frames per simulated second of a replay.
DEFAULT_FRAME_RATE = 30.0
#: Length of the largest force's arrow when the force scale is automatic [m].
LONGEST_ARROW = 0.6
_FLOAT32_ARRAY = 0x17  # meshcat's msgpack extension code for Float32Array
_INTERPOLATE_DISCRETE = 2300  # THREE.InterpolateDiscrete


class ReplayError(HrsmError):
    """A run folder cannot be replayed: ``run.json`` or ``log.npz`` lacks what it needs.

    Args:
        folder: The run folder.
        problem: What is missing or malformed, naming the key or channel and its value.
    """

    def __init__(self, folder: str | os.PathLike[str], problem: str) -> None:
        self.folder = Path(folder)
        self.problem = problem
        super().__init__(f"run folder {self.folder}: {problem}")


def world_from_info(info: dict[str, Any], folder: str | os.PathLike[str] = "<run>") -> World:
    """Rebuild the simulated world from a run's ``run.json`` contents.

    Args:
        info: The ``run.json`` mapping (keys ``arm``, ``base_motion``, ``obstacles``,
            ``free_object``).
        folder: For error messages.

    Raises:
        ReplayError: if a key is missing or has the wrong structure.
        InvalidParameterError: if a recorded parameter is out of range.
    """
    try:
        return world_from_run_info(info)
    except KeyError as error:
        raise ReplayError(folder, f"run.json has no key {error}; not written by hrsm") from None
    except (TypeError, AttributeError) as error:
        raise ReplayError(folder, f"run.json has an unexpected structure: {error}") from None


def select_samples(time: npt.ArrayLike, frame_rate: float) -> np.ndarray:
    """Indices of the log samples nearest to a regular ``frame_rate`` grid (first and last kept).

    Args:
        time: Log sample times [s], shape (T,), non-decreasing.
        frame_rate: Frames per simulated second, > 0.

    Returns:
        Increasing, unique sample indices, shape (F,).
    """
    frame_rate = float(frame_rate)
    if not math.isfinite(frame_rate) or frame_rate <= 0.0:
        raise InvalidParameterError("frame_rate", frame_rate, "a finite rate > 0 [frames/s]")
    time = np.asarray(time, dtype=float).reshape(-1)
    if time.size == 0:
        return np.zeros(0, dtype=int)
    start, end = float(time[0]), float(time[-1])
    if time.size == 1:
        return np.zeros(1, dtype=int)
    grid = start + np.arange(math.floor((end - start) * frame_rate + 1e-9) + 1) / frame_rate
    right = np.clip(np.searchsorted(time, grid), 1, time.size - 1)
    left = right - 1
    nearest = np.where(np.abs(time[left] - grid) <= np.abs(time[right] - grid), left, right)
    return np.unique(np.concatenate([nearest, [0, time.size - 1]]))


@dataclass
class ReplayFrames:
    """What each replay frame shows (the record the viewer's animation is made from).

    Attributes:
        times: Simulated time of each frame [s], shape (F,).
        samples: Log sample index of each frame, shape (F,).
        transforms: Scene path -> placement in the world frame per frame, shape (F, 4, 4).
            Arrows keep their last shown placement while hidden.
        visible: Arrow path -> shown per frame, shape (F,), bool.
        colors: Link mesh path -> RGB per frame, shape (F, 3).
        active_contacts: Number of links in contact per frame, shape (F,).
        force_scale: Arrow length per newton [m/N].
    """

    times: np.ndarray
    samples: np.ndarray
    transforms: dict[str, np.ndarray]
    visible: dict[str, np.ndarray]
    colors: dict[str, np.ndarray]
    active_contacts: np.ndarray
    force_scale: float

    @property
    def n_frames(self) -> int:
        """Number of frames F."""
        return int(self.times.size)

    def shown_arrows(self, frame: int) -> list[str]:
        """The arrow paths visible in frame ``frame``."""
        return sorted(path for path, shown in self.visible.items() if shown[frame])

    def pose(self, frame: int) -> ScenePose:
        """Frame ``frame`` as a :class:`ScenePose`."""
        return ScenePose(
            transforms={path: m[frame] for path, m in self.transforms.items()},
            visible={path: bool(v[frame]) for path, v in self.visible.items()},
            colors={path: tuple(float(c) for c in v[frame]) for path, v in self.colors.items()},
        )


@dataclass
class Replay:
    """A run ready to be shown.

    Attributes:
        record: The run as loaded from its folder.
        world: Its world, rebuilt from ``run.json``.
        scene: The meshcat scene of that world.
        frames: The frames.
        frame_rate: Frames per simulated second asked for.
    """

    record: RunRecord
    world: World
    scene: Scene
    frames: ReplayFrames
    frame_rate: float

    @property
    def duration(self) -> float:
        """Simulated time covered by the frames [s]."""
        times = self.frames.times
        return float(times[-1] - times[0]) if times.size else 0.0

    def setup_commands(self) -> list[SceneCommand]:
        """The scene, showing the first frame."""
        return self.scene.setup_commands(self.frames.pose(0))

    def animation_command(self, play: bool = True) -> SceneCommand:
        """The whole run as one meshcat ``set_animation`` command (simulated time, seconds)."""
        return SceneCommand.from_lowered(_animation(self.scene, self.frames, play))

    def commands(self, play: bool = True) -> list[SceneCommand]:
        """Setup commands, then the animation (last, so that every animated node exists)."""
        return [*self.setup_commands(), self.animation_command(play)]


def _required(record: RunRecord, name: str, shape: tuple[int | None, ...]) -> np.ndarray:
    array = _channel(record, name, shape)
    if array is None:
        channels = ", ".join(sorted(record.log)) or "none"
        raise ReplayError(record.path, f"log.npz has no '{name}' channel (found: {channels})")
    return array


def _channel(record: RunRecord, name: str, shape: tuple[int | None, ...]) -> np.ndarray | None:
    array = record.log.get(name)
    if array is None:
        return None
    if array.ndim != len(shape) or any(
        want is not None and have != want for have, want in zip(array.shape, shape, strict=True)
    ):
        expected = "(" + ", ".join("T" if s is None else str(s) for s in shape) + ")"
        raise ReplayError(
            record.path, f"log channel '{name}' has shape {array.shape}, expected {expected}"
        )
    return array


def load_replay(
    path: str | os.PathLike[str],
    frame_rate: float = DEFAULT_FRAME_RATE,
    force_scale: float | None = None,
) -> Replay:
    """Load a run folder and compute its frames.

    Args:
        path: The run folder (``log.npz`` + ``run.json``).
        frame_rate: Frames per simulated second, > 0 (log samples are picked, not interpolated).
        force_scale: Arrow length per newton [m/N]; None makes the largest force's arrow
            :data:`LONGEST_ARROW` long.

    Raises:
        HrsmError: if the folder, its log or its ``run.json`` is missing or unreadable
            (from :func:`hrsm.sim.load_run`).
        ReplayError: if a required channel or key is missing or malformed.
    """
    record = load_run(path)
    world = world_from_info(record.info, record.path)
    n, nq = world.n_links, world.nq
    time = _required(record, "time", (None,))
    q = _required(record, "q", (None, nq))
    if time.shape[0] != q.shape[0] or time.shape[0] == 0:
        raise ReplayError(
            record.path,
            f"'time' has {time.shape[0]} samples and 'q' {q.shape[0]}: expected as many, >= 1",
        )
    flags = _channel(record, "link_in_contact", (time.size, n))
    points = _channel(record, "link_contact_point", (time.size, n, 3))
    forces = _channel(record, "link_contact_force", (time.size, n, 3))
    if flags is None and forces is not None:
        flags = np.linalg.norm(forces, axis=2) > 0.0
    if (points is None) != (forces is None):
        points = forces = None  # an arrow needs both
    samples = select_samples(time, frame_rate)
    if force_scale is None:
        force_scale = DEFAULT_FORCE_SCALE
        if forces is not None and flags is not None:
            active = np.linalg.norm(forces[samples], axis=2)[flags[samples].astype(bool)]
            if active.size and float(active.max()) > 0.0:
                force_scale = LONGEST_ARROW / float(active.max())
    scene = Scene(
        world, force_scale=force_scale, bounds_q=q[samples[:: max(1, samples.size // 40)]]
    )
    frames = _frames(scene, time, q, flags, points, forces, samples)
    return Replay(record, world, scene, frames, float(frame_rate))


def _frames(
    scene: Scene,
    time: np.ndarray,
    q: np.ndarray,
    flags: np.ndarray | None,
    points: np.ndarray | None,
    forces: np.ndarray | None,
    samples: np.ndarray,
) -> ReplayFrames:
    poses = []
    for sample in samples:
        contacts = None
        if flags is not None:
            contacts = ContactFrame(
                flags[sample].astype(bool),
                None if points is None else points[sample],
                None if forces is None else forces[sample],
            )
        poses.append(scene.pose(q[sample], contacts))
    n_frames = len(poses)
    paths = list(dict.fromkeys(path for pose in poses for path in pose.transforms))
    transforms = {}
    for path in paths:
        stack = np.full((n_frames, 4, 4), np.nan)
        for index, pose in enumerate(poses):
            matrix = pose.transforms.get(path)
            if matrix is not None:
                stack[index] = matrix
        transforms[path] = _fill(stack)
    visible = {
        path: np.array([pose.visible[path] for pose in poses], dtype=bool)
        for path in scene.arrow_paths
    }
    colors = {
        path: np.array([pose.colors[path] for pose in poses], dtype=float)
        for path in scene.link_mesh_paths
    }
    active = np.zeros(n_frames, dtype=int)
    if flags is not None:
        active = flags[samples].astype(bool).sum(axis=1)
    return ReplayFrames(
        time[samples].astype(float),
        samples,
        transforms,
        visible,
        colors,
        active,
        scene.force_scale,
    )


def _fill(stack: np.ndarray) -> np.ndarray:
    """Fill frames without a value (hidden arrows) from the previous frame, else the next."""
    known = ~np.isnan(stack[:, 0, 0])
    if known.all():
        return stack
    if not known.any():
        return np.broadcast_to(np.eye(4), stack.shape).copy()
    index = np.where(known, np.arange(known.size), -1)
    index = np.maximum.accumulate(index)
    first = int(np.argmax(known))
    index[index < 0] = first
    return stack[index]


# ---------------------------------------------------------------------- animation lowering
def _float32(values: np.ndarray) -> umsgpack.Ext:
    return umsgpack.Ext(_FLOAT32_ARRAY, np.ascontiguousarray(values, dtype="<f4").tobytes())


def _quaternions(rotations: np.ndarray) -> np.ndarray:
    """[x, y, z, w] quaternions of rotation matrices (F, 3, 3), sign-continuous over frames."""
    R = rotations
    trace = R[:, 0, 0] + R[:, 1, 1] + R[:, 2, 2]
    candidates = np.stack(
        [
            np.stack(
                [
                    R[:, 2, 1] - R[:, 1, 2],
                    R[:, 0, 2] - R[:, 2, 0],
                    R[:, 1, 0] - R[:, 0, 1],
                    1 + trace,
                ],
                1,
            ),
            np.stack(
                [
                    1 + R[:, 0, 0] - R[:, 1, 1] - R[:, 2, 2],
                    R[:, 0, 1] + R[:, 1, 0],
                    R[:, 0, 2] + R[:, 2, 0],
                    R[:, 2, 1] - R[:, 1, 2],
                ],
                1,
            ),
            np.stack(
                [
                    R[:, 0, 1] + R[:, 1, 0],
                    1 - R[:, 0, 0] + R[:, 1, 1] - R[:, 2, 2],
                    R[:, 1, 2] + R[:, 2, 1],
                    R[:, 0, 2] - R[:, 2, 0],
                ],
                1,
            ),
            np.stack(
                [
                    R[:, 0, 2] + R[:, 2, 0],
                    R[:, 1, 2] + R[:, 2, 1],
                    1 - R[:, 0, 0] - R[:, 1, 1] + R[:, 2, 2],
                    R[:, 1, 0] - R[:, 0, 1],
                ],
                1,
            ),
        ],
        axis=1,
    )  # (F, 4 candidates, 4): each is 4 q_k times the quaternion, best when its q_k is largest
    norms = np.linalg.norm(candidates, axis=2)
    best = np.argmax(norms, axis=1)
    frames = np.arange(R.shape[0])
    quaternion = candidates[frames, best] / norms[frames, best][:, None]
    # q and -q are the same rotation: flip signs so that consecutive quaternions agree
    agree = np.sign(np.sum(quaternion[1:] * quaternion[:-1], axis=1))
    agree[agree == 0.0] = 1.0
    return quaternion * np.concatenate([[1.0], np.cumprod(agree)])[:, None]


def _constant(values: np.ndarray) -> bool:
    return bool(np.all(np.abs(values - values[:1]) <= 1e-7))


def _animation(scene: Scene, frames: ReplayFrames, play: bool) -> dict[str, Any]:
    times = frames.times - frames.times[0]
    clips: dict[str, list[dict[str, Any]]] = {}

    def track(path: str, entry: dict[str, Any]) -> None:
        clips.setdefault(scene.absolute(path), []).append(entry)

    def changes(values: np.ndarray) -> np.ndarray:
        flat = values.reshape(values.shape[0], -1)
        moved = np.any(flat[1:] != flat[:-1], axis=1)
        return np.concatenate([[0], 1 + np.flatnonzero(moved)])

    for path, matrices in frames.transforms.items():
        scale = np.linalg.norm(matrices[:, :3, :3], axis=1)
        position = matrices[:, :3, 3]
        quaternion = _quaternions(matrices[:, :3, :3] / scale[:, None, :])
        for name, kind, values in (
            (".position", "vector3", position),
            (".quaternion", "quaternion", quaternion),
            (".scale", "vector3", scale),
        ):
            if not _constant(values):
                track(
                    path,
                    {
                        "name": name,
                        "type": kind,
                        "times": _float32(times),
                        "values": _float32(values),
                    },
                )
    for path, shown in frames.visible.items():
        if shown.any():
            keys = changes(shown)
            values = [bool(v) for v in shown[keys]]
            track(
                path,
                {
                    "name": ".visible",
                    "type": "boolean",
                    "times": _float32(times[keys]),
                    "values": values,
                },
            )
    for path, colors in frames.colors.items():
        if not (_constant(colors) and np.allclose(colors[0], LINK_COLOR)):
            keys = changes(colors)
            track(
                path,
                {
                    "name": ".material.color",
                    "type": "color",
                    "times": _float32(times[keys]),
                    "values": _float32(colors[keys]),
                    "interpolation": _INTERPOLATE_DISCRETE,
                },
            )
    # the root holds still over the whole run, so the clip always lasts the whole run
    offset = -np.asarray(scene.center, dtype=float)
    track(
        "",
        {
            "name": ".position",
            "type": "vector3",
            "times": _float32(np.array([0.0, times[-1]])),
            "values": _float32(np.stack([offset, offset])),
        },
    )
    animations = [
        {"path": path, "clip": {"fps": 1.0, "name": "default", "tracks": tracks}}
        for path, tracks in clips.items()
    ]
    return {
        "type": "set_animation",
        "path": "",
        "animations": animations,
        "options": {"play": bool(play), "repetitions": 1},
    }
