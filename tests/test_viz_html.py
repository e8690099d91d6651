"""The offline replay.html, opened from disk in headless Chromium.

Chromium renders WebGL with SwiftShader (no GPU). Network isolation is checked twice: every
host name but the loopback resolves to nothing (``--host-resolver-rules``), and Chromium's
net-log records each request; requests made on behalf of the page (Chromium's own background
traffic has the initiator "not an origin") must all be local. A control page that does fetch
from the network proves the detector sees page requests.
"""

from __future__ import annotations

import asyncio
import base64
import contextlib
import io
import itertools
import json
import re
import shutil
import subprocess
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from test_viz_runs import WRAP_LINKS, make_wrapped_run
from tornado import websocket

from hrsm.errors import HrsmError
from hrsm.viz import write_replay_html

_LOCAL_SCHEMES = ("file:", "data:", "blob:", "about:", "chrome:", "devtools:")
_LOCAL_HOSTS = ("localhost", "127.0.0.1", "[::1]")


def chromium() -> str:
    path = shutil.which("chromium") or shutil.which("chromium-browser")
    if path is None:
        pytest.fail(
            "Chromium is missing: install it (Debian/Ubuntu: sudo apt-get install chromium); "
            "`make test` installs it when run as root on Debian"
        )
    return path


#: The replay is in place: every command applied, the animation loaded.
READY = "window.viewer !== undefined && viewer.animator.duration > 0"
VISIBLE_ARROWS = (
    "(() => { const node = viewer.scene_tree.find(['meshcat', 'hrsm', 'contacts']);"
    " return Object.values(node.children).filter(child => child.object.visible).length; })()"
)


@dataclass
class Rendering:
    """What headless Chromium showed.

    Attributes:
        image: The screenshot, shape (600, 800, 3), RGB in [0, 1].
        requests: URLs the page asked the network stack for.
        errors: Uncaught exceptions and console errors of the page.
        visible_arrows: Force arrows visible in the page's three.js scene (None if no viewer).
    """

    image: np.ndarray
    requests: list[str]
    errors: list[str]
    visible_arrows: int | None


