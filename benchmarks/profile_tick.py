"""Where one paper-controller tick goes: the state's passes, each term, by thread CPU time.

``python -m benchmarks.profile_tick [--scenario scenario2] [--rounds 10]`` replays
``bench_control.py``'s 200 measured snapshots of the scenario (after a warm-up pass) and
times, inside each tick and in its order, ``ControlState.update`` (CRBA, RNEA, Jacobians,
frames), the link axes (when a term reads them), the first read of the mass factor
(``MassSolver``: LAPACK Cholesky and the compiled L⁻¹; in a tick the first term that needs it
pays for it; read here even where no term of the tick would, e.g. scenario 1), every term of
eq. (64) and U_b. Prints each piece's median and minimum over the rounds [µs per tick] as
JSON. The pieces see the caches of a real tick (each one cold after the others' work), so
they sum to about a tick of ``bench_control``; ``time.thread_time`` does not count the time
the shared machine's other jobs take.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import defaultdict
from typing import Any

from benchmarks.bench_control import _CASES, _measurement
from hrsm.scenarios import build_scenario, load_scenario


def profile(name: str, rounds: int = 10) -> dict[str, Any]:
    """Per-piece median and minimum [µs per tick] over ``rounds`` passes of the snapshots."""
    t, bends = _CASES[name]
    setup = build_scenario(load_scenario(name), name)
    controller = setup.controller
    snapshots = [_measurement(setup, t + 1e-3 * k, bends, 10.0) for k in range(200)]
    for snapshot in snapshots:  # warm-up: JIT cache load, first latches
        controller.compute(snapshot)
    state = controller.state
    clock = time.thread_time
    samples: dict[str, list[float]] = defaultdict(list)
    for _ in range(rounds):
        totals: dict[str, float] = defaultdict(float)
        for snapshot in snapshots:
            start = clock()
            state.update(snapshot)
            totals["update"] += clock() - start
            if controller._link_axes:
                start = clock()
                state.link_axes()
                totals["link_axes"] += clock() - start
            start = clock()
            _ = state.mass.lower_inverse
            totals["mass_factor"] += clock() - start
            for term in controller.terms:
                start = clock()
                term.torque(state, snapshot)
                totals[type(term).__name__] += clock() - start
            if controller.attitude is not None:
                start = clock()
                controller.attitude.torque(state, snapshot)
                totals["BaseAttitudeTerm"] += clock() - start
        for key, value in totals.items():
            samples[key].append(value / len(snapshots) * 1e6)
    pieces = {
        key: {"median_us": statistics.median(values), "min_us": min(values)}
        for key, values in samples.items()
    }
    return {
        "scenario": name,
        "pieces": pieces,
        "sum_of_medians_us": sum(p["median_us"] for p in pieces.values()),
    }


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Per-piece CPU time of a paper tick")
    parser.add_argument("--scenario", default="scenario2", choices=sorted(_CASES))
    parser.add_argument("--rounds", type=int, default=10)
    arguments = parser.parse_args()
    print(json.dumps(profile(arguments.scenario, arguments.rounds), indent=1))
