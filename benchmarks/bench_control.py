"""Control: one tick of the paper's controller (eq. 64) for both scenarios, and scenario RTFs.

The tick is timed on measured snapshots of a scenario-1 wrap (two segments, force task on
link 14) and of a scenario-2 carry (one segment with force task, object transport, obstacle
and self-collision avoidance, base attitude PD). The real-time factor of each scenario is
measured on a run of its own file (``quick``: the first 1 s; full: the whole file).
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