class DevTools:
    """A minimal Chrome DevTools Protocol client over Chromium's WebSocket endpoint."""

    def __init__(self, connection: websocket.WebSocketClientConnection) -> None:
        self.connection = connection
        self.events: list[dict] = []
        self._ids = itertools.count(1)

    async def call(self, method: str, session: str | None = None, **params: object) -> dict:
        ident = next(self._ids)
        message: dict[str, object] = {"id": ident, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        await self.connection.write_message(json.dumps(message))
        while True:
            raw = await asyncio.wait_for(self.connection.read_message(), timeout=30.0)
            if raw is None:
                raise AssertionError(f"Chromium closed the DevTools connection during {method}")
            reply = json.loads(raw)
            if reply.get("id") == ident:
                if "error" in reply:
                    raise AssertionError(f"{method} failed: {reply['error']}")
                return reply.get("result", {})
            self.events.append(reply)


def render(url: str, folder: Path, ready: str = READY, timeout: float = 30.0) -> Rendering:
    """Open ``url`` in headless Chromium, wait until ``ready`` (a JS expression) holds, look.

    Real time throughout: ``--screenshot`` with ``--virtual-time-budget`` sometimes never
    returns, and with ``--timeout`` it may show a frame older than the page's state.
    """
    return asyncio.run(_render(url, folder, ready, timeout))


async def _render(url: str, folder: Path, ready: str, timeout: float) -> Rendering:
    net_log = folder / "net-log.json"
    command = [
        chromium(),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",
        "--use-angle=swiftshader",
        "--disable-background-networking",
        "--no-first-run",
        f"--user-data-dir={folder / 'profile'}",
        "--window-size=800,600",
        "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1, EXCLUDE localhost",
        f"--log-net-log={net_log}",
        "--remote-debugging-port=0",
        "about:blank",
    ]
    process = subprocess.Popen(
        command,
        stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    endpoint: list[str] = []
    started = threading.Event()

    def pump() -> None:  # keep reading Chromium's log so that it never blocks on a full pipe
        assert process.stderr is not None
        for line in process.stderr:
            match = re.search(r"DevTools listening on (ws://\S+)", line)
            if match and not endpoint:
                endpoint.append(match.group(1))
                started.set()

    threading.Thread(target=pump, daemon=True).start()
    try:
        if not started.wait(timeout):
            pytest.fail(f"Chromium did not open its DevTools endpoint within {timeout} s")
        tools = DevTools(await websocket.websocket_connect(endpoint[0], max_message_size=2**26))
        target = await tools.call("Target.createTarget", url="about:blank")
        attached = await tools.call(
            "Target.attachToTarget", targetId=target["targetId"], flatten=True
        )
        session = attached["sessionId"]
        await tools.call("Runtime.enable", session)
        await tools.call(
            "Emulation.setDeviceMetricsOverride",
            session,
            width=800,
            height=600,
            deviceScaleFactor=1,
            mobile=False,
        )
        await tools.call("Page.navigate", session, url=url)

        async def evaluate(expression: str) -> object:
            result = await tools.call(
                "Runtime.evaluate", session, expression=expression, returnByValue=True
            )
            return result["result"].get("value")

        deadline = time.monotonic() + timeout
        while not await evaluate(f"Boolean({ready})"):
            if time.monotonic() > deadline:
                pytest.fail(f"{url} not ready within {timeout} s: {ready}")
            await asyncio.sleep(0.25)
        await asyncio.sleep(0.5)  # let a few frames render
        arrows = await evaluate(f"window.viewer === undefined ? null : {VISIBLE_ARROWS}")
        shot = await tools.call("Page.captureScreenshot", session, format="png")
        png = base64.b64decode(shot["data"])
        (folder / "screenshot.png").write_bytes(png)
        errors = [
            json.dumps(event["params"])[:500]
            for event in tools.events
            if event.get("method") == "Runtime.exceptionThrown"
            or (
                event.get("method") == "Runtime.consoleAPICalled"
                and event["params"].get("type") == "error"
            )
        ]
        with contextlib.suppress(AssertionError, asyncio.TimeoutError):
            await tools.call("Browser.close")  # a clean exit writes the whole net-log
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    image = matplotlib.image.imread(io.BytesIO(png), format="png")[..., :3]
    return Rendering(image, page_requests(net_log), errors, arrows)


def page_requests(net_log: Path) -> list[str]:
    """URLs the page asked the network stack for (not Chromium's own background requests)."""
    log = json.loads(net_log.read_text())
    start_job = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    urls = []
    for event in log["events"]:
        params = event.get("params", {})
        started = event["type"] == start_job and "url" in params
        if started and params.get("initiator") != "not an origin":
            urls.append(params["url"])
    return urls


def is_local(url: str) -> bool:
    if url.startswith(_LOCAL_SCHEMES):
        return True
    match = re.match(r"^[a-z]+://([^/:]+|\[[^\]]+\])", url)
    return match is not None and match.group(1) in _LOCAL_HOSTS


def colour_pixels(image: np.ndarray) -> dict[str, int]:
    """Pixels of the arm's orange, the contact red and the arrows' green (shaded)."""
    r, g, b = image[..., 0], image[..., 1], image[..., 2]
    eps = 1e-6
    return {
        "arm": int(
            np.sum((r > 0.35) & (g / (r + eps) > 0.45) & (g / (r + eps) < 0.8) & (b < 0.35 * r))
        ),
        "contact": int(np.sum((r > 0.35) & (g < 0.3 * r) & (b < 0.4 * r))),
        "arrow": int(np.sum((g > 0.35) & (r < 0.5 * g) & (b < 0.6 * g))),
    }


@pytest.fixture(scope="module")
def replay_page(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = make_wrapped_run(tmp_path_factory.mktemp("html") / "run", duration=1.0)
    return write_replay_html(folder)


def test_replay_renders_offline_in_chromium(replay_page: Path, tmp_path: Path) -> None:
    seen = render(replay_page.as_uri(), tmp_path)
    assert seen.image.shape == (600, 800, 3)
    assert seen.image.std() > 0.05, "blank screenshot"
    pixels = colour_pixels(seen.image)
    assert pixels["arm"] > 500, f"the arm's orange is missing: {pixels}"
    assert pixels["contact"] > 200, f"links in contact are not red: {pixels}"
    assert pixels["arrow"] > 100, f"no force arrows: {pixels}"
    assert seen.visible_arrows == len(WRAP_LINKS), "one arrow per contact in the browser's scene"
    remote = [url for url in seen.requests if not is_local(url)]
    assert not remote, f"the page requested {remote}"
    assert not seen.errors, seen.errors


def test_network_detector_sees_page_requests(tmp_path: Path) -> None:
    """Control: a page that fetches from the network is caught, so the test above can fail."""
    page = tmp_path / "online.html"
    page.write_text(
        '<!DOCTYPE html><html><body><img src="http://example.com/pixel.png"><script>'
        'fetch("https://example.org/data.json").catch(() => {});'
        "</script></body></html>"
    )
    ready = "performance.getEntriesByType('resource').length >= 2"  # both were attempted
    seen = render(page.as_uri(), tmp_path, ready=ready)
    remote = sorted(url for url in seen.requests if not is_local(url))
    assert remote == ["http://example.com/pixel.png", "https://example.org/data.json"]


def test_page_is_self_contained(replay_page: Path) -> None:
    text = replay_page.read_text(encoding="utf-8")
    assert "Content-Security-Policy" in text and "default-src 'none'" in text
    urls = set(re.findall(r"https?://[^\s\"'<>]+", text))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls  # an XML namespace, never fetched
    assert "<script src" not in text.replace(" ", "").lower()


def test_30_second_run_size(tmp_path: Path) -> None:
    """A busy 30 s run (attitude base, free object, 24 moving links, contacts) at 30 frames/s."""
    folder = make_wrapped_run(tmp_path / "run", duration=30.0, log_dt=0.01, moving=True)
    page = write_replay_html(folder)
    size = page.stat().st_size
    print(f"replay.html of a 30 s run at 30 frames/s: {size / 1e6:.2f} MB")
    assert size < 5e6


def test_folder_without_log(tmp_path: Path) -> None:
    with pytest.raises(HrsmError, match=r"has no log\.npz"):
        write_replay_html(tmp_path)
