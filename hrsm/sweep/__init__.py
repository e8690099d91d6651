"""Parameter sweeps and Monte-Carlo campaigns on Dask distributed (``hrsm sweep``).

A spec (TOML) names a scenario and the scenario keys to vary, as a grid and/or seeded random
draws (:mod:`hrsm.sweep.spec`); every point is validated with the scenario schema before
anything runs; points run serially or on any Dask cluster (:mod:`hrsm.sweep.executor`),
each built on its worker from plain data (:mod:`hrsm.sweep.point`); the campaign folder
resumes (:mod:`hrsm.sweep.folder`) and ends with ``results.csv``
(:mod:`hrsm.sweep.aggregate`) and ``summary.md`` (:mod:`hrsm.sweep.report`).
"""

from hrsm.scenarios.overrides import apply_overrides, format_key, parse_key, set_value
from hrsm.sweep.aggregate import flatten, write_results
from hrsm.sweep.campaign import SweepResult, choose_executor, plan_sweep, run_sweep
from hrsm.sweep.errors import SpecError, SweepFolderError
from hrsm.sweep.executor import DaskExecutor, SerialExecutor, local_cluster, open_executor
from hrsm.sweep.point import ARTIFACT_LEVELS, PointOutcome, PointTask, run_point
from hrsm.sweep.spec import PointPlan, SweepPlan, SweepSpec, expand, load_spec, parse_spec

__all__ = [
    "ARTIFACT_LEVELS",
    "DaskExecutor",
    "PointOutcome",
    "PointPlan",
    "PointTask",
    "SerialExecutor",
    "SpecError",
    "SweepFolderError",
    "SweepPlan",
    "SweepResult",
    "SweepSpec",
    "apply_overrides",
    "choose_executor",
    "expand",
    "flatten",
    "format_key",
    "load_spec",
    "local_cluster",
    "open_executor",
    "parse_key",
    "parse_spec",
    "plan_sweep",
    "run_point",
    "run_sweep",
    "set_value",
    "write_results",
]
