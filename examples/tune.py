"""Tune two gains with Optuna from Python, trials run on a Dask ``LocalCluster``.

Shows: the Python API of ``hrsm.tune``: a spec given as data (the TOML of ``hrsm tune`` as a
dict: a scenario, a search space of dotted scenario keys, an objective of run metrics
normalised by a baseline run, a constraint), run by ``run_study`` with a ``distributed``
client of a ``LocalCluster`` (``hrsm.sweep.local_cluster``, 127.0.0.1, no dashboard), closed
by its ``with`` block. The tuned gains are scenario 1's second-segment PD gains (K_p, K_d of
eq. 31) on the tip-tracking error; the scenario is a copy of ``scenario1`` whose tracking
interval starts at 0 s, so that a run of a few seconds has the metric. Rerunning resumes the
study from its journal.

Writes: ``tune_scenario.toml`` and the study folder ``runs/tune_example/``
(``runs/tune_example_quick/`` with ``--quick``): ``study.journal``, ``trials.csv``,
``best.toml`` (a scenario file ``hrsm run`` accepts), ``summary.md``. Prints the trials and
the best gains.

Run: ``python examples/tune.py [--quick]`` (or ``HRSM_EXAMPLES_QUICK=1``).
"""

import argparse
import os
import tomllib
from pathlib import Path


def main() -> None:
    """Write the scenario copy, run the study, print the trials and the best one."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="seconds (or HRSM_EXAMPLES_QUICK=1)")
    quick = parser.parse_args().quick or os.environ.get("HRSM_EXAMPLES_QUICK") == "1"

    import tomli_w
    from distributed import Client

    from hrsm.scenarios import packaged_scenario_path
    from hrsm.sweep import apply_overrides, local_cluster
    from hrsm.tune import run_study

    duration = 0.2 if quick else 3.0  # [s] of simulated time per run
    data = tomllib.loads(packaged_scenario_path("scenario1").read_text(encoding="utf-8"))
    scenario = Path("tune_scenario.toml")
    track_from_start = {"metrics.tracking_interval": [0.0, duration]}
    scenario.write_text(tomli_w.dumps(apply_overrides(data, track_from_start, "scenario1")))

    kp, kd = "controller.segments[1].kp", "controller.segments[1].kd"
    spec = {
        "scenario": str(scenario.resolve()),
        "duration": duration,
        "trials": 4 if quick else 16,
        "batch": 2,  # trials asked together, run in parallel, told in trial order
        "seed": 1,
        "sampler": "tpe",
        "space": {kp: {"low": 5.0, "high": 20.0}, kd: {"low": 8.0, "high": 32.0, "log": True}},
        "objective": {"ee_position_rmse_m": 1.0, "ee_velocity_rmse_mps": 0.5},
        "constraints": {"max_penetration_m": {"max": 0.005}, "status": "completed"},
        "baseline": {kp: 10.0, kd: 16.0},  # the paper's K_p,sec1, K_d,sec1: objective 1.5
    }
    out = "runs/tune_example_quick" if quick else "runs/tune_example"
    with local_cluster(1 if quick else 2) as cluster, Client(cluster) as client:
        result = run_study(spec, out, executor=client, progress=False)
    print(result.frame[["number", kp, kd, "objective", "feasible"]].to_string(index=False))
    if result.best is None:
        print(f"no feasible trial in {out}")
        return
    best = result.best
    print(f"best trial {best['number']}: {kp} = {best[kp]:.3f}, {kd} = {best[kd]:.3f}")
    print(f"objective {best['objective']:.4f} (the paper's gains: 1.5); {out}/best.toml")


if __name__ == "__main__":
    main()
