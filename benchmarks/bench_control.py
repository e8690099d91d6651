"""Control: one tick of the paper's controller (eq. 64) for both scenarios, and scenario RTFs.

The tick is timed on measured snapshots of a scenario-1 wrap (two segments, force task on
link 14) and of a scenario-2 carry (one segment with force task, object transport, obstacle
and self-collision avoidance, base attitude PD). The real-time factor of each scenario is
measured on a run of its own file (``quick``: the first 1 s; full: the whole file).

``python -m benchmarks.bench_control BEFORE [AFTER] [--pairs N]`` times the ticks of two
source trees (e.g. ``git archive`` of a branch point and ``.``) in two worker processes,
200-tick batches alternating, so both see the same load (:func:`compare`).
"""

from __future__ import annotations

import math
import tempfile
from typing import Any

import numpy as np

from benchmarks.timing import time_call
from hrsm.scenarios import build_scenario, load_scenario, run_scenario
from hrsm.sim import Measurement, load_run


def _measurement(setup: Any, t: float, bends: dict[int, float], force: float) -> Measurement:
    world = setup.world
    robot = world.robot
    angles = np.zeros(robot.n_links)
    for joint, angle in bends.items():
        angles[joint - 1] = angle
    q = world.initial_configuration(robot.configuration(angles))
    rng = np.random.default_rng(0)
    v = 0.01 * rng.standard_normal(world.nv)
    attitude = robot.base_v_slice.stop > 0
    links = [s.link for s in setup.config.sensors]
    return Measurement(
        time=t,
        arm_q=q[: robot.nq],
        arm_v=v[: robot.nv],
        joint_angles=q[robot.joint_q_indices],
        joint_rates=v[robot.joint_v_indices],
        base_quaternion=q[:4] if attitude else None,
        base_rate=v[:3] if attitude else None,
        object_pose=q[world.object_q_slice] if world.free_object else None,
        object_twist=v[world.object_v_slice] if world.free_object else None,
        sensor_links=np.array(links, dtype=int),
        sensor_forces=np.full(len(links), force),
    )


def _tick(name: str, t: float, bends: dict[int, float], repeats: int) -> dict[str, Any]:
    setup = build_scenario(load_scenario(name), name)
    controller = setup.controller
    measurements = [_measurement(setup, t + 1e-3 * k, bends, 10.0) for k in range(200)]
    state = {"k": 0}

    def tick() -> None:
        controller.compute(measurements[state["k"] % len(measurements)])
        state["k"] += 1

    return time_call(tick, repeats=repeats)


def run(quick: bool = False) -> dict[str, Any]:
    """Controller ticks and scenario real-time factors."""
    repeats = 5 if quick else 9
    wrap = math.radians(37.2)
    ticks = {
        "scenario1": _tick("scenario1", 8.0, {j: wrap for j in range(7, 15)} | {15: 1.57}, repeats),
        "scenario2": _tick(
            "scenario2", 15.0, {j: math.radians(32.2) for j in range(16, 25)}, repeats
        ),
    }
    realtime = {}
    for name in ("scenario1", "scenario2"):
        duration = 1.0 if quick else None
        with tempfile.TemporaryDirectory() as folder:
            outcome = run_scenario(name, folder, duration=duration, progress=False, figures=False)
            simulated = load_run(folder).info["simulated_time_s"]
        realtime[name] = {
            "duration_s": simulated,
            "realtime_factor": outcome.metrics["realtime_factor"],
        }
    return {"paper_tick": ticks, "scenario_realtime": realtime}


def table(result: dict[str, Any]) -> list[str]:
    """Markdown rows."""
    rows = ["| case | median (min–max) |", "| --- | --- |"]
    for name, timing in result["paper_tick"].items():
        rows.append(
            f"| paper controller tick, {name} | {timing['median_us']:.0f} µs "
            f"({timing['min_us']:.0f}–{timing['max_us']:.0f}) |"
        )
    for name, entry in result["scenario_realtime"].items():
        rows.append(
            f"| {name} real-time factor over {entry['duration_s']:.3g} s simulated | "
            f"{entry['realtime_factor']:.2f} |"
        )
    return rows


