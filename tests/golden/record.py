"""Record the golden logs that hold refactors to the behaviour they started from.

Each case is the first ``DURATION`` seconds of a shipped scenario with one controller, run
exactly as ``hrsm run`` runs it (seeded sensor noise included). ``tests/test_golden_logs.py``
reruns every case and compares every logged channel to these files.

Re-record only for a change that is *meant* to alter the numbers, and say so in the commit:

    .venv/bin/python -m tests.golden.record [CASE ...]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

DURATION = 2.0
"""Simulated time of each golden run [s], unless its case names another."""

CASES: dict[str, dict] = {
    "scenario1_paper": {"scenario": "scenario1", "controller": "paper", "impedance": True},
    "scenario1_paper_no_impedance": {
        "scenario": "scenario1",
        "controller": "paper",
        "impedance": False,
    },
    "scenario1_qp": {"scenario": "scenario1", "controller": "qp", "impedance": None},
    "scenario2_paper": {"scenario": "scenario2", "controller": "paper", "impedance": True},
    "scenario2_paper_no_impedance": {
        "scenario": "scenario2",
        "controller": "paper",
        "impedance": False,
    },
    "scenario2_qp": {"scenario": "scenario2", "controller": "qp", "impedance": None},
    # No case above touches anything (scenario 2's first contact is at 2.92 s): this one
    # holds the contact path (first impacts of the wrap on the object) to the same bound.
    # Recorded on 73e82bc, whose narrow phase used coal for capsule-cylinder pairs: run with
    # that narrow phase. The default closed form is exact where coal's EPA is ~2.5e-11 m
    # deep; through 0.6 s of impacts that moves q by 7e-7 rad (measured), a change of the
    # physics that this redesign-only check cannot hold.
    "scenario2_paper_contact": {
        "scenario": "scenario2",
        "controller": "paper",
        "impedance": True,
        "duration": 3.5,
        "overrides": {"simulation.narrow_phase": "closed_form_capsules"},
    },
}
"""Name of each golden case and the ``run_scenario`` arguments that produce it."""

GOLDEN_DIRECTORY = Path(__file__).parent
"""Where the golden ``<case>.npz`` files live."""

WALL_CLOCK_SUFFIX = "_solve_time"
"""Channels that time the controller on the wall clock: not behaviour, never compared."""

STRIDE = 5
"""Keep every STRIDE-th logged sample (the log is at 1 kHz): 400 samples per channel."""


def _scenario_with(name: str, overrides: dict, folder: Path) -> Path:
    """A copy of the shipped scenario ``name`` with dotted-key overrides, written in folder."""
    import tomllib

    import tomli_w

    from hrsm.scenarios import packaged_scenario_path
    from hrsm.sweep import apply_overrides

    data = tomllib.loads(packaged_scenario_path(name).read_text(encoding="utf-8"))
    path = folder / f"{name}.toml"
    path.write_text(tomli_w.dumps(apply_overrides(data, overrides, name)), encoding="utf-8")
    return path


def run_case(name: str) -> dict[str, np.ndarray]:
    """Run one golden case and return its numeric log channels."""
    from hrsm.scenarios.runner import run_scenario
    from hrsm.sim.log import load_run

    case = CASES[name]
    with tempfile.TemporaryDirectory() as folder:
        source = case["scenario"]
        if "overrides" in case:
            source = _scenario_with(source, case["overrides"], Path(folder))
        outcome = run_scenario(
            source,
            Path(folder) / name,
            impedance=case["impedance"],
            controller=case["controller"],
            duration=case.get("duration", DURATION),
            progress=False,
            figures=False,
        )
        log = load_run(outcome.path).log
    samples = len(log["time"])
    channels = {}
    for key, value in log.items():
        array = np.asarray(value)
        if array.dtype.kind not in "fiub" or key.endswith(WALL_CLOCK_SUFFIX):
            continue
        channels[key] = array[::STRIDE] if array.ndim and len(array) == samples else array
    return channels


def main() -> None:
    """Record every case into ``tests/golden/<case>.npz``."""
    for name in sys.argv[1:] or CASES:
        channels = run_case(name)
        np.savez_compressed(GOLDEN_DIRECTORY / f"{name}.npz", **channels)
        print(f"{name}: {len(channels)} channels")


if __name__ == "__main__":
    main()
