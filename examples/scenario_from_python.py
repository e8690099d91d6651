"""A shipped scenario run from Python, with two keys overridden, and its claims checked.

Shows: load ``scenario1``'s TOML data, override two keys with the dotted keys of sweep specs
(``hrsm.sweep.apply_overrides``: the simulated duration, and the first segment's impedance
damping B_H,d), write the result as a scenario file (what ``hrsm run`` reproduces alone),
run it (``hrsm.scenarios.run_scenario``), read the run's ``metrics.json`` and evaluate the
file's ``[[claims]]`` on it (``hrsm.analysis.claims``; the two-run claims, impedance against
none, need ``hrsm compare`` and are left out).

Writes: ``scenario1_override.toml`` and the run folder ``runs/scenario1_override/`` (log,
``run.json``, ``metrics.json``; figures, report and replay unless ``--quick``). Prints the
overrides, a few metrics and one line per claim (met, not met or n.a., with its evidence):
a run of a few seconds ends before the wrap closes (the force claim is then not met).

Run: ``python examples/scenario_from_python.py [--quick]`` (or ``HRSM_EXAMPLES_QUICK=1``).
"""

import argparse
import json
import os
import tomllib
from pathlib import Path

import tomli_w

from hrsm.analysis.claims import evaluate_claims
from hrsm.scenarios import build_claims, load_scenario, packaged_scenario_path, run_scenario
from hrsm.sweep import apply_overrides

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--quick", action="store_true", help="seconds (or HRSM_EXAMPLES_QUICK=1)")
quick = parser.parse_args().quick or os.environ.get("HRSM_EXAMPLES_QUICK") == "1"

data = tomllib.loads(packaged_scenario_path("scenario1").read_text(encoding="utf-8"))
overrides = {
    "simulation.duration": 0.2 if quick else 3.0,  # [s] (the file says 20 s)
    "controller.segments[0].impedance.damping": 1000.0,  # B_H,d [N s/m] (the file: 2000)
}
print("overrides:", overrides)
path = Path("scenario1_override.toml")
path.write_text(tomli_w.dumps(apply_overrides(data, overrides, "scenario1.toml")), "utf-8")

out = Path("runs/scenario1_override")
outcome = run_scenario(path, out, progress=False, figures=not quick)
metrics = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
print(f"status: {metrics['status']}, contact transitions: {metrics['contact_transitions']}")
print(f"peak normal force: {metrics['peak_normal_force_N']:.2f} N")
print(f"max penetration: {metrics['max_penetration_m'] * 1e3:.3f} mm")

arm = "impedance" if outcome.metrics["impedance"] else "no_impedance"
for result in evaluate_claims(build_claims(load_scenario(path)), {arm: metrics}):
    verdict = {True: "met", False: "NOT met", None: "n.a."}[result.met]
    print(
        f"claim [{verdict}] {result.claim} ({result.figure or 'this project'}): {result.evidence}"
    )
