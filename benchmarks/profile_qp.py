"""Where the QP controller's tick goes: thread time of its pieces (by hand, not ``make bench``).

``python -m benchmarks.profile_qp scenario1 [ticks]`` runs the scenario's QP controller over
:mod:`benchmarks.bench_qp`'s consecutive snapshots (40 untimed ticks, then ``ticks``, default
400) with light ``time.thread_time_ns`` wrappers on the pieces: the state update, the
controller's evaluation and each task's and limit's rows inside it, the cascade and inside
it the input checks, the level fills and the ProxSuite solves. It prints the tick and each
piece per tick [µs] and as a share of the tick. Nested pieces are inside their parents
(shares do not add up); each wrapper costs ~1 µs, so many-call pieces read a little high.
Far lighter than cProfile, whose per-call overhead inflated the tick by ~60 %.
"""

from __future__ import annotations

import sys
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import hrsm.control.qp.controller as controller_module
import hrsm.control.qp.priority as priority_module
import hrsm.control.qp.problem as problem_module
import hrsm.control.state as state_module
from benchmarks.bench_qp import _qp_controller, _snapshots
from hrsm.scenarios import build_scenario, load_scenario


def profile(name: str, ticks: int = 400) -> tuple[float, dict[str, float]]:
    """(tick [µs], piece → µs per tick) of scenario ``name``'s QP controller (module docstring)."""
    totals: dict[str, float] = defaultdict(float)
    wrapped: list[tuple[Any, str, Any]] = []  # (owner, attribute, original), restored after

    def wrap(owner: Any, attribute: str, key: str) -> None:
        function: Callable[..., Any] = getattr(owner, attribute)
        wrapped.append((owner, attribute, function))

        def timed(*arguments: Any, **keywords: Any) -> Any:
            start = time.thread_time_ns()
            try:
                return function(*arguments, **keywords)
            finally:
                totals[key] += time.thread_time_ns() - start

        setattr(owner, attribute, timed)

    setup = build_scenario(load_scenario(name), name)
    snapshots = _snapshots(setup, name, 200)
    controller = _qp_controller(name)
    wrap(state_module.ControlState, "update", "state update")
    wrap(controller_module.QPController, "_evaluate", "controller: rows (_evaluate)")
    wrap(priority_module.TaskCascade, "solve", "cascade")
    wrap(priority_module, "_Inputs", "  cascade: input checks, unit rows")
    wrap(problem_module.LevelBuffer, "fill", "  cascade: level fills")
    for solver in controller.cascade.solvers:
        wrap(solver, "solve", "  cascade: ProxSuite update + solve")
    for block in controller._blocks:
        for task in block.tasks:
            wrap(task, "compute_residual", f"  rows: {type(task).__name__}")
        for soft in block.softs:
            wrap(soft, "compute", f"  rows: {soft!r}")
    for limit in controller.limits:
        wrap(limit, "two_sided", f"  rows: {type(limit).__name__}")
    try:
        for tick in range(40):
            controller.compute(snapshots[tick % len(snapshots)])
        totals.clear()
        start = time.thread_time_ns()
        for tick in range(ticks):
            controller.compute(snapshots[tick % len(snapshots)])
        total = time.thread_time_ns() - start
    finally:  # the classes and the module wrapped above
        for owner, attribute, original in reversed(wrapped):
            setattr(owner, attribute, original)
    return total / ticks / 1e3, {key: value / ticks / 1e3 for key, value in totals.items()}


if __name__ == "__main__":
    scenario = sys.argv[1] if len(sys.argv) > 1 else "scenario1"
    count = int(sys.argv[2]) if len(sys.argv) > 2 else 400
    tick, pieces = profile(scenario, count)
    print(f"{scenario}: tick {tick:.0f} µs (thread time, {count} ticks, wrapped)")
    for key, value in sorted(pieces.items(), key=lambda item: -item[1]):
        print(f"  {key:44s} {value:7.1f} µs  {100 * value / tick:5.1f} %")
