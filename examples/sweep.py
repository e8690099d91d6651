"""A small parameter sweep from Python, on a Dask ``LocalCluster``.

Shows: the Python API of ``hrsm.sweep``: a spec given as data (the TOML of ``hrsm sweep``
as a dict: a scenario, a duration, a grid of one dotted scenario key), checked and listed
by ``plan_sweep`` before anything runs, then run by ``run_sweep`` on a client of a
``LocalCluster`` (``hrsm.sweep.local_cluster``: two workers, one with ``--quick``, on
127.0.0.1, no dashboard), closed by its ``with`` block. The cluster is started under
``if __name__ == "__main__":``, as Dask's worker processes require (they re-import this
file). Rerunning resumes: points already done are skipped.

Writes: the campaign folder ``runs/sweep_example/`` (``runs/sweep_example_quick/`` with
``--quick``): ``points/<id>/``, ``results.csv``, ``summary.md``. Prints the planned points
and the table of results (one row per point).

Run: ``python examples/sweep.py [--quick]`` (or ``HRSM_EXAMPLES_QUICK=1``).
"""

import argparse
import os


def main() -> None:
    """Plan, run and print the campaign."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="seconds (or HRSM_EXAMPLES_QUICK=1)")
    quick = parser.parse_args().quick or os.environ.get("HRSM_EXAMPLES_QUICK") == "1"

    from distributed import Client

    from hrsm.sweep import local_cluster, plan_sweep, run_sweep

    spec = {
        "scenario": "scenario1",
        "duration": 0.1 if quick else 2.0,  # [s], overrides [simulation].duration
        "grid": {"controller.segments[0].impedance.damping": [1000.0, 4000.0]},  # B_H,d [N s/m]
    }
    for point in plan_sweep(spec).points:  # every point validated by the scenario schema
        print(f"planned point {point.id}: {dict(point.overrides)}, seed {point.seed}")
    out = "runs/sweep_example_quick" if quick else "runs/sweep_example"
    with local_cluster(1 if quick else 2) as cluster, Client(cluster) as client:
        result = run_sweep(spec, out, executor=client, progress=False)
    columns = ["point", *spec["grid"], "status", "peak_normal_force_N", "wall_time_s"]
    print(result.frame[columns].to_string(index=False))
    print(f"{result.counts['completed']} of {len(result.rows)} points completed into {out}")


if __name__ == "__main__":
    main()
