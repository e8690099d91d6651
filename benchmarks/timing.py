"""Timing helpers shared by the benchmark suites: warm up, repeat, report median and range."""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Callable
from importlib import metadata
from typing import Any

__all__ = ["Timing", "machine_info", "time_call"]


class Timing(dict):
    """Per-call timings in microseconds: ``median_us``, ``min_us``, ``max_us``, ``repeats``."""


def time_call(
    function: Callable[[], Any], repeats: int = 7, number: int | None = None, warmup: int = 3
) -> Timing:
    """Time ``function()``: ``warmup`` untimed calls, then ``repeats`` batches of ``number`` calls.

    Args:
        function: The callable to time (no arguments).
        repeats: Number of timed batches (>= 5 for reported figures).
        number: Calls per batch; chosen so a batch lasts about 20 ms when None.
        warmup: Untimed calls first.

    Returns:
        Median, min and max of the per-call time over the batches, in microseconds.
    """
    for _ in range(warmup):
        function()
    if number is None:
        start = time.perf_counter()
        function()
        single = max(time.perf_counter() - start, 1e-7)
        number = max(1, min(100_000, int(0.02 / single)))
    per_call = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(number):
            function()
        per_call.append((time.perf_counter() - start) / number * 1e6)
    return Timing(
        median_us=statistics.median(per_call),
        min_us=min(per_call),
        max_us=max(per_call),
        repeats=repeats,
        number=number,
    )


def machine_info() -> dict[str, Any]:
    """CPU, core count, Python and the versions of the packages that matter."""
    import os

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as handle:
            for line in handle:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    versions = {}
    for package in ("pin", "coal", "numpy", "proxsuite", "mujoco", "qpsolvers"):
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = None
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "packages": versions,
    }