_CASES = {
    "scenario1": (8.0, {j: math.radians(37.2) for j in range(7, 15)} | {15: 1.57}),
    "scenario2": (15.0, {j: math.radians(32.2) for j in range(16, 25)}),
}


def _worker(tree: str, pipe: Any) -> None:
    """Serve 200-tick batches of both scenarios' ticks, timed in CPU time, from ``tree``."""
    import os
    import sys
    import time

    sys.path.insert(0, os.path.abspath(tree))
    for module in [m for m in sys.modules if m == "hrsm" or m.startswith(("hrsm.", "benchmarks"))]:
        del sys.modules[module]
    from benchmarks.bench_control import _measurement as measurement
    from hrsm.scenarios import build_scenario as build
    from hrsm.scenarios import load_scenario as load

    batches = {}
    for name, (t, bends) in _CASES.items():
        setup = build(load(name), name)
        controller = setup.controller
        snapshots = [measurement(setup, t + 1e-3 * k, bends, 10.0) for k in range(200)]
        for snapshot in snapshots:  # warm-up: JIT cache load, first latches
            controller.compute(snapshot)
        batches[name] = (controller, snapshots)
    pipe.send("ready")
    while (name := pipe.recv()) is not None:
        controller, snapshots = batches[name]
        start = time.process_time()
        for snapshot in snapshots:
            controller.compute(snapshot)
        pipe.send((time.process_time() - start) / len(snapshots) * 1e6)


def compare(before: str, after: str, pairs: int = 25) -> dict[str, Any]:
    """Tick medians of two source trees, batch by batch in two processes (the same load).

    Args:
        before: Root of the first tree (e.g. ``git archive`` of the branch point).
        after: Root of the second tree.
        pairs: Alternating pairs of 200-tick batches per scenario.

    Returns:
        Per scenario and tree: min and median µs per tick; the median of the pairs' ratios.
    """
    import multiprocessing
    import statistics

    context = multiprocessing.get_context("spawn")
    workers = []
    for tree in (before, after):
        mine, theirs = context.Pipe()
        process = context.Process(target=_worker, args=(tree, theirs), daemon=True)
        process.start()
        workers.append((process, mine))
    try:
        for _, pipe in workers:
            if pipe.recv() != "ready":
                raise RuntimeError("a tick worker did not start")
        result: dict[str, Any] = {}
        for name in _CASES:
            times: list[list[float]] = [[], []]
            for _ in range(pairs):
                for index, (_, pipe) in enumerate(workers):
                    pipe.send(name)
                    times[index].append(pipe.recv())
            ratios = [b / a for b, a in zip(times[0], times[1], strict=True)]
            result[name] = {
                "before_min_us": min(times[0]),
                "before_median_us": statistics.median(times[0]),
                "after_min_us": min(times[1]),
                "after_median_us": statistics.median(times[1]),
                "ratio_of_mins": min(times[0]) / min(times[1]),
                "median_ratio": statistics.median(ratios),
            }
        return result
    finally:
        for process, pipe in workers:
            pipe.send(None)
            process.join(timeout=10)
            if process.is_alive():
                process.kill()


if __name__ == "__main__":
    import argparse
    import json

    parser = argparse.ArgumentParser(description="Paper-controller ticks of two trees, interleaved")
    parser.add_argument("before", help="root of the first source tree")
    parser.add_argument("after", nargs="?", default=".", help="root of the second (default .)")
    parser.add_argument("--pairs", type=int, default=25)
    arguments = parser.parse_args()
    print(json.dumps(compare(arguments.before, arguments.after, arguments.pairs), indent=1))
