"""Live meshcat viewers on loopback: ``hrsm view DIR`` (a run's replay) and :class:`LiveView`.

Both use meshcat-python's own web server, :class:`meshcat.servers.zmqserver.ZMQWebSocketBridge`
(tornado serves the viewer page and a WebSocket; a ZMQ socket takes commands). Out of the box
it binds tornado with ``app.listen(port)``, i.e. on **every** interface. :class:`LoopbackBridge`
subclasses it so that

* the tornado application's ``listen`` binds the bridge's ``host`` only (127.0.0.1 unless an
  explicit host is given), and
* the ZMQ command socket always binds 127.0.0.1, whatever the web host,

keeping meshcat's port search (7000, 7001, ... for the web page; 6000, ... for ZMQ): the URL to
open is the one the bridge reports, never an assumed port.

* ``hrsm view DIR`` (:func:`serve`) runs the bridge in-process, preloads its scene tree with the
  replay (scene, then the animation), prints the URL and serves until Ctrl-C. The page plays
  the run in real time; Open Controls › Animations › default gives play, pause and a time
  slider.
* :class:`LiveView` (``hrsm run ... --view``) starts the bridge in a child process, sends the
  scene once, then at most ``frame_rate`` times per wall-clock second pushes the new
  placements only (no geometry), as one batch message per frame through a non-blocking ZMQ
  DEALER socket; while the server has not acknowledged earlier frames, new ones are dropped, so
  a slow server or browser never blocks the simulation. Measured cost: about 0.7 ms per frame
  in the simulating process (2 % of wall time at 30 frames/s). A browser on the same machine
  rendering WebGL in software (no GPU) still competes for the CPU.
"""

from __future__ import annotations

import argparse
import asyncio
import atexit
import contextlib
import ipaddress
import os
import select
import signal
import struct
import subprocess
import sys
import time
import webbrowser
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy.typing as npt
import tornado.httpserver
import tornado.ioloop
import tornado.web
import umsgpack
import zmq
from meshcat.servers.tree import find_node
from meshcat.servers.zmqserver import (
    VIEWER_HTML,
    VIEWER_ROOT,
    StaticFileHandlerNoCache,
    WebSocketHandler,
    ZMQWebSocketBridge,
)

from hrsm.errors import HrsmError, InvalidParameterError
from hrsm.model.world import World
from hrsm.viz.replay import DEFAULT_FRAME_RATE, load_replay
from hrsm.viz.scene import DEFAULT_FORCE_SCALE, Scene, SceneCommand, ScenePose

__all__ = [
    "BATCH_COMMAND",
    "DEFAULT_HOST",
    "LiveView",
    "LoopbackBridge",
    "ViewerError",
    "check_port",
    "exposure_warning",
    "main",
    "pack_batch",
    "serve",
    "unpack_batch",
]

#: Where viewers listen unless told otherwise.
DEFAULT_HOST = "127.0.0.1"
_ZMQ_HOST = "127.0.0.1"
_ANIMATION_NODE = "hrsm_animation"  # created last in the tree, so browsers get it last
#: ZMQ request carrying many meshcat commands in one frame (see :func:`pack_batch`).
BATCH_COMMAND = b"hrsm_batch"
_MAX_PENDING = 3  # frames sent but not yet acknowledged before the live view drops frames
_LENGTH = struct.Struct("<I")


class ViewerError(HrsmError):
    """A viewer server could not start (port in use, bridge process failed)."""


class _AddressedApplication(tornado.web.Application):
    """A tornado application whose ``listen`` binds one address (tornado's default: all)."""

    def __init__(self, address: str, handlers: list[Any]) -> None:
        super().__init__(handlers)
        self.address = address
        self.servers: list[tornado.httpserver.HTTPServer] = []

    def listen(  # type: ignore[override]
        self, port: int, address: str | None = None, **kwargs: Any
    ) -> tornado.httpserver.HTTPServer:
        server = super().listen(
            port, address=self.address if address is None else address, **kwargs
        )
        self.servers.append(server)
        return server


def _loopback_zmq_url(url: str) -> str:
    """``tcp://HOST:PORT`` -> ``tcp://127.0.0.1:PORT``."""
    scheme, _, rest = url.partition("://")
    _host, _, port = rest.rpartition(":")
    return f"{scheme}://{_ZMQ_HOST}:{port}"


