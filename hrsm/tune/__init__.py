"""Automatic gain tuning with Optuna on the sweep engine (``hrsm tune``).

A spec (TOML) names a scenario, the gains to tune as ranges of dotted scenario keys, a
weighted objective of run metrics normalised by a baseline run, and constraints
(:mod:`hrsm.tune.spec`); Optuna asks batches of trials (:mod:`hrsm.tune.sampler`), which run
as sweep points on the sweep's executors (serial, LocalCluster or any Dask scheduler) and are
told in trial order (:mod:`hrsm.tune.study`, :mod:`hrsm.tune.objective`); the study lives in
an Optuna journal file and resumes; it ends with ``trials.csv``, ``best.toml``
(:mod:`hrsm.tune.outputs`) and ``summary.md`` (:mod:`hrsm.tune.report`).
"""

from hrsm.tune.errors import TuneError
from hrsm.tune.objective import Evaluation, RunMetrics, baseline_scales, evaluate
from hrsm.tune.outputs import best_row, trial_rows
from hrsm.tune.report import pareto_front
from hrsm.tune.sampler import make_sampler, trial_seed
from hrsm.tune.spec import Bound, Range, TuneSpec, load_tune_spec, parse_tune_spec, trial_points
from hrsm.tune.study import TuneResult, open_study, run_study

__all__ = [
    "Bound",
    "Evaluation",
    "Range",
    "RunMetrics",
    "TuneError",
    "TuneResult",
    "TuneSpec",
    "baseline_scales",
    "best_row",
    "evaluate",
    "load_tune_spec",
    "make_sampler",
    "open_study",
    "pareto_front",
    "parse_tune_spec",
    "run_study",
    "trial_points",
    "trial_rows",
    "trial_seed",
]
