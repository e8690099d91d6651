"""A scenario run streamed live to meshcat, then written as an offline replay page.

Shows: ``hrsm.viz.LiveView`` (a meshcat server in its own process, on 127.0.0.1, fed about
30 frames per wall-clock second by the simulator's ``observer`` hook: link capsules coloured
by contact state, one force arrow per contact), closed in ``finally`` so that no server
outlives the script; then ``hrsm.viz.write_replay_html``, the whole run as one standalone
HTML file that any browser opens offline (no server).

Writes: the run folder ``runs/live_view/`` (``log.npz``, ``run.json``) and its
``replay.html``. Prints the viewer's URL (``live view: open http://127.0.0.1:...``), the
frames sent and the replay's path.

Run: ``python examples/live_view.py [--quick] [--no-browser] [--hold]`` (or
``HRSM_EXAMPLES_QUICK=1``); without ``--no-browser`` the page opens in the default browser.
"""

import argparse
import os
from pathlib import Path

from hrsm.scenarios import build_scenario, load_scenario
from hrsm.viz import LiveView, write_replay_html

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--quick", action="store_true", help="seconds (or HRSM_EXAMPLES_QUICK=1)")
parser.add_argument("--no-browser", action="store_true", help="print the URL, open no browser")
parser.add_argument("--hold", action="store_true", help="keep serving after the run (Ctrl-C)")
args = parser.parse_args()
quick = args.quick or os.environ.get("HRSM_EXAMPLES_QUICK") == "1"

# scenario 1's first seconds: the wrap starts closing at t = 1 s
setup = build_scenario(load_scenario("scenario1"), "scenario1", duration=0.3 if quick else 4.0)
out = Path("runs/live_view")
view = LiveView(setup.world, open_browser=not args.no_browser, q0=setup.q0)  # prints the URL
try:
    result = setup.simulator().run(
        setup.q0, duration=setup.duration, out_dir=out, progress=False, observer=view.update
    )
    print(f"run {result.status}: {view.frames_sent} frames sent, {view.frames_dropped} dropped")
    if args.hold:
        print("serving the last frame; Ctrl-C to stop")
        view.hold()
finally:
    view.close()  # stops the server process
print(f"offline replay: {write_replay_html(out)}")