def pack_batch(commands: Iterable[SceneCommand]) -> bytes:
    """Commands as one ZMQ frame: (type, path, data) triples, each part length-prefixed."""
    parts = []
    for command in commands:
        for part in (command.type.encode(), command.path.encode(), command.data):
            parts += [_LENGTH.pack(len(part)), part]
    return b"".join(parts)


def unpack_batch(payload: bytes) -> list[SceneCommand]:
    """Inverse of :func:`pack_batch`."""
    parts, offset = [], 0
    view = memoryview(payload)
    while offset < len(payload):
        (size,) = _LENGTH.unpack_from(view, offset)
        offset += _LENGTH.size
        parts.append(bytes(view[offset : offset + size]))
        offset += size
    if len(parts) % 3:
        raise InvalidParameterError("batch", f"{len(parts)} parts", "a multiple of 3")
    return [
        SceneCommand(parts[i].decode(), parts[i + 1].decode(), parts[i + 2])
        for i in range(0, len(parts), 3)
    ]


class LoopbackBridge(ZMQWebSocketBridge):
    """meshcat's ZMQ/WebSocket bridge, listening on ``host`` only (ZMQ on 127.0.0.1).

    Args:
        host: Address of the web page and WebSocket: ``127.0.0.1`` by default; ``::1``,
            ``localhost`` or an explicit interface address when asked for.
        port: Web port; None searches from 7000 upwards as meshcat does.

    Attributes:
        web_url: The URL to open (with the port actually bound).
        zmq_url: Where the command socket listens.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int | None = None) -> None:
        port = check_port(port)
        try:
            super().__init__(host=host, port=port)
        except OSError as error:
            raise ViewerError(f"cannot listen on {host} port {port}: {error}") from None
        self.fileserver_port = self._bound_port()  # the real one, for port 0
        shown = f"[{host}]" if ":" in host else host  # an IPv6 literal
        self.web_url = f"http://{shown}:{self.fileserver_port}/static/"

    def _bound_port(self) -> int:
        """The web port the server actually listens on (the OS picks one for port 0)."""
        app = self.app
        if isinstance(app, _AddressedApplication) and app.servers:
            sockets = getattr(app.servers[-1], "_sockets", {})  # tornado's TCPServer
            for sock in sockets.values():
                return int(sock.getsockname()[1])
        return int(self.fileserver_port)

    def make_app(self) -> tornado.web.Application:
        """The same routes as meshcat's, on an application bound to ``self.host``."""
        return _AddressedApplication(
            self.host,
            [
                (
                    r"/static/(.*)",
                    StaticFileHandlerNoCache,
                    {"path": VIEWER_ROOT, "default_filename": VIEWER_HTML},
                ),
                (r"/", WebSocketHandler, {"bridge": self}),
            ],
        )

    def setup_zmq(self, url: str) -> Any:
        """Bind the command socket on 127.0.0.1, whatever the web host."""
        return super().setup_zmq(_loopback_zmq_url(url))

    def handle_zmq(self, frames: list[bytes]) -> None:
        """Handle a command: meshcat's, or :data:`BATCH_COMMAND` (many commands, one reply)."""
        if frames and frames[0] == BATCH_COMMAND and len(frames) == 2:
            for command in unpack_batch(frames[1]):
                self.forward_to_websockets([command.type, command.path, command.data])
                self._store(command)
            self.zmq_socket.send(b"ok")
            return
        super().handle_zmq(frames)

    def _store(self, command: SceneCommand) -> None:
        """Keep a command in the scene tree, which newly connected browsers receive."""
        node = find_node(self.tree, [p for p in command.path.split("/") if p])
        if command.type == "set_object":
            node.object = command.data
            node.properties = []
        elif command.type == "set_transform":
            node.transform = command.data
        elif command.type == "set_property":
            # keep the latest value of each property (meshcat's own bridge keeps them all)
            key = umsgpack.unpackb(command.data)["property"]
            node.properties = [
                data for data in node.properties if umsgpack.unpackb(data)["property"] != key
            ]
            node.properties.append(command.data)
        elif command.type == "set_animation":
            find_node(self.tree, [_ANIMATION_NODE]).animation = command.data
        else:
            raise InvalidParameterError("command.type", command.type, "a meshcat command")

    def load(self, commands: Iterable[SceneCommand]) -> None:
        """Store commands in the scene tree, as if sent before any browser connected.

        An animation is kept on a node created after all others: browsers receive the tree
        in creation order, so the animation comes after the nodes it animates.
        """
        commands = list(commands)
        for command in commands:
            if command.type != "set_animation":
                self._store(command)
        for command in commands:
            if command.type == "set_animation":
                self._store(command)

    def close(self) -> None:
        """Stop listening and close every connection."""
        app = self.app
        if isinstance(app, _AddressedApplication):
            for server in app.servers:
                server.stop()
        for websocket in list(self.websocket_pool):
            websocket.close()
        self.zmq_stream.close(linger=0)


