"""A standalone, offline ``replay.html`` of a run: meshcat's viewer with the animation inside.

The page has the structure of meshcat's static HTML (``Visualizer.static_html()``): the
viewer's ``main.min.js`` is inlined, followed by the scene's commands. Two differences:

* commands are base64 strings decoded and applied synchronously, in order (meshcat's page
  goes through ``fetch("data:...")`` promises), so the animation is set after its nodes exist;
* a Content-Security-Policy forbids every network access (``default-src 'none'``): the page
  cannot fetch anything, from any host, even if a script tried.

Size: the viewer script is 0.85 MB; the animation costs 4 bytes per animated float per frame
(float32) plus base64's third. For a 30 s run replayed at the default 30 frames per second, with
an attitude-free base, a free object, 24 moving links and ten contacts, ``replay.html`` is about
3.2 MB (measured by ``tests/test_viz_html.py``, which bounds it by 5 MB).
"""

from __future__ import annotations

import base64
import html
import os
from pathlib import Path

import meshcat

from hrsm.viz.replay import DEFAULT_FRAME_RATE, Replay, load_replay

__all__ = ["REPLAY_FILE", "VIEWER_SCRIPT", "replay_html", "write_replay_html"]

#: Default file name, written into the run folder.
REPLAY_FILE = "replay.html"
#: meshcat's bundled viewer (three.js, msgpack, dat.gui), inlined into the page.
VIEWER_SCRIPT = Path(meshcat.__file__).resolve().parent / "viewer" / "dist" / "main.min.js"

_POLICY = (
    "default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; style-src 'unsafe-inline'; "
    "img-src data: blob:; worker-src blob:"
)

_TEMPLATE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<meta http-equiv="Content-Security-Policy" content="{policy}">
<title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#hrsm-caption {{ position: absolute; left: 8px; bottom: 8px; padding: 4px 8px;
  font: 12px sans-serif; color: #fff; background: rgba(0, 0, 0, 0.45); border-radius: 3px; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="hrsm-caption">{caption}</div>
<script>
{viewer}
</script>
<script>
(function () {{
  "use strict";
  function bytes(text) {{
    const raw = atob(text);
    const out = new Uint8Array(raw.length);
    for (let i = 0; i < raw.length; i++) out[i] = raw.charCodeAt(i);
    return out;
  }}
  const viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
  window.viewer = viewer;
  const commands = [
{commands}
  ];
  for (const command of commands) viewer.handle_command_bytearray(bytes(command));
}})();
</script>
</body>
</html>
"""


def replay_html(replay: Replay, title: str | None = None) -> str:
    """The standalone page of a replay.

    Args:
        replay: Scene and frames (see :func:`hrsm.viz.load_replay`).
        title: Page title; the run folder's name by default.
    """
    name = replay.record.path.resolve().name
    title = title or f"hrsm replay: {name}"
    frames = replay.frames
    caption = (
        f"{name}: {replay.duration:.2f} s simulated, {frames.n_frames} frames "
        f"({replay.frame_rate:g} per s); force arrows {frames.force_scale:.3g} m/N; "
        "time slider: Open Controls › Animations › default › time"
    )
    encoded = ",\n".join(
        f'    "{base64.b64encode(command.data).decode("ascii")}"' for command in replay.commands()
    )
    return _TEMPLATE.format(
        policy=_POLICY,
        title=html.escape(title),
        caption=html.escape(caption),
        viewer=VIEWER_SCRIPT.read_text(encoding="utf-8"),
        commands=encoded,
    )


def write_replay_html(
    run_dir: str | os.PathLike[str],
    out: str | os.PathLike[str] | None = None,
    frame_rate: float = DEFAULT_FRAME_RATE,
    force_scale: float | None = None,
) -> Path:
    """Write the offline replay of a run folder.

    Args:
        run_dir: The run folder.
        out: The HTML file; ``<run_dir>/replay.html`` by default.
        frame_rate: Frames per simulated second, > 0.
        force_scale: Arrow length per newton [m/N]; automatic when None.

    Returns:
        The path written.

    Raises:
        HrsmError: if the run folder has no log, or it cannot be replayed.
    """
    replay = load_replay(run_dir, frame_rate=frame_rate, force_scale=force_scale)
    path = Path(out) if out is not None else Path(run_dir) / REPLAY_FILE
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(replay_html(replay), encoding="utf-8")
    os.replace(temporary, path)
    return path
