"""The servers behind ``hrsm view`` and the live view: loopback only, render, stop, cost."""

from __future__ import annotations

import ipaddress
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from test_viz_html import VISIBLE_ARROWS, colour_pixels, is_local, render
from test_viz_runs import WRAP_LINKS, make_wrapped_run

from hrsm.sim import load_run
from hrsm.viz import LiveView, LoopbackBridge, ViewerError, load_replay
from hrsm.viz.replay import world_from_info
from hrsm.viz.scene import ContactFrame

_STATE_LISTEN = "0A"


def listening_addresses(
    pid: int,
) -> list[tuple[ipaddress.IPv4Address | ipaddress.IPv6Address, int]]:
    """(address, port) of every TCP socket process ``pid`` listens on, from /proc."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[len("socket:[") : -1])
    found = []
    for table in ("tcp", "tcp6"):
        path = Path(f"/proc/{pid}/net/{table}")
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state != _STATE_LISTEN or inode not in inodes:
                continue
            address, port = local.split(":")
            raw = bytes.fromhex(address)
            # the kernel prints each 32-bit word in host (little-endian) order
            words = b"".join(raw[i : i + 4][::-1] for i in range(0, len(raw), 4))
            found.append((ipaddress.ip_address(words), int(port, 16)))
    return found


def walk(node: dict) -> Iterator[dict]:
    """The nodes of a meshcat bridge's scene tree, in the order browsers receive them."""
    yield node
    for child in node.values():
        yield from walk(child)


def is_loopback(address: ipaddress.IPv4Address | ipaddress.IPv6Address) -> bool:
    mapped = getattr(address, "ipv4_mapped", None)
    return address.is_loopback or (mapped is not None and mapped.is_loopback)