#: Web ports a viewer accepts; 0 asks the OS for any free one.
MAX_PORT = 65535


def check_port(port: object) -> int | None:
    """Return ``port`` if it is None, 0 (any free port) or 1-65535, else raise.

    Raises:
        InvalidParameterError: naming the port (tornado would wrap 99999 to 34463).
    """
    if port is None:
        return None
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= MAX_PORT:
        raise InvalidParameterError(
            "port", port, f"an integer in 1-{MAX_PORT}, or 0 for any free port"
        )
    return port


def exposure_warning(host: str) -> str | None:
    """A warning line when ``host`` is not a loopback address, else None."""
    if host == "localhost":
        return None
    try:
        if ipaddress.ip_address(host.strip("[]")).is_loopback:
            return None
    except ValueError:  # a host name: may resolve to any interface
        pass
    return (
        f"warning: listening on {host}: the viewer is reachable from other machines on the "
        f"network (--host {DEFAULT_HOST} keeps it on this machine)"
    )


def _fresh_event_loop() -> asyncio.AbstractEventLoop:
    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    return loop


def _stop_on_sigterm(loop: asyncio.AbstractEventLoop) -> None:
    """SIGTERM stops the loop like Ctrl-C (only possible in the main thread)."""
    with contextlib.suppress(ValueError, RuntimeError, NotImplementedError):
        loop.add_signal_handler(signal.SIGTERM, loop.stop)


def serve(
    run_dir: str | os.PathLike[str],
    host: str = DEFAULT_HOST,
    port: int | None = None,
    open_browser: bool = True,
    frame_rate: float = DEFAULT_FRAME_RATE,
    force_scale: float | None = None,
    echo: Callable[[str], None] = print,
) -> None:
    """Serve a run's replay until Ctrl-C (or SIGTERM): ``hrsm view DIR``.

    Args:
        run_dir: The run folder.
        host: Address to listen on (loopback unless given).
        port: Web port; None for the first free one from 7000.
        open_browser: Open the page in the default browser.
        frame_rate: Frames per simulated second.
        force_scale: Arrow length per newton [m/N]; automatic when None.
        echo: Where the URL and status lines go.

    Raises:
        HrsmError: if the run folder has no log or cannot be replayed.
        ViewerError: if the port cannot be bound.
    """
    port = check_port(port)
    replay = load_replay(run_dir, frame_rate=frame_rate, force_scale=force_scale)
    warning = exposure_warning(host)
    if warning is not None:
        echo(warning)
    loop = _fresh_event_loop()
    bridge = LoopbackBridge(host, port)
    try:
        bridge.load(replay.commands())
        _stop_on_sigterm(loop)
        with contextlib.suppress(KeyboardInterrupt):
            echo(
                f"hrsm view: {Path(run_dir)} ({replay.duration:.2f} s simulated, "
                f"{replay.frames.n_frames} frames)"
            )
            echo(f"open {bridge.web_url}  (Ctrl-C to stop)")
            if open_browser:
                webbrowser.open(bridge.web_url, new=2)
            bridge.run()
    finally:
        bridge.close()
        loop.close()
    echo("hrsm view: stopped")


