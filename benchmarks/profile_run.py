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

``--pieces`` also wraps the bookkeeping's parts and reports each one's exclusive µs per
physics step (``pieces_us_per_step``; a piece's time without the pieces, evaluations and
``compute`` it calls): ``control`` (the tick's own checks of the command), ``measure`` (the
:class:`Measurement`), ``sensors``, ``summary`` (building the per-link contact summary, for
whichever asks first), ``hold`` (the command's checks, saturation and hold), ``check`` (the stop
rules), ``sample`` (the log's sample, ``_sample`` or ``_sample_unpacked``), ``signals`` (the
controller's), ``record`` (the log's write) and ``loop_and_wrappers``, the rest (the loop's
own lines and the wrappers, ~1 µs a call). A ``--pieces`` run's bookkeeping share is higher
than a plain run's by those wrappers.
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
from hrsm.sim.log import LogBuffer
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


#: The bookkeeping pieces ``--pieces`` times: name -> (class, method).
PIECES: dict[str, tuple[type, str]] = {
    "control": (Simulator, "_control"),
    "measure": (Simulator, "_measure"),
    "sensors": (Simulator, "_sensor_readings"),
    "hold": (Simulator, "_hold"),
    "check": (Simulator, "_check"),
    "sample": (Simulator, "_sample"),
    "record": (LogBuffer, "record"),
}
#: Wrapped only so that the pieces around them exclude their time (already counted above).
_NESTED: tuple[tuple[type, str], ...] = (
    (Simulator, "_state_evaluation"),
    (PaperController, "compute"),
    (QPController, "compute"),
)


def _instrument_pieces(totals: dict[str, Any]) -> None:
    """Wrap the bookkeeping's pieces (:data:`PIECES`, the summary, ``signals``) in timers.

    Each piece's time is exclusive: a stack of the open timed calls takes the time of a
    nested piece, evaluation or ``compute`` off its caller's.
    """
    pieces: dict[str, float] = {name: 0.0 for name in (*PIECES, "summary", "signals")}
    totals["pieces"] = pieces
    stack: list[float] = []  # per open timed call: the time of the calls nested in it

    def timed(name: str | None, method: Any) -> Any:
        def wrapper(*args: Any, **kwargs: Any) -> Any:
            stack.append(0.0)
            start = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                nested = stack.pop()
                if stack:
                    stack[-1] += elapsed
                if name is not None:
                    pieces[name] += elapsed - nested

        return wrapper

    for owner, attribute in _NESTED:
        setattr(owner, attribute, timed(None, getattr(owner, attribute)))
    for name, (owner, attribute) in PIECES.items():
        setattr(owner, attribute, timed(name, getattr(owner, attribute)))
    if hasattr(Simulator, "_sample_unpacked"):  # the sample once the log has packed the row
        Simulator._sample_unpacked = timed("sample", Simulator._sample_unpacked)  # type: ignore[method-assign]
    summary = Simulator._state_summary
    timed_summary_call = timed("summary", summary)

    def timed_summary(self: Simulator) -> Any:
        if self._summary is not None or not totals["steps"]:
            return summary(self)
        return timed_summary_call(self)

    Simulator._state_summary = timed_summary  # type: ignore[method-assign]
    for controller in (PaperController, QPController):
        for method in ("signals", "signals_view"):  # the log reads signals_view when there is one
            if hasattr(controller, method):
                setattr(controller, method, timed("signals", getattr(controller, method)))


def breakdown(scenario: str, duration: float, out: Path, pieces: bool = False) -> dict[str, Any]:
    """Run the scenario through the CLI and return the shares of its loop's wall time.

    Args:
        scenario: A scenario name of ``hrsm run``.
        duration: Simulated time [s].
        out: The run folder.
        pieces: Also time the bookkeeping's pieces (``pieces_us_per_step``).
    """
    totals = _instrument()
    if pieces:
        _instrument_pieces(totals)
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
    result: dict[str, Any] = {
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
    if pieces:
        parts = {name: value / steps * 1e6 for name, value in totals["pieces"].items()}
        parts["loop_and_wrappers"] = result["bookkeeping_per_step_us"] - sum(parts.values())
        result["pieces_us_per_step"] = {name: round(value, 2) for name, value in parts.items()}
    return result


def main() -> None:
    """Command line: print the breakdown as JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenario", default="scenario1")
    parser.add_argument("--duration", type=float, default=3.0)
    parser.add_argument("--out", type=Path, default=None, help="run folder (default: temporary)")
    parser.add_argument("--pieces", action="store_true", help="also time the bookkeeping's parts")
    args = parser.parse_args()
    if args.out is not None:
        result = breakdown(args.scenario, args.duration, args.out, args.pieces)
        print(json.dumps(result, indent=1))
        return
    with tempfile.TemporaryDirectory() as folder:
        result = breakdown(args.scenario, args.duration, Path(folder), args.pieces)
        print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