def _default_sigint() -> None:
    """Give the viewer a terminal's Ctrl-C.

    A test runner started in the background of a non-interactive shell (``make test &``)
    ignores SIGINT, and its children inherit that.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start_view(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "hrsm.viz.server", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=_default_sigint,
    )


def read_url(process: subprocess.Popen[str]) -> str:
    assert process.stdout is not None
    for _ in range(5):
        line = process.stdout.readline()
        if line.startswith("open "):
            return line.split()[1]
    pytest.fail(f"no URL printed; stderr: {process.stderr.read() if process.stderr else ''}")


def stop(process: subprocess.Popen[str]) -> tuple[int, str, str]:
    """Ctrl-C, then wait for a clean exit (killed, and the test failed, if it never comes)."""
    process.send_signal(signal.SIGINT)
    try:
        out, err = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        process.kill()
        out, err = process.communicate()
        pytest.fail(f"the viewer did not stop within 60 s of Ctrl-C; stderr: {err[-2000:]}")
    return process.returncode, out, err


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_wrapped_run(tmp_path_factory.mktemp("served") / "run", duration=1.0)


@pytest.fixture(scope="module")
def served(run_folder: Path) -> Iterator[tuple[subprocess.Popen[str], str]]:
    process = start_view(str(run_folder), "--no-browser")
    try:
        yield process, read_url(process)
    finally:
        if process.poll() is None:
            process.kill()
            process.communicate()


def test_view_server_listens_on_loopback_only(served: tuple[subprocess.Popen[str], str]) -> None:
    process, url = served
    sockets = listening_addresses(process.pid)
    assert len(sockets) == 2, sockets  # the web page + WebSocket, and ZMQ commands
    assert all(is_loopback(address) for address, _ in sockets), sockets
    port = int(url.rsplit(":", 1)[1].split("/")[0])
    assert port in {p for _, p in sockets}, f"{url} is not what the server listens on: {sockets}"
    with urllib.request.urlopen(url, timeout=10) as response:
        assert response.status == 200 and b"MeshCat" in response.read()


def test_view_server_renders_the_run_in_chromium(
    served: tuple[subprocess.Popen[str], str], tmp_path: Path
) -> None:
    _, url = served
    seen = render(url, tmp_path)
    pixels = colour_pixels(seen.image)
    assert pixels["arm"] > 500 and pixels["contact"] > 200 and pixels["arrow"] > 100, pixels
    assert seen.visible_arrows == len(WRAP_LINKS)
    assert any(request.startswith("ws://127.0.0.1") for request in seen.requests), seen.requests
    assert all(is_local(request) for request in seen.requests), seen.requests
    assert not seen.errors, seen.errors


def test_view_server_stops_on_ctrl_c_and_uses_the_next_port(
    served: tuple[subprocess.Popen[str], str], run_folder: Path
) -> None:
    _, first_url = served
    process = start_view(str(run_folder), "--no-browser")  # the first one holds its port
    url = read_url(process)
    assert url != first_url
    code, out, err = stop(process)
    assert code == 0, err
    assert "hrsm view: stopped" in out and "Traceback" not in err


def test_explicit_port_and_host(run_folder: Path) -> None:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    process = start_view(
        str(run_folder), "--no-browser", "--port", str(port), "--host", "localhost"
    )
    try:
        url = read_url(process)
        assert url == f"http://localhost:{port}/static/"
        sockets = listening_addresses(process.pid)
        assert port in {p for _, p in sockets} and all(is_loopback(a) for a, _ in sockets)
    finally:
        code, _, err = stop(process)
    assert code == 0, err


def test_missing_log_is_a_clear_error(tmp_path: Path) -> None:
    result = subprocess.run(
        [sys.executable, "-m", "hrsm.viz.server", str(tmp_path), "--no-browser"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 2
    assert result.stderr.startswith(f"error: run folder {tmp_path} has no log.npz")
    assert "Traceback" not in result.stderr


def test_busy_port_is_a_clear_error() -> None:
    with socket.socket() as holder:
        holder.bind(("127.0.0.1", 0))
        holder.listen()
        port = holder.getsockname()[1]
        with pytest.raises(ViewerError, match=f"cannot listen on 127.0.0.1 port {port}"):
            LoopbackBridge(port=port)


def test_preloaded_tree_sends_the_animation_last(run_folder: Path) -> None:
    import asyncio

    loop = asyncio.new_event_loop()
    asyncio.set_event_loop(loop)
    bridge = LoopbackBridge()
    try:
        bridge.load(load_replay(run_folder).commands())
        nodes = list(walk(bridge.tree))
        animated = [index for index, node in enumerate(nodes) if node.animation is not None]
        assert animated == [len(nodes) - 1]
    finally:
        bridge.close()
        loop.close()
        asyncio.set_event_loop(None)


@pytest.fixture(scope="module")
def wrapped(run_folder: Path) -> tuple[object, np.ndarray, ContactFrame]:
    record = load_run(run_folder)
    world = world_from_info(record.info)
    contacts = ContactFrame(
        record.log["link_in_contact"][0],
        record.log["link_contact_point"][0],
        record.log["link_contact_force"][0],
    )
    return world, record.log["q"][0], contacts


def test_live_view_pushes_frames_on_loopback(wrapped: tuple, tmp_path: Path) -> None:
    world, q, contacts = wrapped
    with LiveView(world, echo=None, force_scale=0.05) as view:
        sockets = listening_addresses(view._process.pid)
        assert len(sockets) == 2 and all(is_loopback(a) for a, _ in sockets), sockets
        assert view.update(0.0, q, contacts) is True
        assert view.update(0.001, q, contacts) is False  # throttled: < 1/30 s later
        assert view.frames_sent == 1 and view.frames_dropped == 0
        # ready once the contact arrows of the pushed frame are shown
        ready = f"window.viewer !== undefined && {VISIBLE_ARROWS} == {len(WRAP_LINKS)}"
        seen = render(view.url, tmp_path, ready=ready)
        pixels = colour_pixels(seen.image)
        assert pixels["arm"] > 500 and pixels["contact"] > 200 and pixels["arrow"] > 100, pixels
        assert not seen.errors, seen.errors
        process = view._process
    assert process.poll() is not None, "the live view's server outlived close()"


def test_live_view_costs_under_a_tenth_of_a_frame(wrapped: tuple) -> None:
    """Each pushed frame costs the simulation far less than 10 % of the 1/30 s between frames."""
    world, q, contacts = wrapped
    with LiveView(world, echo=None, frame_rate=1e6) as view:
        for index in range(60):
            view.update(index * 1e-3, q, contacts)
            time.sleep(0.004)  # let the server take the frame, as it does between real frames
        per_frame = view.busy_time / view.frames_sent
    print(f"live view: {1e3 * per_frame:.2f} ms per frame ({view.frames_sent} frames)")
    assert view.frames_sent >= 50
    assert per_frame < 0.1 / 30.0