def _run_bridge(host: str, port: int | None) -> None:
    """The child process of a :class:`LiveView`: serve until the parent goes away."""
    loop = _fresh_event_loop()
    bridge = LoopbackBridge(host, port)
    parent = os.getppid()

    def watch_parent() -> None:
        if os.getppid() != parent:
            loop.stop()

    tornado.ioloop.PeriodicCallback(watch_parent, 500).start()
    _stop_on_sigterm(loop)
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    try:
        bridge.run()
    except KeyboardInterrupt:
        pass
    finally:
        bridge.close()
        loop.close()


class LiveView:
    """A live meshcat view of a running simulation.

    The simulator calls :meth:`update` as often as it likes (every physics step is fine):
    frames are throttled to ``frame_rate`` per wall-clock second; a frame computes the
    placements (forward kinematics on the view's own Pinocchio data) and sends transforms,
    plus visibility and colour changes. Geometry is sent once, at construction.

    Args:
        world: The simulated world.
        host: Address of the web page (loopback unless given).
        port: Web port; None for the first free one from 7000.
        open_browser: Open the page in the default browser.
        frame_rate: Frames per wall-clock second, > 0.
        force_scale: Arrow length per newton [m/N].
        timeout: How long to wait for the server process to start [s].
        echo: Where the URL line goes (None: silent).
        q0: World configuration to frame with the camera and show first; the world's
            initial configuration when None.

    Attributes:
        url: The page to open.
        frames_sent: Frames pushed so far.
        frames_dropped: Frames not sent because the server had not yet taken the previous ones.
        busy_time: Wall time spent in :meth:`update` so far [s] (the view's cost).
    """

    def __init__(
        self,
        world: World,
        *,
        host: str = DEFAULT_HOST,
        port: int | None = None,
        open_browser: bool = False,
        frame_rate: float = 30.0,
        force_scale: float = DEFAULT_FORCE_SCALE,
        timeout: float = 30.0,
        echo: Callable[[str], None] | None = print,
        q0: npt.ArrayLike | None = None,
    ) -> None:
        frame_rate = float(frame_rate)
        if not frame_rate > 0.0:
            raise InvalidParameterError("frame_rate", frame_rate, "a rate > 0 [frames/s]")
        self.scene = Scene(world, force_scale=force_scale, bounds_q=q0)
        self._period = 1.0 / frame_rate
        first = None if q0 is None else self.scene.pose(q0)
        setup = self.scene.setup_commands(first)
        self._pending = 0
        self.frames_sent = 0
        self.frames_dropped = 0
        self.busy_time = 0.0
        self.last_time: float | None = None
        self._next = 0.0
        self._previous: ScenePose | None = None
        self._process, zmq_url, self.url = _start_bridge(host, port, timeout)
        self._socket = zmq.Context.instance().socket(zmq.DEALER)
        self._socket.setsockopt(zmq.LINGER, 0)
        self._socket.connect(zmq_url)
        atexit.register(self.close)
        try:
            self._send(setup)
            self._wait_replies(timeout)
        except BaseException:
            self.close()
            raise
        if echo is not None:
            echo(f"live view: open {self.url}")
        if open_browser:
            webbrowser.open(self.url, new=2)

    # ------------------------------------------------------------------ transport
    def _send(self, commands: Sequence[SceneCommand]) -> bool:
        """Send one batch unless the server is still busy with earlier ones."""
        self._drain()
        if self._pending >= _MAX_PENDING:
            return False
        try:
            self._socket.send_multipart([b"", BATCH_COMMAND, pack_batch(commands)], zmq.NOBLOCK)
        except zmq.Again:
            return False
        self._pending += 1
        return True

    def _drain(self) -> None:
        while self._pending:
            try:
                self._socket.recv_multipart(zmq.NOBLOCK)
            except zmq.Again:
                return
            self._pending -= 1

    def _wait_replies(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while self._pending:
            if self._socket.poll(max(1, int(1000 * (deadline - time.monotonic())))) == 0:
                raise ViewerError(f"the viewer server did not answer within {timeout:g} s")
            self._drain()

    # ------------------------------------------------------------------ frames
    def update(self, t: float, q: npt.ArrayLike, contacts: Any = None) -> bool:
        """Show the state at simulated time ``t`` if a frame is due.

        Args:
            t: Simulated time [s].
            q: World configuration, shape (world.nq,).
            contacts: None, a :class:`~hrsm.viz.scene.ContactFrame`, or a mapping/object with
                ``link_in_contact`` (n_links,) and optionally ``link_contact_point`` and
                ``link_contact_force`` (n_links, 3), world frame [m], [N].

        Returns:
            Whether a frame was pushed.
        """
        start = time.perf_counter()
        if start < self._next:
            return False
        self._next = start + self._period
        pose = self.scene.pose(q, contacts)
        if self._send(self.scene.pose_commands(pose, self._previous)):
            self._previous = pose
            self.frames_sent += 1
        else:
            self._previous = None  # resend visibility and colours with the next frame
            self.frames_dropped += 1
        self.last_time = float(t)
        self.busy_time += time.perf_counter() - start
        return True

    def hold(self) -> None:
        """Keep serving the last frame until Ctrl-C (e.g. after the run ended)."""
        try:
            while self._process.poll() is None:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass

    def close(self) -> None:
        """Stop the server process (the browser keeps showing the last frame)."""
        if not self._socket.closed:
            self._socket.close(linger=0)
        if self._process.poll() is None:
            self._process.terminate()
            try:
                self._process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self._process.kill()
                self._process.wait()
        for stream in (self._process.stdout, self._process.stderr):
            if stream is not None:
                stream.close()
        atexit.unregister(self.close)

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def _start_bridge(
    host: str, port: int | None, timeout: float
) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start ``python -m hrsm.viz.server --bridge``; return it, its ZMQ URL and web URL."""
    command = [sys.executable, "-u", "-m", "hrsm.viz.server", "--bridge", "--host", host]
    if port is not None:
        command += ["--port", str(port)]
    # unbuffered, so that select() sees every line not yet read
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, bufsize=0)
    stdout = process.stdout
    if stdout is None:  # pragma: no cover - stdout=PIPE always gives a pipe
        raise ViewerError("no pipe to the viewer server")
    urls: dict[str, str] = {}
    deadline = time.monotonic() + timeout
    while len(urls) < 2:
        remaining = deadline - time.monotonic()
        ready, _, _ = select.select([stdout], [], [], max(remaining, 0.0))
        if not ready:
            process.kill()
            process.wait()
            raise ViewerError(f"the viewer server did not start within {timeout:g} s")
        line = stdout.readline().decode("utf-8", "replace").strip()
        if not line and process.poll() is not None:
            error = process.stderr.read().decode("utf-8", "replace") if process.stderr else ""
            last = error.strip().splitlines()[-1:] or ["no output"]
            raise ViewerError(f"the viewer server exited with code {process.returncode}: {last[0]}")
        key, _, value = line.partition("=")
        if key in ("zmq_url", "web_url"):
            urls[key] = value
    return process, urls["zmq_url"], urls["web_url"]


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m hrsm.viz.server",
        description="Replay a run folder in meshcat, in real time, with a time slider.",
    )
    parser.add_argument("run_dir", nargs="?", type=Path, help="run folder (log.npz + run.json)")
    parser.add_argument("--no-browser", action="store_true", help="do not open a browser")
    parser.add_argument("--port", type=int, default=None, help="web port (default: 7000 or next)")
    parser.add_argument(
        "--host", default=DEFAULT_HOST, help=f"address to listen on (default: {DEFAULT_HOST})"
    )
    parser.add_argument(
        "--frame-rate", type=float, default=DEFAULT_FRAME_RATE, help="frames per simulated second"
    )
    parser.add_argument("--bridge", action="store_true", help=argparse.SUPPRESS)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m hrsm.viz.server DIR [--no-browser] [--port P] [--host H]``; exit code."""
    args = _parser().parse_args(argv)
    try:
        if args.bridge:
            _run_bridge(args.host, args.port)
            return 0
        if args.run_dir is None:
            _parser().error("the run folder is required")
        serve(
            args.run_dir,
            host=args.host,
            port=args.port,
            open_browser=not args.no_browser,
            frame_rate=args.frame_rate,
            echo=lambda line: print(line, flush=True),
        )
    except HrsmError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:  # before the server was up
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())
