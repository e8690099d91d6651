"""Visualisation in meshcat: the scene of a world, run replays (offline HTML and served), live view.

``LiveView``, ``LoopbackBridge``, ``ViewerError`` and ``serve`` live in
:mod:`hrsm.viz.server`, imported on first use, so that ``python -m hrsm.viz.server`` does not
import its own module twice.
"""

import warnings
from typing import Any

with warnings.catch_warnings():  # meshcat 0.3.2 imports pyzmq's deprecated zmq.eventloop.ioloop
    warnings.filterwarnings("ignore", "zmq.eventloop.ioloop is deprecated", DeprecationWarning)
    import meshcat  # noqa: F401

from hrsm.viz.html import REPLAY_FILE, replay_html, write_replay_html
from hrsm.viz.replay import DEFAULT_FRAME_RATE, Replay, ReplayError, ReplayFrames, load_replay
from hrsm.viz.scene import ContactFrame, Scene, SceneCommand, ScenePose

__all__ = [
    "DEFAULT_FRAME_RATE",
    "REPLAY_FILE",
    "ContactFrame",
    "LiveView",
    "LoopbackBridge",
    "Replay",
    "ReplayError",
    "ReplayFrames",
    "Scene",
    "SceneCommand",
    "ScenePose",
    "ViewerError",
    "load_replay",
    "replay_html",
    "serve",
    "write_replay_html",
]

_SERVER_NAMES = ("LiveView", "LoopbackBridge", "ViewerError", "serve")


def __getattr__(name: str) -> Any:
    """The names of :mod:`hrsm.viz.server`, imported on first use."""
    if name in _SERVER_NAMES:
        from hrsm.viz import server

        return getattr(server, name)
    raise AttributeError(f"module 'hrsm.viz' has no attribute '{name}'")
