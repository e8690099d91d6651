"""Where the wall time of an ``hrsm run`` goes: physics, controller and bookkeeping shares.

``python -m benchmarks.profile_run [--scenario scenario1] [--duration 3] [--out DIR]`` runs
``hrsm run SCENARIO --duration D --quiet --out DIR`` with wall-clock wrappers around

- physics: ``Simulator._rk4`` / ``_scheme_step`` (one physics step) plus the contact evaluation
  of each accepted state (``Simulator._state_evaluation`` outside a step: it is the next step's
  first stage, first asked for by the checks); the initial state's evaluation, made before the
  loop's clock starts (with numba's cache load), is not counted;
- controller: ``PaperController.compute`` (or ``QPController.compute``);

and prints them as JSON beside the loop's wall time (``run.json``'s ``wall_time_s``: everything
the run does while simulating). Bookkeeping is the rest of the loop: the measurement and
sensors, the stop rules, the per-link contact summaries, sampling, logging and the command
checks. The wrappers cost ~1 µs a call (a few % of the loop). Unlike cProfile, they do not
inflate the Python-heavy parts, so the shares are those of an ordinary run.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path
from typing import Any

from hrsm.cli import app
from hrsm.control.paper_controller import PaperController
from hrsm.control.qp import QPController
from hrsm.sim.simulator import Simulator


def _instrument() -> dict[str, Any]:
    """Wrap the step, the state's evaluation and the controllers; return the accumulators."""
    totals: dict[str, Any] = {"step": 0.0, "evaluation": 0.0, "controller": 0.0}
    totals.update(steps=0, ticks=0, inside=False)

    def timed_step(step: Any) -> Any:
        def wrapper(self: Simulator, *args: Any) -> Any:
            totals["inside"] = True
            start = time.perf_counter()
            try:
                return step(self, *args)
            finally:
                totals["step"] += time.perf_counter() - start
                totals["steps"] += 1
                totals["inside"] = False

        return wrapper

    evaluation = Simulator._state_evaluation

    def timed_evaluation(self: Simulator) -> Any:
        if totals["inside"] or not totals["steps"] or self._evaluation is not None:
            return evaluation(self)  # within a step, cached, or before the loop (state 0)
        start = time.perf_counter()
        try:
            return evaluation(self)
        finally:
            totals["evaluation"] += time.perf_counter() - start

    def timed_compute(compute: Any) -> Any:
        def wrapper(self: Any, measurement: Any) -> Any:
            start = time.perf_counter()
            try:
                return compute(self, measurement)
            finally:
                totals["controller"] += time.perf_counter() - start
                totals["ticks"] += 1

        return wrapper

    Simulator._rk4 = timed_step(Simulator._rk4)  # type: ignore[method-assign]
    Simulator._scheme_step = timed_step(Simulator._scheme_step)  # type: ignore[method-assign]
    Simulator._state_evaluation = timed_evaluation  # type: ignore[method-assign]
    PaperController.compute = timed_compute(PaperController.compute)  # type: ignore[method-assign]
    QPController.compute = timed_compute(QPController.compute)  # type: ignore[method-assign]
    return totals


def breakdown(scenario: str, duration: float, out: Path) -> dict[str, Any]:
    """Run the scenario through the CLI and return the shares of its loop's wall time."""
    totals = _instrument()
    app(
        ["run", scenario, "--duration", str(duration), "--quiet", "--out", str(out)],
        standalone_mode=False,
    )
    info = json.loads((out / "run.json").read_text(encoding="utf-8"))
    loop = float(info["wall_time_s"])
    physics = totals["step"] + totals["evaluation"]
    controller = totals["controller"]
    bookkeeping = loop - physics - controller
    steps, ticks = max(totals["steps"], 1), max(totals["ticks"], 1)
    return {
        "scenario": scenario,
        "simulated_s": info["simulated_time_s"],
        "loop_wall_s": loop,
        "realtime_factor": info["realtime_factor"],
        "physics_s": physics,
        "controller_s": controller,
        "bookkeeping_s": bookkeeping,
        "share_physics": physics / loop,
        "share_controller": controller / loop,
        "share_bookkeeping": bookkeeping / loop,
        "step_us": physics / steps * 1e6,
        "tick_us": controller / ticks * 1e6,
        "bookkeeping_per_step_us": bookkeeping / steps * 1e6,
    }


def main() -> None:
    """Command line: print the breakdown as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenario1")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--out", type=Path, default=None, help="run folder (default: temporary)")
    args = parser.parse_args()
    if args.out is not None:
        print(json.dumps(breakdown(args.scenario, args.duration, args.out), indent=1))
        return
    with tempfile.TemporaryDirectory() as folder:
        print(json.dumps(breakdown(args.scenario, args.duration, Path(folder)), indent=1))


if __name__ == "__main__":
    main()
